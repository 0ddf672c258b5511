"""Numerical failure: a run stops with a status and a message naming the time and the signal,
and keeps its partial Result (``success=False``)."""

import dataclasses
import re

import casadi as ca
import numpy as np
import pytest

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Plant,
    Reference,
    Status,
    StrictFeedbackSystem,
)
from rabc.simulation.budget import STIFF_ADVICE
from rabc.simulation.failures import describe_failure
from rabc.study import example1

TIME = r"t = ([0-9.e+-]+) s"


def negate_command(loop):
    """The same loop with the command's sign flipped: positive feedback, a diverging loop."""
    law = loop.law
    f = law.function
    args = [ca.MX.sym(nm, f.size1_in(i)) for i, nm in enumerate(f.name_in())]
    v, xi_dot, sig = f(*args)
    g = ca.Function(f.name(), args, [-v, xi_dot, sig], f.name_in(), f.name_out())
    return ClosedLoop(loop.plant, dataclasses.replace(law, function=g), loop.reference)


def first_order_loop(phi=None, disturbance=None, x0=0.0):
    system = StrictFeedbackSystem(1, phi or (lambda x, t: [[ca.tanh(x[0])]]), [0.0], [1.0],
                                  DeadZoneModel.symmetric(1.0))
    plant = Plant(system, theta=[0.5], deadzone=DeadZone(1.0, 1.0, 1.0, -1.0), x0=[x0],
                  disturbance=disturbance)
    return ClosedLoop(plant, RABC(k=2.0).synthesize(system), Reference(lambda t: 0.5 * ca.sin(t)))


def assert_partial(res, t_final, status):
    """A partial result: consistent arrays, stopped before ``t_final``, at the time it says."""
    assert not res.success and res.status == status, (res.status, res.message)
    assert res.time.size >= 1 and res.time[-1] < t_final
    for name, sig in res.signals.items():
        assert sig.shape == res.time.shape, name
    times = [float(t) for t in re.findall(TIME, res.message)]
    assert times, res.message
    dt = res.options.dt
    assert res.time[-1] <= times[0] + 1e-12 and times[0] - res.time[-1] <= dt + 1e-9, (
        res.time[-1], res.message)


def test_diverging_loop_leaves_the_state_bound():
    res = negate_command(example1.loop("rabc")).simulate(10.0)
    assert_partial(res, 10.0, Status.STATE_BOUND)
    m = re.fullmatch(r"state (\S+) left the bound ±1e\+08 \(state_bound; value ([0-9.e+-]+)\) "
                     r"at " + TIME, res.message)
    assert m, res.message
    name, value, t_bad = m.group(1), float(m.group(2)), float(m.group(3))
    assert abs(value) > 1e8
    assert np.all(np.abs(res.signals[name]) <= 1e8)  # every kept point is inside the bound
    assert t_bad == pytest.approx(res.time[-1] + res.options.dt)


def test_state_bound_of_one_state():
    res = example1.loop("rabc").simulate(10.0, state_bound={"x1": 0.6})
    assert_partial(res, 10.0, Status.STATE_BOUND)
    assert re.fullmatch(r"state x1 left the bound ±0\.6 \(state_bound; value 0\.6[0-9]*\) "
                        r"at " + TIME, res.message), res.message
    assert np.max(np.abs(res["x1"])) <= 0.6
    assert np.max(np.abs(res["kappa[0]"])) > 0.6  # the other states keep the default bound


def test_state_bound_of_an_unknown_state():
    with pytest.raises(ValueError, match=re.escape(
            "state_bound names unknown state(s) 'x2'; the states are x1, vartheta[0], "
            "kappa[0], eta[0]")):
        example1.loop("rabc").simulate(1.0, state_bound={"x2": 1.0})


def test_initial_state_outside_the_bound():
    res = example1.loop("rabc").simulate(1.0, state_bound=1e-3)
    assert res.status == Status.STATE_BOUND and res.time.tolist() == [0.0]
    assert res.message == ("state vartheta[0] left the bound ±0.001 (state_bound; value 0.5) "
                           "at t = 0 s (the initial state)")


def test_nan_in_a_signal_names_the_signal_and_the_time():
    # d(t) = sqrt(1 - t) is NaN after t = 1 s
    loop = first_order_loop(disturbance=lambda x, t: [ca.sqrt(1.0 - t)])
    res = loop.simulate(3.0)
    assert_partial(res, 3.0, Status.NONFINITE)
    assert re.fullmatch(r"signal d1 became NaN or Inf at t = 1 s; the integrator stopped at "
                        + TIME + r" \(CV_[A-Z_]+\)", res.message), res.message
    assert res.time[-1] >= 1.0 - res.options.dt - 1e-12  # every point before it is kept


@pytest.mark.parametrize("case", ["escape", "positive feedback"])
def test_integrator_failure_names_time_and_largest_state(case):
    if case == "escape":  # ẋ = u + θ tanh(x) + exp(x²) escapes whatever the command
        loop = first_order_loop(disturbance=lambda x, t: [ca.exp(x[0] ** 2)], x0=1.0)
    else:  # ẋ = u + θ x² with the command's sign flipped
        loop = negate_command(first_order_loop(phi=lambda x, t: [[x[0] ** 2]], x0=0.5))
    res = loop.simulate(10.0)
    assert_partial(res, 10.0, Status.INTEGRATOR_FAILURE)
    # (a session that fails at its first step has no step size to give)
    m = re.fullmatch(r"integrator failed at " + TIME + r" \(CV_[A-Z_]+(, step size [0-9.e+-]+)?\); "
                     r"the largest state at t = ([0-9.]+) s was (\S+) = ([0-9.e+-]+); the closed "
                     r"loop is likely unstable or ill-conditioned there; try lower gains k or "
                     r"adaptation rates \(Gamma, gamma\), or an x0 nearer y_d\(0\)", res.message)
    assert m, res.message
    t_last, name, value = float(m.group(3)), m.group(4), float(m.group(5))
    assert t_last == pytest.approx(res.time[-1])
    assert value == pytest.approx(res.signals[name][-1], rel=1e-3)
    print(res.message, f"({res.stats.nsteps} steps)")


BUDGET = (r"step budget exhausted at " + TIME + r" of t_final = 5 s: the next output step needs "
          r"more steps than are left of max_steps = {} \(the default is 2 000 000\); the "
          r"largest state at t = ([0-9.e+-]+) s was \S+ = [0-9.e+-]+; "
          + re.escape(STIFF_ADVICE) + r"; raise max_steps only for a run that is otherwise as "
          r"wanted")


def test_an_output_step_that_needs_more_than_the_budget():
    res = example1.loop("rabc").simulate(5.0, dt=1.0, max_steps=60)
    assert res.status == Status.STEP_BUDGET and res.time.tolist() == [0.0]
    assert re.fullmatch(BUDGET.format(60), res.message), res.message
    assert "the largest state at t = 0 s was vartheta[0] = 0.5" in res.message
    assert res.stats.nsteps == 60


def test_other_integrator_failures_name_time_and_largest_state():
    # CVODES's convergence and error-test failures share one message
    loop = example1.loop("rabc")
    s = loop.initial_state()
    status, msg = describe_failure(loop, 1.25, 1.2, s, loop.pack(), "CV_CONV_FAILURE",
                                   {"hcur": 1e-9}, 0.01)
    assert status == Status.INTEGRATOR_FAILURE
    assert msg == ("integrator failed at t = 1.25 s (CV_CONV_FAILURE, step size 1e-09); the "
                   "largest state at t = 1.2 s was vartheta[0] = 0.5; the closed loop is likely "
                   "unstable or ill-conditioned there; try lower gains k or adaptation rates "
                   "(Gamma, gamma), or an x0 nearer y_d(0)")


def test_step_budget():
    # max_steps is the run's total, counted while integrating: the run stops before it would
    # take more, and says where
    loop = example1.loop("rabc")
    full = loop.simulate(5.0).stats.nsteps
    for budget in (50, full // 2, full - 1):
        res = loop.simulate(5.0, max_steps=budget)
        assert_partial(res, 5.0, Status.STEP_BUDGET)
        assert re.fullmatch(BUDGET.format(budget), res.message), res.message
        assert res.stats.nsteps == budget


def test_a_generous_budget_is_not_hit():
    loop = example1.loop("rabc")
    full = loop.simulate(5.0)
    res = loop.simulate(5.0, max_steps=full.stats.nsteps)
    assert res.success, res.message
    assert res.stats.nsteps == full.stats.nsteps  # one session: the budget changes nothing


def test_failed_runs_keep_their_parameters_and_stats():
    res = example1.loop("rabc").simulate(5.0, max_steps=50, params={"k": 50.0})
    assert not res.success and res.params["k"] == [50.0]
    # nsteps counts every step taken, those of the output step that ran out included, whose
    # evaluations CVODES does not report
    assert res.stats.nsteps == 50 and res.stats.nfev > 0
    assert (res.options.rtol, res.options.atol, res.options.max_steps) == (1e-8, 1e-10, 50)
    assert "step_budget: step budget exhausted" in repr(res)
