"""Every failure of the command line is the user's message (exit 2, the entry named, nothing
written) or an internal-error message (exit 1, the traceback in a file whose path is printed);
never a traceback on the terminal."""

from __future__ import annotations

import re
import time
from pathlib import Path

import pytest
from edits import edit

from rabc import InputError, InputTypeError
from rabc.cli import main
from rabc.commands import simulate
from rabc.scenarios import packaged


def example1(t_final: float = 1.0) -> str:
    return edit(packaged("example1").read_text(), "t_final = 80.0", f"t_final = {t_final}")


def refused(capsys, out: Path, *parts: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err and "internal error" not in err, err
    assert len(err.strip().splitlines()) == 1, err
    for p in parts:
        assert p in err, err
    assert not out.exists()  # nothing written
    return err


@pytest.mark.parametrize("expr, where", [("x1 +\\r y", ":2:2: unknown name 'y'"),
                                         ("x1\\r\\r+ qq", ":3:3: unknown name 'qq'")])
def test_a_lone_carriage_return_in_an_expression(tmp_path, capsys, expr, where):
    f = tmp_path / "s.toml"
    f.write_text(edit(example1(), 'phi = ["(1 - exp(-x1)) / (1 + exp(-x1))"]', f'phi = ["{expr}"]'))
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    err = refused(capsys, out, "plant.theta.a.phi[0]")
    assert re.search(r"s\.toml:\d+:\d+: plant\.theta\.a\.phi\[0\]: ", err), err
    assert where.split(": ", 1)[1] in err


def deep_constants(levels: int) -> str:
    text = edit(example1(), "constants = { d_amp = 0.6 }\n", "")
    return (text + "\n[plant.constants]\nd_amp = 0.6\n[plant.constants."
            + ".".join(["a"] * levels) + "]\nq = 1.0\n")


@pytest.mark.parametrize("levels", [40, 60_000])
def test_deeply_nested_tables_are_refused_quickly(tmp_path, capsys, levels):
    f = tmp_path / "s.toml"
    f.write_text(deep_constants(levels))
    out = tmp_path / "o"
    t0 = time.process_time()
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    cpu = time.process_time() - t0
    refused(capsys, out, f"s.toml:{deep_constants(levels).count(chr(10)) - 1}:1: a table "
            "header or key of more than 32 dotted parts")
    assert cpu < 2.0, cpu  # (measured: well under 1 s; was a RecursionError after 24-46 s)


def test_tables_nested_deeply_in_steps_are_refused(tmp_path, capsys):
    # dotted headers of 20 parts, inline tables 20 deep inside: 40 levels
    deep = "{ a = " * 20 + "1.0" + " }" * 20
    f = tmp_path / "s.toml"
    f.write_text(edit(deep_constants(20), "q = 1.0", f"q = {deep}"))
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    refused(capsys, out, "s.toml:", "plant.constants.a.a.a",
            "tables or arrays nested more than 32 levels deep")


def test_deeply_nested_tables_reached_through_base(tmp_path, capsys):
    (tmp_path / "deep.toml").write_text(deep_constants(3000))
    f = tmp_path / "s.toml"
    f.write_text('base = "deep.toml"\nname = "over"\n')
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    refused(capsys, out, "deep.toml:", "of more than 32 dotted parts")


def test_deeply_nested_inline_values(tmp_path, capsys):
    f = tmp_path / "s.toml"
    deep = "{ a = " * 5000 + "1.0" + " }" * 5000
    f.write_text(edit(example1(), "constants = { d_amp = 0.6 }",
                      f"constants = {{ d_amp = 0.6, z = {deep} }}"))
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    refused(capsys, out, "s.toml:", "nested too deeply")


@pytest.mark.parametrize("exc, code", [(InputError("a value rabc refused"), 2),
                                       (InputTypeError("a type rabc refused"), 2),
                                       (OSError(28, "No space left on device"), 2)])
def test_rabcs_own_refusals_exit_2(tmp_path, capsys, monkeypatch, exc, code):
    def run(args):
        raise exc

    monkeypatch.setattr(simulate, "run", run)
    assert main(["simulate", "example1", "--out", str(tmp_path / "o")]) == code
    err = capsys.readouterr().err
    assert err.startswith("rabc simulate: error: ") and "Traceback" not in err


@pytest.mark.parametrize("bug", [TypeError("unsupported operand type(s) for +: 'int' and "
                                           "'str'"),
                                 ValueError("too many values to unpack"),
                                 KeyError("x1"), RecursionError("maximum recursion depth")])
def test_anything_else_is_an_internal_error_with_its_traceback_in_a_file(
        tmp_path, capsys, monkeypatch, bug):
    def run(args):
        raise bug

    monkeypatch.setattr(simulate, "run", run)
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)  # TMPDIR is read again
    assert main(["simulate", "example1", "--out", str(tmp_path / "o")]) == 1
    err = capsys.readouterr().err
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1, err
    m = re.fullmatch(rf"rabc simulate: internal error: {type(bug).__name__}: .* \(a bug in "
                     r"rabc, please report it; the traceback is in (\S+)\)\n", err)
    assert m, err
    trace = Path(m.group(1))
    assert trace.parent == tmp_path
    text = trace.read_text()
    assert "Traceback (most recent call last)" in text and "in run" in text


@pytest.mark.parametrize("campaign, message", [
    ('runs = 1e9\nseed = 1\n[campaign.parameters]\n"plant.deadzone.br" = { dist = '
     '"uniform", low = 0.5, high = 1.5 }', "campaign.runs: "),
    ('runs = 4\nseed = 1\n[campaign.parameters]\n"plant.deadzone.br" = { dist = '
     '"uniform", low = 2.0, high = 1.0 }', "low"),
])
def test_simulate_checks_the_campaign_table_too(tmp_path, capsys, campaign, message):
    f = tmp_path / "s.toml"
    f.write_text(example1() + f"\n[campaign]\n{campaign}\n")
    out = tmp_path / "o"
    assert main(["campaign", str(f), "--out", str(tmp_path / "c")]) == 2  # as a campaign does
    want = capsys.readouterr().err.split(": error: ", 1)[1]
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    err = refused(capsys, out, message)
    assert err.split(": error: ", 1)[1] == want


def test_simulate_runs_a_file_with_valid_campaign_and_tune_tables(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(edit(packaged("tune-example2").read_text(), "t_final = 80.0", "t_final = 0.5"))
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) in (0, 1)
    assert (tmp_path / "o" / "metrics.csv").exists()
