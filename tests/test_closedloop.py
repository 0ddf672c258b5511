"""Closed-loop simulation: the paper's RABC results, accuracy, one CVODES session per run, and
an independent reference."""

import casadi as ca
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    SimOptions,
    StrictFeedbackSystem,
)
from rabc.study import example1, example2

OPTIONS = example1.scenario().options  # the study's: dt 0.01, rtol 1e-8, atol 1e-10


@pytest.fixture(scope="module")
def ex1():
    return example1.loop("rabc").simulate(80.0, options=OPTIONS)


@pytest.fixture(scope="module")
def ex2():
    return example2.loop("rabc").simulate(80.0, options=OPTIONS)


def test_the_study_settings_are_the_defaults():
    assert OPTIONS == example2.scenario().options == SimOptions()
    assert (OPTIONS.dt, OPTIONS.rtol, OPTIONS.atol) == (0.01, 1e-8, 1e-10)


def test_example1_rabc_steady_state(ex1):
    assert ex1.success
    assert ex1.max_abs_error(70, 80) <= 1e-4  # the paper's Fig. 3 shows < 1e-3


def test_example2_rabc_steady_state_and_transient(ex2):
    assert ex2.success
    assert ex2.max_abs_error(50, 80) <= 1e-4
    assert ex2.max_abs_error() <= 2e-3  # Fig. 7: within about ±1.5e-3


@pytest.mark.parametrize("name", ["ex1", "ex2"])
def test_the_plant_and_the_error_are_accurate_in_units_of_the_tolerance(name, request):
    """Against the same loop integrated a hundred times tighter, the plant's states and the
    tracking error, pointwise over 80 s, in units of the solver's tolerance rtol |x| + atol.
    CVODES bounds the local error by one unit; the global error measured at most 45 units
    (Example 1) and 272 (Example 2, in x2). (The estimates are not compared: the projection
    makes them sensitive, 1e4 units in Example 2's ϑ, without changing the plant.) A step that
    integrated a wrong right-hand side, or skipped an output, would be off by orders of
    magnitude more."""
    res = request.getfixturevalue(name)
    example = example1 if name == "ex1" else example2
    ref = example.loop("rabc").simulate(
        80.0, options=OPTIONS.replace(rtol=OPTIONS.rtol / 100, atol=OPTIONS.atol / 100))
    n = example.scenario().order
    tol = OPTIONS.rtol * np.abs(ref.states[:n]) + OPTIONS.atol
    assert np.max(np.abs(res.states[:n] - ref.states[:n]) / tol) <= 1000
    assert np.max(np.abs(res.error - ref.error) / tol[0]) <= 1000


@pytest.mark.parametrize("example", [example1, example2])
def test_one_cvodes_session_per_run(example):
    """simulate() takes exactly the steps of one plain CVODES call on the loop's right-hand side
    (same tolerances, same output grid) and returns its states (CasADi's CVODES; the native
    driver's steps are compared with these in test_native.py)."""
    loop = example.loop("rabc")
    res = loop.simulate(20.0, options=OPTIONS.replace(integrator="casadi"))
    sym = loop.symbols
    grid = res.time
    F = ca.integrator("plain", "cvodes", {"x": sym.s, "t": sym.t, "p": sym.p, "ode": sym.ode},
                      0.0, grid[1:], {"abstol": OPTIONS.atol, "reltol": OPTIONS.rtol,
                                      "max_num_steps": OPTIONS.max_steps})
    out = F(x0=loop.initial_state(), p=loop.pack())
    assert res.stats.nsteps == F.stats()["nsteps"]
    assert res.stats.nfev == F.stats()["nfevals"]
    np.testing.assert_array_equal(res.states[:, 1:], np.asarray(out["xf"]))


def test_integrator_statistics_are_consistent(ex2):
    st = ex2.stats
    assert st.nsteps > 0 and st.nfev >= st.nsteps  # at least one evaluation per step
    assert st.njev == st.nlu  # a Jacobian at every linear-solver setup
    assert 0 <= st.n_error_test_failures < st.nsteps
    assert st.n_newton_iterations >= st.nsteps
    assert st.wall_s > 0


@pytest.mark.parametrize("name,window", [("ex1", (70, 80)), ("ex2", (50, 80))])
def test_halving_tolerances_changes_windowed_error_by_under_one_percent(name, window, request):
    a = request.getfixturevalue(name)
    loop = (example1 if name == "ex1" else example2).loop("rabc")
    b = loop.simulate(80.0, options=OPTIONS.replace(rtol=OPTIONS.rtol / 2, atol=OPTIONS.atol / 2))
    ea, eb = a.max_abs_error(*window), b.max_abs_error(*window)
    assert abs(ea - eb) / eb < 0.01
    assert b.stats.nsteps > a.stats.nsteps  # the tighter run did work of its own


def test_one_built_loop_serves_many_runs():
    loop = example2.loop("rabc")
    base = loop.simulate(10.0)
    other = loop.simulate(10.0, params={"br": 4.0, "bl": -2.0, "k": [100.0, 20.0]})
    again = loop.simulate(10.0)
    assert other.params["br"] == [4.0] and other.params["k"] == [100.0, 20.0]
    assert not np.allclose(base.error, other.error)
    np.testing.assert_array_equal(base.error, again.error)
    # the true values reach the plant only: the dead-zone output follows the new breakpoint
    v, u = other["v"], other["u"]
    inside = (v > -2.0) & (v < 4.0)
    assert np.all(u[inside] == 0.0)


def _scipy_example1(t_eval):
    """Example 1's RABC loop written out by hand from docs/theory.md (§3–§6, §9), with no
    rabc code."""
    k, c, ks, eps = 100.0, 1.0, 1.0, 0.01
    Gamma, gamma, M, m = 500.0, 500.0, 100.0, 1.0

    def proj(s, lo, hi, w):  # K = 1: g(r) = tanh(r + r³/3)
        def g(r):
            r = min(r, 30.0)
            return np.tanh(r + r**3 / 3)
        if s > hi:
            return hi + w * g((s - hi) / w)
        if s < lo:
            return lo - w * g((lo - s) / w)
        return s

    def yd(t):
        e = np.exp(-0.01 * t**3)
        return (np.arctan(np.sin(t)) * (1 - e),
                np.cos(t) / (1 + np.sin(t) ** 2) * (1 - e) + np.arctan(np.sin(t)) * 0.03 * t**2 * e)

    def rhs(t, s):
        x, vt, ka, b = s
        th, Th = proj(vt, 0.0, 5.0, 0.1), proj(ka, 0.0, 30.0, 0.1)
        y, dy = yd(t)
        z = x - y
        phi = np.tanh(x / 2)  # (1 - e^{-x}) / (1 + e^{-x})
        delta = 5000.0 / (t**2 + 1)
        u_d = dy - th * phi - k * z - ks * z * Th**2 / (ks * z * np.tanh(z / delta) * Th + delta)
        v = u_d / m + b * np.tanh(u_d / eps)
        u = max(v - 1.0, 0.0) + min(v + 1.0, 0.0)
        return [u + 1.0 * phi + 0.6 * np.sin(t),
                Gamma * c * phi * z,
                gamma * c * abs(z),
                c * M * (-m * np.tanh(v / eps)) * z]

    sol = solve_ivp(rhs, (0.0, t_eval[-1]), [0.0, 0.5, 0.5, 0.0], method="LSODA",
                    t_eval=t_eval, rtol=1e-10, atol=1e-12)
    assert sol.success, sol.message
    return sol.y[0] - yd(sol.t)[0], sol.y


def test_independent_scipy_integration_of_example1_agrees(ex1):
    e_ref, states = _scipy_example1(ex1.time)
    # pointwise, in units of the solver's tolerance on each state, rtol |x| + atol (the
    # reference is integrated a hundred times tighter, so its own error is negligible). CVODES
    # bounds the local error by one unit; over 80 s the global error measured 50 units for x
    # and 237, 219, 193 for ϑ, κ, η̂. A wrong term in either loop would differ by orders of
    # magnitude more (the tracking error itself is about 1e8 units).
    tol = OPTIONS.rtol * np.abs(states) + OPTIONS.atol
    assert np.max(np.abs(ex1.states - states) / tol) <= 500
    assert np.max(np.abs(ex1.error - e_ref) / tol[0]) <= 100
    ref_70_80 = np.max(np.abs(e_ref[ex1.window(70, 80)]))
    assert ex1.max_abs_error(70, 80) == pytest.approx(ref_70_80, rel=1e-3)


def third_order_loop():
    """n = 3, mismatched disturbances d1, d2 ≠ 0, a dead-zone with all four entries unknown."""
    system = StrictFeedbackSystem(
        n=3, phi=lambda x, t: [[ca.sin(x[0])], [x[1] * ca.cos(x[0])], [-x[2]]],
        theta_min=[0.0], theta_max=[2.0], deadzone=DeadZoneModel.all_unknown(0.5, 2.0, 2.0))
    plant = Plant(system, theta=[1.0], deadzone=DeadZone(1.2, 0.8, 0.5, -0.4), x0=[0.2, 0, 0],
                  disturbance=lambda x, t, c: [c["d1"] * ca.sin(t), c["d2"] * ca.cos(2 * t),
                                               c["d3"] * ca.sin(3 * t)],
                  constants={"d1": 0.1, "d2": 0.2, "d3": 0.3})
    spec = RABC(k=5.0, c=1.0, k_s=1.0, Gamma=2.0, gamma=2.0, M=1.0, eps=0.05,
                delta=Delta(1.0, 1.0, 1.0), Theta_max=20.0, theta_hat0=0.5, Theta_hat0=0.0,
                eta_hat0=[1.0, 0.0, 1.0, 0.0])
    return ClosedLoop(plant, spec.synthesize(system), Reference(lambda t: 0.5 * ca.sin(t)))


def test_third_order_plant_with_mismatched_disturbances_is_tracked():
    T = 20.0
    res = third_order_loop().simulate(T)
    assert res.success, res.message
    first, last = res.max_abs_error(0, T / 5), res.max_abs_error(4 * T / 5, T)
    assert last <= first / 10, (first, last)
    for name, sig in res.signals.items():
        assert np.all(np.isfinite(sig)), name
        assert np.max(np.abs(sig)) < 1e4, name
    # slope estimates stay inside their projection sets, so the inverse never divides by ~0
    assert np.min(res["theta_d_hat[0]"]) >= 0.5 - 0.1 and np.min(res["theta_d_hat[2]"]) >= 0.4
    print(f"third-order loop: {res.stats.nsteps} CVODES steps, max|v| = "
          f"{np.max(np.abs(res['v'])):.1f}, max|e| first/last fifth = {first:.3g}/{last:.3g}")


def test_failure_returns_partial_result_with_message():
    # a destabilising gain sign flips nothing in the spec; an absurd disturbance does the job
    loop = example2.loop("rabc")
    res = loop.simulate(20.0, params={"d_amp": 1e12}, state_bound=1e3)
    assert not res.success and res.status.label == "state_bound"
    assert "left the bound" in res.message and "t = " in res.message
    assert res.time[-1] < 20.0 and res.time.size == res.error.size
