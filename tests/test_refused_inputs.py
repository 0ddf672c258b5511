"""Refusals that say what the thing is and leave nothing behind: files that are not regular
files, a chain of base files past its cap, reserved words as state names, a refused campaign's
store files, and an export's arguments checked before anything is synthesised."""

from __future__ import annotations

import os
import re

import pytest

from rabc.cli import main
from rabc.scenarios import ScenarioError, load, loads, packaged
from rabc.scenarios.files import MAX_BASES

EXAMPLE2 = packaged("example2").read_text().replace("t_final = 80.0", "t_final = 0.2")


def _refused(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err and err.count("\n") == 1, err
    return err


@pytest.mark.parametrize("what, make", [
    ("a directory", lambda p: p.mkdir()),
    ("a FIFO (named pipe)", lambda p: os.mkfifo(p)),
    ("a loop of symbolic links", lambda p: (os.symlink(p.with_name("b"), p),
                                            os.symlink(p, p.with_name("b")))),
])
def test_a_scenario_path_that_is_not_a_file_says_what_it_is(tmp_path, capsys, what, make):
    p = tmp_path / "s.toml"
    make(p)
    err = _refused(capsys, ["check", str(p)])
    assert f"scenario file {str(p)!r} is {what}, not a regular file" in err
    base = tmp_path / "top.toml"
    base.write_text(f'base = "{p.name}"\n')
    with pytest.raises(ValueError, match=re.escape(f"is {what}")):
        load(base)


def test_a_device_is_named_a_device(capsys):
    assert "'/dev/zero' is a device, not a regular file" in _refused(capsys, ["check",
                                                                               "/dev/zero"])


def test_a_long_chain_of_distinct_bases_is_refused_with_its_cap(tmp_path):
    (tmp_path / "f0.toml").write_text(EXAMPLE2)
    for k in range(1, 41):
        (tmp_path / f"f{k}.toml").write_text(f'base = "f{k - 1}.toml"\n')
    with pytest.raises(ScenarioError, match=rf"chain of base files too long: 'f30.toml' would "
                                            rf"be base number {MAX_BASES + 1}; the cap is "
                                            rf"{MAX_BASES}") as exc:
        load(tmp_path / "f40.toml")
    assert "includes itself" not in str(exc.value)
    load(tmp_path / f"f{MAX_BASES}.toml")  # nine bases below it: read
    (tmp_path / "self.toml").write_text('base = "self.toml"\n')
    with pytest.raises(ScenarioError, match="includes itself"):
        load(tmp_path / "self.toml")


@pytest.mark.parametrize("word", ["lambda", "if", "None", "True", "not", "import", "yield"])
def test_a_reserved_word_as_a_state_name_is_refused_by_name(word):
    text = EXAMPLE2.replace('states = ["x1", "x2"]', f'states = ["{word}", "x2"]')
    with pytest.raises(ScenarioError, match=rf"plant.states\[0\]: state name '{word}' is a "
                                            r"reserved word of expressions"):
        loads(text, "s.toml")


@pytest.mark.parametrize("where", ["constants", "theta"])
def test_a_reserved_word_as_a_constant_or_parameter_is_refused(where):
    if where == "constants":
        text = EXAMPLE2.replace("constants = { d_amp = 0.5 }", "constants = { d_amp = 0.5, "
                                "lambda = 1.0 }")
    else:
        text = EXAMPLE2.replace("[plant.theta.sigma]", "[plant.theta.lambda]")
    with pytest.raises(ScenarioError, match="'lambda' is a reserved word"):
        loads(text, "s.toml").loop()


CAMPAIGN = """
[campaign]
runs = 2
seed = 1
[campaign.parameters]
"plant.deadzone.br" = { dist = "uniform", low = 4.0, high = 6.0 }
"""


def test_a_refused_campaign_leaves_no_lock_or_journal(tmp_path, capsys):
    f = tmp_path / "c.toml"
    f.write_text(EXAMPLE2 + CAMPAIGN)
    out = tmp_path / "out"
    args = ["campaign", str(f), "--out", str(out), "--workers", "1", "--no-progress"]
    assert main(args) == 0
    capsys.readouterr()
    assert not any(p.name.endswith((".lock", "-wal", "-shm")) for p in out.iterdir())
    before = sorted(p.name for p in out.iterdir())
    f.write_text(EXAMPLE2 + CAMPAIGN.replace("runs = 2", "runs = 3"))
    assert "holds a different campaign" in _refused(capsys, args)
    assert sorted(p.name for p in out.iterdir()) == before
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "campaign.sqlite").write_text("not a database")
    assert "is not a campaign store" in _refused(capsys, args[:3] + [str(bad)] + args[4:])
    assert sorted(p.name for p in bad.iterdir()) == ["campaign.sqlite"]


@pytest.mark.parametrize("command", ["export-c", "export-fmu"])
def test_an_export_checks_its_arguments_before_it_synthesises(tmp_path, capsys, command):
    full = tmp_path / "full"
    full.mkdir()
    (full / "keep.txt").write_text("mine")
    for argv, why in (([command, "example2", "--prefix", "1bad", "--out", str(tmp_path / "a")],
                       "--prefix: prefix must be a C identifier"),
                      ([command, "example2", "--out", str(full)],
                       "the folder exists and is not empty")):
        assert main(argv) == 2
        out, err = capsys.readouterr()
        assert why in err and "Traceback" not in err
        # refused before the loop is built: nothing of the export's work was announced
        # (its sample time, its check run, its compilation)
        assert out == "", out
    assert not (tmp_path / "a").exists() and [p.name for p in full.iterdir()] == ["keep.txt"]


@pytest.mark.parametrize("address", ["nothing://x", "tcp://host", "tcp://" + "a;b" + ":1",
                                     "tcp://__import__('os'):1"])
def test_a_scheduler_address_of_the_wrong_form_is_refused_before_anything(tmp_path, capsys,
                                                                          address):
    f = tmp_path / "c.toml"
    f.write_text(EXAMPLE2 + CAMPAIGN)
    err = _refused(capsys, ["campaign", str(f), "--out", str(tmp_path / "o"), "--scheduler",
                            address, "--no-progress"])
    assert "--scheduler must be the address of a Dask scheduler" in err
    assert not (tmp_path / "o").exists()


def test_a_scheduler_out_of_reach_leaves_no_store(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    import rabc.campaign.backends as backends
    monkeypatch.setattr(backends, "DASK_CONNECT_TIMEOUT", 1)
    f = tmp_path / "c.toml"
    f.write_text(EXAMPLE2 + CAMPAIGN)
    err = _refused(capsys, ["campaign", str(f), "--out", str(tmp_path / "o"), "--scheduler",
                            "tcp://127.0.0.1:1", "--no-progress"])
    assert "cannot reach the Dask scheduler" in err
    assert not (tmp_path / "o").exists()


def test_sensitivity_names_its_options(tmp_path, capsys):
    pytest.importorskip("SALib")
    err = _refused(capsys, ["sensitivity", "campaign-example2", "--samples", "3", "--out",
                            str(tmp_path / "o")])
    assert "--samples: samples must be a power of 2" in err
    err = _refused(capsys, ["sensitivity", "campaign-example2", "--metrics", "nothing",
                            "--out", str(tmp_path / "o")])
    assert "--metrics: unknown metric 'nothing'" in err
    assert not (tmp_path / "o").exists()


def test_a_report_of_a_damaged_store_leaves_no_journal_files(tmp_path, capsys):
    import sqlite3
    f = tmp_path / "c.toml"
    f.write_text(EXAMPLE2 + CAMPAIGN)
    out = tmp_path / "out"
    assert main(["campaign", str(f), "--out", str(out), "--workers", "1",
                 "--no-progress"]) == 0
    con = sqlite3.connect(out / "campaign.sqlite")
    con.execute("UPDATE runs SET metrics = '{}' WHERE idx = 0")
    con.commit()
    con.close()
    before = sorted(p.name for p in out.iterdir())
    capsys.readouterr()
    assert "the row of run 0 is damaged" in _refused(capsys, ["campaign-report", str(out)])
    assert sorted(p.name for p in out.iterdir()) == before
