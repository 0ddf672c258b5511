"""Campaigns: reproducible draws, identical results on every backend, a store that survives
SIGKILL, resuming, refusing a changed definition, and the report."""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import signal
import sqlite3
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import hold
import numpy as np
import pytest
from edits import edit

import rabc
from rabc import campaign as C
from rabc.campaign import backends, worker
from rabc.cli import main
from rabc.scenarios import load, loads, packaged
from rabc.simulation import compiled as compiled_code
from rabc.simulation import native

PARAMS = """
[campaign.parameters]
"plant.deadzone.br" = { dist = "uniform", low = 3.5, high = 6.5 }
"plant.theta.sigma.true" = { dist = "normal", mean = 3.0, std = 0.5, clip = [2.0, 4.0] }
"controller.k[1]" = { dist = "loguniform", low = 10.0, high = 40.0 }
"plant.constants.d_amp" = { dist = "choice", values = [0.25, 0.5, 0.75] }
"""


@pytest.fixture
def private_tmp():
    """An empty folder for a child's TMPDIR, on a short path: a forkserver's socket lives there,
    and a Unix socket's path is limited to 107 bytes (pytest's own folders can be longer)."""
    d = Path(tempfile.mkdtemp(prefix="rabc-"))
    yield d
    shutil.rmtree(d, ignore_errors=True)


def campaign_file(tmp_path: Path, runs: int = 6, t_final: float = 2.0, seed: int = 7,
                  params: str = PARAMS, name: str = "c.toml", dt: float = 0.05) -> Path:
    f = tmp_path / name
    f.write_text(f'base = "example2.toml"\nname = "small"\n[simulation]\nt_final = {t_final}\n'
                 f"[campaign]\nruns = {runs}\nseed = {seed}\ndt = {dt}\n"
                 f'rank_by = "max_abs_error"\n{params}')
    return f


def rows(out: Path) -> list[C.RunRecord]:
    store = C.Store(out, readonly=True)
    try:
        return store.rows()
    finally:
        store.close()


# -- the definition ---------------------------------------------------------------------------
def test_draws_are_reproducible_and_per_parameter(tmp_path):
    cd = C.campaign_def(load(campaign_file(tmp_path, runs=500)))
    d1, d2 = cd.design(), cd.design()
    assert d1 == d2 and len(d1) == 500
    x = np.array([[r[p] for p in cd.parameters] for r in d1])
    assert x[:, 0].min() >= 3.5 and x[:, 0].max() <= 6.5
    assert x[:, 1].min() >= 2.0 and x[:, 1].max() <= 4.0
    assert abs(np.mean(x[:, 1]) - 3.0) < 0.1
    assert x[:, 2].min() >= 10.0 and x[:, 2].max() <= 40.0
    assert abs(np.median(np.log(x[:, 2])) - np.log(20.0)) < 0.15  # log-uniform median
    assert set(x[:, 3]) == {0.25, 0.5, 0.75}
    other = C.campaign_def(load(campaign_file(tmp_path, runs=500, seed=8, name="o.toml")))
    assert other.design()[0] != d1[0]
    # a parameter's stream does not depend on the others
    fewer = PARAMS.split('"controller.k[1]"')[0]
    cd2 = C.campaign_def(load(campaign_file(tmp_path, runs=500, params=fewer, name="f.toml")))
    assert [r["plant.deadzone.br"] for r in cd2.design()] == [r["plant.deadzone.br"] for r in d1]


def test_grid_is_full_factorial(tmp_path):
    grid = """
[campaign.parameters]
"controller.eps" = { dist = "grid", values = [0.05, 0.1] }
"plant.deadzone.br" = { dist = "grid", values = [4.0, 5.0, 6.0] }
"plant.constants.d_amp" = { dist = "uniform", low = 0.25, high = 0.75 }
"""
    cd = C.campaign_def(load(campaign_file(tmp_path, runs=2, params=grid)))
    design = cd.design()
    assert cd.total == len(design) == 12
    pairs = [(r["controller.eps"], r["plant.deadzone.br"]) for r in design]
    assert sorted(set(pairs)) == [(e, b) for e in (0.05, 0.1) for b in (4.0, 5.0, 6.0)]
    assert all(pairs.count(p) == 2 for p in set(pairs))
    assert len({r["plant.constants.d_amp"] for r in design}) == 12


def test_shipped_campaign_is_the_documented_one():
    sc = load("campaign-example2")
    cd = C.campaign_def(sc)
    assert cd.total == 1000 and sc.t_final == 80.0
    nominal = load("example2")
    spans = {"plant.deadzone.br": 0.3, "plant.deadzone.bl": 0.3,
             "plant.theta.sigma.true": 0.3, "plant.constants.d_amp": 0.5}
    assert set(cd.parameters) == set(spans)
    for path, rel in spans.items():
        d = cd.parameters[path]
        true = nominal.numeric_fields()[path]
        assert d.kind == "uniform"
        assert sorted([d.args["low"], d.args["high"]]) == pytest.approx(
            sorted([true * (1 - rel), true * (1 + rel)]))
    # the controller and the simulation settings are Example 2's
    assert sc.controller() == nominal.controller() and sc.options == nominal.options
    assert sc.windows == nominal.windows and cd.rank_by == "max_abs_error_50_80"


@pytest.mark.parametrize("edit, pattern", [
    (lambda p: edit(p, 'dist = "uniform"', 'dist = "unifrom"'), r"did you mean 'uniform'"),
    (lambda p: edit(p, '"plant.deadzone.br"', '"plant.deadzone.bx"'),
     r"did you mean 'plant.deadzone.br'"),
    (lambda p: edit(p, "low = 3.5, high = 6.5", "low = 6.5, high = 3.5"),
     r"high = 3.5 is below low = 6.5"),
    (lambda p: edit(p, "low = 3.5, high = 6.5", "low = -1.0, high = 6.5"),
     r"the value -1 it can draw is not valid: plant.deadzone.br: must be >= 0"),
    (lambda p: edit(p, "std = 0.5", "std = 0.5, clamp = [1, 2]"),
     r"unknown key 'clamp'.*did you mean 'clip'"),
    (lambda p: p + '"simulation.t_final" = { dist = "uniform", low = 1.0, high = 2.0 }\n',
     r"simulation.t_final cannot be drawn"),
    (lambda p: edit(p, '{ dist = "uniform", low = 3.5, high = 6.5 }', "5.0"),
     r"must be a table \{ dist = \"uniform\", low = \.\.\., high = \.\.\. \}, got a number"),
])
def test_bad_campaign_tables_are_one_line_errors(tmp_path, capsys, edit, pattern):
    import re

    f = campaign_file(tmp_path, params=edit(PARAMS))
    code = main(["campaign", str(f), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--no-progress", "--no-compile"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err
    assert re.search(r"c\.toml:\d+:\d+: campaign\.parameters", err), err
    assert re.search(pattern, err), err


# -- backends ----------------------------------------------------------------------------------
def test_serial_process_pool_and_dask_give_the_same_runs(tmp_path, capsys):
    """Serial, the default local pool and a real Dask cluster on loopback: identical runs."""
    distributed = pytest.importorskip("dask.distributed")
    f = campaign_file(tmp_path, runs=8)
    s1 = C.run_campaign(load(f), tmp_path / "serial", backend=C.Backend(workers=1),
                        progress=False, compiled=False)
    assert s1.counts == {"ok": 8, "failed": 0, "error": 0}
    assert main(["campaign", str(f), "--out", str(tmp_path / "local"), "--workers", "2",
                 "--no-progress", "--no-compile"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  protocol="tcp://", host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        builds = worker.BUILDS
        assert main(["campaign", str(f), "--out", str(tmp_path / "dask"), "--scheduler",
                     cluster.scheduler_address, "--chunk-size", "2", "--no-progress",
                     "--no-compile"]) == 0
        built = worker.BUILDS - builds
    serial, local, dask = (rows(tmp_path / d) for d in ("serial", "local", "dask"))
    assert [r.idx for r in serial] == [r.idx for r in dask] == list(range(8))
    assert [r.drawn for r in serial] == [r.drawn for r in local] == [r.drawn for r in dask]
    # identical, not close: the same draws on the same loop
    assert [r.metrics for r in serial] == [r.metrics for r in local] \
        == [r.metrics for r in dask]
    # the local pool ran them in worker processes, not here (how many of the two workers got
    # runs is up to the scheduler: one may take all 8 while the other builds its loop)
    pids = {r.worker.split(":")[1].split("/")[0] for r in local}
    assert pids and str(os.getpid()) not in pids
    assert not any(r.worker.endswith("/compiled") for r in serial + local + dask)
    assert 1 <= built <= 2  # 4 chunks on 2 worker threads: each thread built its loop once
    assert "8 ok, 0 failed, 0 errors of 8 runs" in capsys.readouterr().out


def test_unreachable_scheduler_is_a_clean_error(tmp_path, capsys, monkeypatch):
    pytest.importorskip("dask.distributed")
    monkeypatch.setattr(backends, "DASK_CONNECT_TIMEOUT", "1s")
    f = campaign_file(tmp_path, runs=2)
    code = main(["campaign", str(f), "--out", str(tmp_path / "o"), "--scheduler",
                 "tcp://127.0.0.1:9", "--no-progress", "--no-compile"])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "cannot reach the Dask scheduler" in err


# -- the store ---------------------------------------------------------------------------------
def test_sigkill_mid_campaign_then_resume(tmp_path, private_tmp):
    n = 60
    f = campaign_file(tmp_path, runs=n, t_final=20.0, dt=0.1)
    out = tmp_path / "out"
    # what killed workers cannot clean up stays in private_tmp
    env = {**os.environ, "PYTHONPATH": hold.PYTHONPATH, "TMPDIR": str(private_tmp)}
    cmd = hold.command(3, ["campaign", str(f), "--out", str(out), "--workers", "2",
                           "--no-progress", "--no-compile"])
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                            text=True, start_new_session=True)
    db = out / C.STORE_NAME
    try:
        hold.wait_until_held(proc, 3)  # killed with exactly 3 runs stored
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)  # the workers this test started, if left
        proc.stdout.close()
    before = {r.idx: r for r in rows(out)}
    assert len(before) == 3
    assert main(["campaign", str(f), "--out", str(out), "--workers", "2",
                 "--no-progress", "--no-compile"]) == 0
    after = rows(out)
    con = sqlite3.connect(db)
    count, distinct = con.execute("SELECT count(*), count(DISTINCT idx) FROM runs").fetchone()
    con.close()
    assert count == distinct == n
    assert sorted(r.idx for r in after) == list(range(n))  # none lost, none duplicated
    assert all(r.attempts == 1 for r in after)  # the finished runs were not repeated
    for r in after:
        if r.idx in before:
            assert r.finished_at == before[r.idx].finished_at
    assert all(r.status.value == "ok" for r in after)


def test_failed_runs_are_retried_only_when_asked(tmp_path, capsys):
    risky = ('[campaign.parameters]\n"plant.deadzone.br" = '
             '{ dist = "normal", mean = 0.3, std = 1.0 }\n')
    f = campaign_file(tmp_path, runs=12, t_final=1.0, params=risky)
    out = tmp_path / "o"
    args = ["campaign", str(f), "--out", str(out), "--workers", "1", "--no-compile"]
    assert main(args) == 0
    err = capsys.readouterr().err
    assert "campaign:" in err and "ok=" in err and "run/s" in err  # the progress bar
    first = rows(out)
    bad = [r for r in first if r.status.value == "error"]
    assert bad and len(bad) < 12  # some draws make b_r negative: refused, recorded
    assert all("plant.deadzone.br: must be >= 0" in r.message for r in bad)
    assert all(r.kind == "error" and r.metrics is None for r in bad)
    assert all(r.kind == "" for r in first if r.status.value == "ok")
    assert main(args + ["--no-progress"]) == 0
    assert [r.attempts for r in rows(out)] == [1] * 12  # nothing re-run
    assert main(args + ["--no-progress", "--retry-failed"]) == 0
    again = {r.idx: r for r in rows(out)}
    for r in first:
        assert again[r.idx].attempts == (2 if r.status.value != "ok" else 1)
    summary = (out / "summary.md").read_text()
    assert f"Runs that failed ({len(bad)})" in summary


def test_a_changed_definition_is_refused(tmp_path, capsys):
    f = campaign_file(tmp_path, runs=2, t_final=1.0)
    out = tmp_path / "o"
    args = ["campaign", str(f), "--out", str(out), "--workers", "1", "--no-progress",
            "--no-compile"]
    assert main(args) == 0
    f.write_text(edit(f.read_text(), "runs = 2", "runs = 3"))
    code = main(args)
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1
    assert "holds a different campaign" in err and "campaign.runs: 2 -> 3" in err
    assert len(rows(out)) == 2


def test_report_is_rebuilt_from_the_store(tmp_path, capsys):
    f = campaign_file(tmp_path, runs=5, t_final=1.0)
    out = tmp_path / "o"
    assert main(["campaign", str(f), "--out", str(out), "--workers", "1", "--no-progress",
                 "--no-compile"]) == 0
    for p in out.iterdir():
        if p.suffix in (".md", ".png"):
            p.unlink()
    assert main(["campaign-report", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"summary.md", "histograms.png", "scatter_max_abs_error.png"} <= names
    md = (out / "summary.md").read_text()
    assert "| metric | mean | p0 | p5 | p25 | p50 | p75 | p95 | p100 |" in md
    assert "## The 5 worst runs by max_abs_error" in md
    assert "`plant.deadzone.br`" in md and "5 ok, 0 failed, 0 errors" in md
    # the percentiles in the table are those of the stored metrics
    vals = np.array([r.metrics.column("max_abs_error") for r in rows(out)])
    line = next(ln for ln in md.splitlines() if ln.startswith("| max_abs_error |"))
    assert float(line.split("|")[6]) == pytest.approx(np.percentile(vals, 50), rel=1e-3)
    # without [acceptance], the page counts the runs that reached t_final
    page = (out / "report.html").read_text()
    assert "<h2>Runs that reached t_final</h2>" in page and "5 of 5 runs reached t_final" in page
    assert page.count('<img src="data:image/png;base64,') == 3 and "Acceptance" not in page
    capsys.readouterr()
    assert main(["campaign-report", str(tmp_path / "nothing")]) == 2
    assert "no campaign store" in capsys.readouterr().err


def test_run_one_records_instead_of_raising():
    sc = loads(edit(packaged("example2").read_text(), "t_final = 80.0", "t_final = 0.5"),
               "e.toml")
    run = worker.runner(sc, sc.options.replace(compiled=False))
    assert worker.runner(sc, sc.options.replace(compiled=False)) is run  # built once
    row = worker.run_one(run, 0, {"plant.deadzone.ml": -1.0})
    assert row.status.value == "error" and "plant.deadzone.ml: must be > 0" in row.message
    assert row.kind == "error" and row.metrics is None
    row = worker.run_one(run, 1, {"plant.deadzone.ml": 1.5})
    assert row.status.value == "ok" and row.metrics.success is True and row.kind == ""
    assert row.metrics.status == "success" and row.metrics.certificate is not None
    # the file's [metrics] windows are columns; a 0.5 s run covers none of them
    assert row.metrics.column("max_abs_error_0_10") is None
    assert not row.worker.endswith("/compiled")
    json.dumps(row.to_json())  # what the store keeps is plain JSON


def test_store_rows_have_kinds_and_window_metrics(tmp_path):
    """A run stopped by its state bound is "failed" with the Status label as its kind; the
    scenario's [metrics] windows are stored (None where a run does not cover them)."""
    grid = ('[campaign.parameters]\n"plant.x0[1]" = { dist = "grid", values = [0.0, 999.0] }\n'
            '"plant.deadzone.br" = { dist = "uniform", low = 4.0, high = 6.0 }\n')
    f = campaign_file(tmp_path, runs=2, t_final=1.0, params=grid)
    text = edit(f.read_text(), "[campaign]", "state_bound = 1000.0\n[metrics]\n"
                "windows = [[0.2, 0.8], [0.5, 3.0]]\n[campaign]")
    f.write_text(edit(text, 'rank_by = "max_abs_error"', 'rank_by = "max_abs_error_0.2_0.8"'))
    sc = load(f)
    assert sc.options.state_bound == 1000.0 and sc.windows == ((0.2, 0.8), (0.5, 3.0))
    summary = C.run_campaign(sc, tmp_path / "o", backend=C.Backend(workers=1), progress=False,
                             compiled=False)
    assert summary.counts == {"ok": 2, "failed": 2, "error": 0}
    assert summary.kinds == {"state_bound": 2}
    assert "0 errors (state_bound 2) of 4 runs" in summary.line()
    got = rows(tmp_path / "o")
    ok = [r for r in got if r.status.value == "ok"]
    failed = [r for r in got if r.status.value == "failed"]
    assert [r.drawn["plant.x0[1]"] for r in ok] == [0.0, 0.0]
    assert all(r.kind == "" for r in ok)
    for r in ok:
        m = r.metrics
        assert m.column("max_abs_error_0.2_0.8") > 0 and m.column("max_abs_error_0.5_3") is None
    for r in failed:
        assert r.drawn["plant.x0[1]"] == 999.0 and r.kind == "state_bound"
        assert r.metrics.status == "state_bound" and r.metrics.success is False
        assert r.metrics.column("max_abs_error_0.2_0.8") is None  # stopped before 0.2 s
        stop = re.search(r"at t = ([0-9.e+-]+) s", r.message)
        assert stop and float(stop.group(1)) < 0.2            # before the first window
    md = (tmp_path / "o" / "summary.md").read_text()
    assert "## The 2 worst runs by max_abs_error_0.2_0.8" in md
    assert "Runs that failed (2)" in md


def test_compiled_campaign_gives_the_same_runs(tmp_path, monkeypatch):
    """The one test of the compiled path: the same metrics as the interpreter, number for
    number, from workers that say they ran compiled code (CasADi's CVODES); and, where SUNDIALS
    is found, the native driver's runs from workers that say so, the same to the tolerance."""
    if compiled_code.compiler() is None or not compiled_code.enabled():
        pytest.skip("no C compiler, or compiled code turned off")
    sc = load(campaign_file(tmp_path, runs=3))
    (tmp_path / "cwd").mkdir()
    monkeypatch.chdir(tmp_path / "cwd")
    one = C.Backend(workers=1)
    vm = C.run_campaign(sc, tmp_path / "vm", backend=one, progress=False, compiled=False)
    base = sc.options
    sc.options = base.replace(integrator="casadi")
    cc = C.run_campaign(sc, tmp_path / "cc", backend=one, progress=False, compiled=True)
    assert vm.counts == cc.counts == {"ok": 3, "failed": 0, "error": 0}
    vm, cc = rows(tmp_path / "vm"), rows(tmp_path / "cc")
    assert all(r.worker.endswith("/compiled") for r in cc)
    assert not any(r.worker.endswith(("/compiled", "/native")) for r in vm)
    assert [r.drawn for r in vm] == [r.drawn for r in cc]
    assert [r.metrics for r in vm] == [r.metrics for r in cc]  # bit for bit
    if isinstance(native.sundials(), native.Sundials):
        sc.options = base
        assert C.run_campaign(sc, tmp_path / "nc", backend=one, progress=False).counts["ok"] == 3
        nc = rows(tmp_path / "nc")
        assert all(r.worker.endswith("/native") for r in nc)
        unit = base.rtol + base.atol  # the tolerance on x1 (|x1| < 1), measured: 0.2 units
        for a, b in zip(nc, cc, strict=True):
            assert abs(a.metrics.column("max_abs_error") - b.metrics.column("max_abs_error")) \
                <= 10 * unit
    assert not list((tmp_path / "cwd").iterdir())  # nothing left in the working folder


# -- nothing left behind ------------------------------------------------------------------------
def _session(sid: int) -> list[str]:
    """The live processes of a session (Linux), as ``pid command`` strings."""
    out = []
    for d in Path("/proc").iterdir():
        if not d.name.isdigit():
            continue
        try:
            stat = (d / "stat").read_text()
            cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()[:100]
        except OSError:
            continue
        fields = stat[stat.rindex(")") + 2:].split()
        if int(fields[3]) == sid and fields[0] not in "ZX":  # zombies have exited
            out.append(f"{d.name} {cmd}")
    return out


def _start(tmp_path: Path, tmp: Path, how: str) -> tuple[subprocess.Popen, Path, Path]:
    f = campaign_file(tmp_path, runs=60, t_final=20.0, dt=0.1)
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": hold.PYTHONPATH, "TMPDIR": str(tmp)}
    if how == "cli":  # the command line: workers forked from the prepared runner
        cmd = hold.command(3, ["campaign", str(f), "--out", str(out), "--workers", "2",
                               "--no-progress"])
    else:  # from Python, with a forkserver (as in a process that runs other threads)
        script = tmp_path / "run.py"
        script.write_text("from hold import hold_after\n"
                          "from rabc.campaign import Backend, run_campaign"
                          "\nfrom rabc.scenarios import load\nif __name__ == '__main__':\n"
                          f"    hold_after(3)\n    run_campaign(load({str(f)!r}), {str(out)!r}, "
                          f"progress=False, backend=Backend(workers=2, mp_context={how!r}))\n")
        cmd = [sys.executable, str(script)]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)
    hold.wait_until_held(proc, 3)  # stopped with exactly 3 runs stored
    return proc, out, tmp


def _gone_within(sid: int, seconds: float) -> list[str]:
    deadline = time.monotonic() + seconds
    while (left := _session(sid)) and time.monotonic() < deadline:
        time.sleep(0.1)
    return left


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
@pytest.mark.parametrize("how", ["cli", "forkserver"])
def test_a_killed_campaign_leaves_no_process_and_no_temporary_file(tmp_path, private_tmp, how):
    proc, _out, tmp = _start(tmp_path, private_tmp, how)
    try:
        assert len(_session(proc.pid)) >= 3  # the command and its two workers (and helpers)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
        left = _gone_within(proc.pid, 5.0)  # workers, forkserver, resource tracker
        assert not left, left
        assert sorted(p.name for p in tmp.iterdir()) == []
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_ctrl_c_stops_the_workers_at_once_and_keeps_the_finished_runs(tmp_path, private_tmp):
    proc, out, tmp = _start(tmp_path, private_tmp, "cli")
    try:
        os.killpg(proc.pid, signal.SIGINT)  # what Ctrl-C in a terminal does
        _, err = proc.communicate(timeout=30)
        assert proc.returncode == 130, err
        saved = len(rows(out))
        assert saved == 3
        assert (f"rabc campaign: interrupted; {saved} of 60 runs are saved in "
                f"{out / C.STORE_NAME}; run the same command again to resume") in err, err
        assert "KeyboardInterrupt" not in err and "Traceback" not in err
        assert all(r.status.value == "ok" for r in rows(out))  # no run cut short as failed
        assert not _gone_within(proc.pid, 5.0)
        assert sorted(p.name for p in tmp.iterdir()) == []
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)


@pytest.mark.parametrize("how", ["cli", "forkserver"])
def test_a_finished_campaign_leaves_no_temporary_file(tmp_path, private_tmp, how):
    f = campaign_file(tmp_path, runs=4)
    out, tmp = tmp_path / "out", private_tmp
    env = {**os.environ, "PYTHONPATH": str(Path(rabc.__file__).parents[1]), "TMPDIR": str(tmp)}
    code = ("from rabc.campaign import Backend, run_campaign\nfrom rabc.scenarios import load\n"
            f"run_campaign(load({str(f)!r}), {str(out)!r}, progress=False, backend=Backend("
            f"workers=2, mp_context={'fork' if how == 'cli' else how!r}))\n")
    cmd = ([sys.executable, "-m", "rabc", "campaign", str(f), "--out", str(out), "--workers",
            "2", "--no-progress"] if how == "cli" else [sys.executable, "-c", code])
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert len(rows(out)) == 4
    assert sorted(p.name for p in tmp.iterdir()) == []
