"""Budgets that bound a run: ``max_steps`` is the run's total, counted while integrating, and
``timeout`` stops a run after its wall time, with its own status, keeping what it reached.

The stiff loop is the fourth-order chain with ``k = [20, 20, 20, 20]`` and ``Γ = 1``: it takes
CVODES about two million steps per second of simulated time, so that without a bound a run of
20 s takes many minutes. It runs interpreted here (no C compilation in the tests).
"""

from __future__ import annotations

import time

import pytest
from edits import edit

from rabc.cli import main
from rabc.scenarios import load
from rabc.simulation.budget import SLICE, Budget, progress_to
from rabc.simulation.result import Status
from rabc.study import example1

STIFF = """\
name = "stiff4"
description = "fourth-order chain, k = 20 at every step"

[plant]
order = 4
states = ["x1", "x2", "x3", "x4"]
disturbance = ["0", "0", "0", "d_amp * sin(t)"]
constants = { d_amp = 0.02 }
[plant.theta.th1]
true = 0.05
min = -1.0
max = 1.0
phi = ["sin(x1)", "0", "0", "0"]
[plant.theta.th2]
true = 0.05
min = -1.0
max = 1.0
phi = ["0", "sin(x2)", "0", "0"]
[plant.theta.th3]
true = 0.05
min = -1.0
max = 1.0
phi = ["0", "0", "sin(x3)", "0"]
[plant.theta.th4]
true = 0.05
min = -1.0
max = 1.0
phi = ["0", "0", "0", "sin(x4)"]
[plant.deadzone]
mr = 1.0
ml = 1.0
br = 0.1
bl = -0.1
model = "known_slopes"

[reference]
expression = "0.2 * sin(0.5 * t)"

[controller]
type = "rabc"
k = [20.0, 20.0, 20.0, 20.0]
c = 1.0
k_s = 1.0
eps = 0.1
Theta_min = 0.0
Theta_max = 5.0
Gamma = 1.0
gamma = 1.0
M = 10.0
delta = { a3 = 5000.0, a1 = 1.0, a2 = 1.0 }

[simulation]
t_final = 20.0
dt = 0.01
"""


@pytest.fixture()
def stiff_file(tmp_path, monkeypatch):
    monkeypatch.setenv("RABC_COMPILE", "0")
    f = tmp_path / "stiff4.toml"
    f.write_text(STIFF)
    return f


def _stiff(path):
    sc = load(str(path))
    return sc, sc.loop()


@pytest.mark.filterwarnings("ignore::rabc.simulation.compiled.CompiledCodeWarning")
def test_max_steps_is_the_runs_total(stiff_file):
    sc, loop = _stiff(stiff_file)
    for budget in (3000, 7000):
        res = loop.simulate(sc.t_final, options=sc.options.replace(max_steps=budget))
        assert res.status == Status.STEP_BUDGET, res.message
        assert res.stats.nsteps == budget  # every step counted, none beyond
        assert 0 < res.time[-1] < 1.0 and res.time.size == len(res["x1"])
        assert f"max_steps = {budget} (the default is 2 000 000)" in res.message
        assert f"at t = {res.time[-1]:.6g} s of t_final = 20 s" in res.message


@pytest.mark.filterwarnings("ignore::rabc.simulation.compiled.CompiledCodeWarning")
def test_timeout_stops_the_run_and_keeps_what_it_reached(stiff_file):
    sc, loop = _stiff(stiff_file)
    t0 = time.perf_counter()
    res = loop.simulate(sc.t_final, options=sc.options.replace(timeout=1.0))
    wall = time.perf_counter() - t0
    assert res.status == Status.TIMEOUT and res.status.label == "timeout"
    assert wall < 1.0 + 2.0, wall  # checked between sessions sized by the time left
    assert 0 < res.time[-1] < sc.t_final
    assert res.message.startswith(f"timeout: the run reached t = {res.time[-1]:.6g} s of "
                                  "t_final = 20 s in ")
    assert "(timeout = 1 s, " in res.message


def test_the_file_and_the_options_refuse_a_bad_timeout(tmp_path):
    from rabc import ParameterError, SampledOptions, ScenarioError, SimOptions
    with pytest.raises(ParameterError, match="timeout must be > 0, got -1"):
        SimOptions(timeout=-1.0)
    with pytest.raises(ParameterError, match="timeout must be finite, got inf"):
        SampledOptions(timeout=float("inf"))
    f = tmp_path / "s.toml"
    f.write_text(edit(STIFF, "dt = 0.01", "dt = 0.01\ntimeout = 0"))
    with pytest.raises(ScenarioError, match=r"simulation\.timeout: must be > 0, got 0"):
        load(str(f))


def test_an_ordinary_run_is_one_session_and_a_generous_timeout_changes_nothing():
    loop = example1.loop("rabc")
    full = loop.simulate(5.0)
    res = loop.simulate(5.0, timeout=600.0)
    assert res.success and res.stats.nsteps == full.stats.nsteps
    assert (res.states == full.states).all()


def test_the_plan_never_risks_more_than_is_left():
    b = Budget(max_steps=10_000, timeout=None, t_final=10.0)
    b.strict = True
    for used, need in ((0, 100), (9_000, 100), (9_950, 100), (5_000, 40_000)):
        b.used, b.need = used, need
        m, cap = b.plan(intervals=1000)
        assert 1 <= m <= 1000 and 1 <= cap <= b.steps_left
        assert m * cap <= b.steps_left
    b = Budget(max_steps=10**9, timeout=None, t_final=10.0)
    m, cap = b.plan(intervals=10**6)
    assert m * cap <= max(SLICE, cap)


@pytest.mark.filterwarnings("ignore::rabc.simulation.compiled.CompiledCodeWarning")
def test_progress_is_reported_for_a_long_run(stiff_file, monkeypatch):
    import rabc.simulation.budget as budget
    monkeypatch.setattr(budget, "PROGRESS_AFTER", 0.0)
    sc, loop = _stiff(stiff_file)
    seen = []
    with progress_to(lambda t, T, wall: seen.append((t, T))):
        loop.simulate(sc.t_final, options=sc.options.replace(max_steps=5000))
    assert seen and all(T == 20.0 for _, T in seen)
    assert [t for t, _ in seen] == sorted(t for t, _ in seen)


@pytest.mark.filterwarnings("ignore::rabc.simulation.compiled.CompiledCodeWarning")
def test_simulate_timeout_on_the_command_line(stiff_file, tmp_path, capsys):
    out = tmp_path / "o"
    t0 = time.perf_counter()
    code = main(["simulate", str(stiff_file), "--timeout", "1", "--out", str(out)])
    wall = time.perf_counter() - t0
    cap = capsys.readouterr()
    assert code == 1
    assert "timeout: the run reached t = " in cap.out and "Traceback" not in cap.err
    assert (out / "signals.csv").exists() and (out / "metrics.csv").exists()
    assert wall < 60, wall  # building the loop, 1 s of integration, the outputs


@pytest.mark.parametrize("bad", ["0", "-1", "inf", "nan", "soon"])
def test_a_bad_timeout_on_the_command_line_is_refused(bad, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(["simulate", "example1", "--timeout", bad, "--out", str(tmp_path / "o")])
    assert exc.value.code == 2
    assert "--timeout: must be a number of seconds > 0" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@pytest.mark.filterwarnings("ignore::rabc.simulation.compiled.CompiledCodeWarning")
def test_a_campaign_records_timed_out_runs_and_goes_on(stiff_file, tmp_path, capsys):
    text = edit(STIFF, "t_final = 20.0", "t_final = 2.0") + """
[campaign]
runs = 2
seed = 1
[campaign.parameters]
"plant.constants.d_amp" = { dist = "uniform", low = 0.01, high = 0.03 }
"""
    f = tmp_path / "c.toml"
    f.write_text(text)
    out = tmp_path / "o"
    code = main(["campaign", str(f), "--timeout", "0.5", "--workers", "1", "--no-progress",
                 "--no-compile", "--out", str(out)])
    cap = capsys.readouterr()
    assert code == 1, cap.err  # no run reached t_final
    assert "0 ok, 2 failed" in cap.out, cap.out
    summary = (out / "summary.md").read_text()
    assert "timeout" in summary
