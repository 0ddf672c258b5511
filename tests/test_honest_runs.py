"""No success over garbage: options outside CF-RABC's stable region are refused, a runaway or a
plant that never received an input is warned about, and a coupling that crosses zero along
the run fails the verdict, named with the time it crossed."""

from __future__ import annotations

from typing import ClassVar

import casadi as ca
import numpy as np
import pytest

from rabc import RABC, Outcome, StrictFeedbackSystem
from rabc.analysis.couplings import coupling_crossing
from rabc.analysis.health import RUNAWAY_FACTOR, health_warnings, motion_warnings
from rabc.analysis.verdict import FAILS, verdict
from rabc.campaign import Backend, Store, run_campaign
from rabc.design.cfrabc import CFRABC
from rabc.errors import ParameterError
from rabc.scenarios import ScenarioError, loads
from rabc.study import example2
from tests.test_physical import GAINS, MOTOR, loop_for, physical_system


@pytest.mark.parametrize("scale", [0.1, 0.5, -1.0])
def test_omega_scale_at_or_below_the_stability_line_is_refused(scale):
    with pytest.raises(ParameterError, match=r"omega_scale must be > 0.5, got") as exc:
        CFRABC(k=[200.0, 20.0], omega_scale=scale).synthesize(example2.system())
    assert exc.value.name == "omega_scale"
    law = CFRABC(k=[200.0, 20.0], zeta=1.0, omega_scale=0.51).synthesize(example2.system())
    assert law.params.defaults["omega_n"].tolist() == pytest.approx([0.51 * 200.0])


def test_a_scenario_with_a_slow_omega_scale_is_refused_at_its_key():
    text = MOTOR.replace('type = "rabc"', 'type = "cf-rabc"\nomega_scale = 0.1')
    with pytest.raises(ScenarioError, match=r"motor.toml:\d+:\d+: controller.omega_scale: "
                                            r"omega_scale must be > 0.5"):
        loads(text, "motor.toml").loop()


def test_a_runaway_and_a_plant_without_input_are_warned_about():
    t = np.linspace(0.0, 4.0, 401)
    yd = 0.5 * np.sin(t)
    steady = {"z1": 0.01 * np.cos(t), "yd": yd, "u": yd, "v": yd + 1}
    assert motion_warnings(steady, t) == ()
    # the error may start large (|e(0)| counts) and reach what a still output gives
    still = {"z1": 0.3 - yd, "yd": yd, "u": yd, "v": yd + 1}
    assert motion_warnings(still, t) == ()
    run = {"z1": 0.3 - yd + np.where(t > 2.0, 50 * (t - 2.0), 0.0), "yd": yd, "u": yd, "v": yd}
    (w,) = motion_warnings(run, t)
    assert w.kind == "runaway" and "(|e(0)| + 2 max |y_d| = 1.3)" in w.message
    assert "from t = 2.27 s on" in w.message  # 0.3 - yd + 50 (t - 2) > 13 from t = 2.27 on
    # an error of a few times a small reference's size (a short run's transient) is not one
    short = {"z1": 5 * (0.3 + 2 * 0.5) * np.sin(t) ** 2, "yd": yd, "u": yd, "v": yd}
    assert motion_warnings(short, t) == ()
    dead = {"z1": -yd, "yd": yd, "u": 0 * t, "v": 0.1 * yd}
    (w,) = motion_warnings(dead, t)
    assert w.kind == "no_input" and "never left the dead-zone" in w.message
    frozen = {"z1": -yd, "yd": yd, "v": 0 * t + 2.0}
    assert [w.kind for w in motion_warnings(frozen, t)] == ["no_input"]


def test_a_filter_limited_to_nothing_is_warned_about_in_the_verdict():
    """xc_max = 1e-300 holds the filters' outputs at zero: the command never leaves the
    dead-zone, the run integrates and its certificate holds, and the verdict says so."""
    text = MOTOR.replace('type = "rabc"', 'type = "cf-rabc"\nxc_max = 1e-300').replace(
        "t_final = 2.0", "t_final = 0.5")
    sc = loads(text, "motor.toml")
    loop = sc.loop()
    res = loop.simulate(0.5)
    assert res.success and np.all(res.signals["u"] == 0)
    v = verdict(Outcome(res), loop.law)
    assert v.ok and [w.kind for w in v.warnings if w.kind == "no_input"] == ["no_input"]


#: CF-RABC on Example 2 with omega_n = 30, below the stable line 0.5 k1 = 100: over 3 s the
#: error grows a hundred times past what a still output gives, and the run still reaches t_final.
RUNAWAY = """base = "example2.toml"
name = "slow-filter"
[controller]
type = "cf-rabc"
omega_n = 30.0
[simulation]
t_final = 3.0
[campaign]
runs = 2
seed = 3
[campaign.parameters]
"plant.deadzone.br" = { dist = "uniform", low = 4.9, high = 5.1 }
"""
#: The filters limited to nothing: the command never leaves the motor's dead-zone.
NO_INPUT = MOTOR.replace('type = "rabc"', 'type = "cf-rabc"\nxc_max = 1e-300').replace(
    "t_final = 2.0", "t_final = 0.5") + """[campaign]
runs = 2
seed = 3
[campaign.parameters]
"plant.deadzone.br" = { dist = "uniform", low = 0.55, high = 0.65 }
"""


def test_the_simulate_verdict_gives_a_runaway_once_with_its_onset():
    res = loads(RUNAWAY, "slow.toml").loop().simulate(3.0)
    assert res.success
    e, yd = np.abs(res.signals["z1"]), np.abs(res.signals["yd"])
    assert e.max() > RUNAWAY_FACTOR * (e[0] + 2 * yd.max())  # the run does run away
    v = verdict(Outcome(res), loads(RUNAWAY, "slow.toml").loop().law)
    (w,) = [w for w in v.warnings if w.kind == "runaway"]
    assert "from t = " in w.message  # the signals' warning, with the time it starts


@pytest.mark.parametrize(("text", "kind"), [(RUNAWAY, "runaway"), (NO_INPUT, "no_input")])
def test_a_campaign_counts_runaways_and_runs_without_input(tmp_path, text, kind):
    """A campaign reads its warnings from the stored metrics rows: those carry what the
    runaway and no-input warnings need, and the counts agree with the runs' own signals."""
    summary = run_campaign(loads(text, "c.toml"), tmp_path, backend=Backend(workers=1),
                           progress=False)
    store = Store(tmp_path, readonly=True)
    try:
        rows = [r for r in store.rows() if r.ok]
    finally:
        store.close()
    assert len(rows) == 2
    for r in rows:  # the stored row warns as the run's signals do
        assert kind in [w.kind for w in health_warnings(dict(r.metrics.columns()))]
    sc = loads(text, "c.toml")
    res = sc.loop().simulate(sc.t_final)
    assert kind in [w.kind for w in motion_warnings(res.signals, res.time)]
    assert summary.warnings[kind] == 2
    assert "health warnings in 2 of the 2 runs" in summary.line()
    md = (tmp_path / "summary.md").read_text()
    assert f"| {kind.replace('_', ' ')} | 2 |" in md


def _crossing_system():
    """The tests' physical plant with ``g1 = cos(4 t)``: positive at t = 0 (so the file-level
    check passes), zero at t = π/8."""
    return physical_system(g1=lambda x, t: ca.cos(4 * t) + 0 * x[0])


def test_a_coupling_that_crosses_zero_along_the_run_fails_the_verdict_with_its_time():
    res = loop_for(physical_system()).simulate(1.0)  # a run whose states we re-read
    assert res.success
    law = RABC(**GAINS).synthesize(_crossing_system())
    c = coupling_crossing(res, law.system)
    assert c is not None and c.index == 0
    dt = float(np.max(np.diff(res.time)))
    assert np.pi / 8 <= c.time <= np.pi / 8 + dt
    assert "coupling g1 changes sign at t = " in c.message
    v = verdict(Outcome(res), law)
    bad = [ch for ch in v.checks if ch.name == "couplings"]
    assert len(bad) == 1 and bad[0].outcome == FAILS and "g1" in bad[0].detail
    assert not v.ok
    # the same run judged with its own, positive, couplings has no such check
    assert all(ch.name != "couplings" for ch in verdict(Outcome(res), loop_for(
        physical_system()).law).checks)


def test_a_run_stopped_where_a_coupling_vanishes_names_it():
    class Stopped:  # the last output point sits just before the zero of g1 = cos(4 t)
        time = np.linspace(0.0, np.pi / 8 - 1e-4, 50)
        signals: ClassVar = {"x1": 0 * time, "x2": 0 * time}
        success = False

    c = coupling_crossing(Stopped(), _crossing_system())
    assert c is not None and c.index == 0 and "where the run stopped" in c.message
    Stopped.success = True  # a run that reached its horizon there is not judged by it
    assert coupling_crossing(Stopped(), _crossing_system()) is None


def test_a_coupling_is_checked_on_the_state_bound_along_the_run():
    """g1 = 1 + x1 t: positive at t = 0 everywhere, negative at x1 = -1 once t > 1; the run
    stays near x1 = 0, the state bound [-1, 1] reaches it."""
    def g1(x, t):
        return 1 + x[0] * t

    class Run:
        time = np.linspace(0.0, 2.0, 201)
        signals: ClassVar = {"x1": 0 * time, "x2": 0 * time}
        success = True

    free = physical_system(g1=g1)
    assert coupling_crossing(Run(), free) is None
    bounded = StrictFeedbackSystem(**{**{k: getattr(free, k) for k in (
        "n", "phi", "theta_min", "theta_max", "deadzone", "f", "g")},
        "region": [(-1.0, 1.0), None]})
    c = coupling_crossing(Run(), bounded)
    assert c is not None and "on the state bound" in c.message and 1.0 <= c.time <= 1.1
