"""The catalogue of bad inputs (``benchmarks/robustness/catalogue.py``): each one is refused
in the user's terms.

Every case of :data:`~benchmarks.robustness.catalogue.CASES` makes one bad call and states what
must come back: the exception type, the ``.name`` it carries, the message (exact or a fragment
that says what is allowed); a command-line case expects exit status 2 and one line on stderr,
``rabc COMMAND: error: MESSAGE``. The catalogue lives with the benchmarks, which time every
refusal; the checks are here.

No case may run the paper's study: a refusal comes before any long work.

At the end: outputs are written atomically (a crash leaves no partial file behind).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

import rabc.cli
import rabc.study.reproduce
from benchmarks.robustness.catalogue import CASES, Case, Exact
from rabc import plots, write_metrics_csv
from rabc.study import example1

PARAMS = [pytest.param(c, id=c.id) for c in CASES]


@pytest.fixture
def no_study_runs(monkeypatch):
    """Fail a case that would run the paper's study before refusing its input."""
    def no_runs(*a, **k):
        raise AssertionError("ran the study before checking the input")

    monkeypatch.setattr(rabc.study.reproduce, "run_example", no_runs)


def expected(c: Case, tmp: Path) -> str:
    return c.message(tmp) if callable(c.message) else c.message


def check_message(text: str, want: str) -> None:
    if isinstance(want, Exact):
        assert text == want
    else:
        assert want in text


@pytest.mark.usefixtures("no_study_runs")
@pytest.mark.parametrize("c", PARAMS)
def test_bad_input_is_refused_in_the_users_terms(c: Case, tmp_path, capsys):
    if c.argv is not None:
        code = rabc.cli.main(c.argv(tmp_path))
        err = capsys.readouterr().err
        assert code == 2, err
        assert err.count("\n") == 1 and "Traceback" not in err, err
        command = c.argv(tmp_path)[0]
        assert err.rstrip("\n") == f"rabc {command}: error: {expected(c, tmp_path)}"
        return
    with pytest.raises(c.exc) as info:
        c.call(tmp_path)
    # of the catalogued kind (pytest.raises), and one of rabc's own refusals: the command
    # line exits 2 on it
    assert issubclass(info.type, rabc.RabcError), repr(info.value)
    if c.exc is TypeError:
        assert c.name is None and getattr(info.value, "name", None) is None
    else:
        assert isinstance(info.value, ValueError)
        assert info.value.name == c.name
    check_message(str(info.value), expected(c, tmp_path))


def test_the_catalogue_ids_are_unique():
    ids = [c.id for c in CASES]
    assert len(ids) == len(set(ids))


# -- atomic output -----------------------------------------------------------------------------
class Crash(Exception):
    pass


@pytest.fixture(scope="module")
def small_result():
    return example1.loop("rabc").simulate(0.2)


def leftovers(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".tmp"))


def test_crash_while_writing_metrics_leaves_no_partial_file(tmp_path, monkeypatch, small_result):
    target = tmp_path / "metrics.csv"
    real_open = open

    def half_then_crash(path, *a, **k):
        fh = real_open(path, *a, **k)
        if not isinstance(path, (str, os.PathLike)) or Path(path).parent != tmp_path:
            return fh

        class Half:
            def __enter__(self):
                return self

            def __exit__(self, *exc):
                fh.close()
                return False

            def write(self, text):
                fh.write(text[: len(text) // 2])
                fh.flush()
                raise Crash("disk full")

        return Half()

    monkeypatch.setattr("builtins.open", half_then_crash)
    with pytest.raises(Crash):
        write_metrics_csv(target, [small_result.metrics()])
    monkeypatch.undo()
    assert not target.exists()
    assert leftovers(tmp_path) == []


def crash_on_replace(monkeypatch, folder):
    """``os.replace`` onto a file of ``folder`` is killed."""
    real_replace = os.replace

    def crash(src, dst, *a, **k):
        if Path(dst).parent == folder:
            raise Crash("killed")
        return real_replace(src, dst, *a, **k)

    monkeypatch.setattr(os, "replace", crash)


def test_crash_while_replacing_keeps_the_previous_metrics(tmp_path, monkeypatch, small_result):
    target = tmp_path / "metrics.csv"
    write_metrics_csv(target, [small_result.metrics()])
    before = target.read_bytes()
    crash_on_replace(monkeypatch, tmp_path)
    with pytest.raises(Crash):
        write_metrics_csv(target, [small_result.metrics()] * 2)
    monkeypatch.undo()
    assert target.read_bytes() == before
    assert leftovers(tmp_path) == []


def test_crash_while_saving_a_figure_leaves_no_partial_file(tmp_path, small_result):
    target = tmp_path / "fig1.png"
    target.write_bytes(b"previous figure")
    fig = plots.fig_reference(small_result)
    real_savefig = fig.savefig

    def half_then_crash(path, **kw):
        real_savefig(path, **kw)
        size = os.path.getsize(path)
        with open(path, "r+b") as fh:
            fh.truncate(size // 2)
        raise Crash("killed while writing")

    fig.savefig = half_then_crash
    with pytest.raises(Crash):
        plots.save(fig, target)
    assert target.read_bytes() == b"previous figure"
    assert leftovers(tmp_path) == []


def test_figure_is_written_whole(tmp_path, small_result):
    target = tmp_path / "fig1.png"
    plots.save(plots.fig_reference(small_result), target)
    data = target.read_bytes()
    assert data.startswith(b"\x89PNG\r\n\x1a\n") and data.endswith(b"IEND\xaeB`\x82")
    assert leftovers(tmp_path) == []


def test_signal_csv_is_written_atomically(tmp_path, monkeypatch, small_result):
    target = tmp_path / "signals.csv"
    crash_on_replace(monkeypatch, tmp_path)
    with pytest.raises(Crash):
        small_result.to_csv(target)
    assert not target.exists() and leftovers(tmp_path) == []
    monkeypatch.undo()
    small_result.to_csv(target, ["z1", "v"])
    rows = target.read_text().splitlines()
    assert rows[0] == "time,z1,v" and len(rows) == small_result.time.size + 1
    assert np.isclose(float(rows[-1].split(",")[1]), small_result["z1"][-1])
