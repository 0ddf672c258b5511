"""The stepping controller: same law as simulation, Euler/RK4 updates, state, guards."""

import numpy as np
import pytest

from rabc import (
    RABC,
    ControllerRuntime,
    DeadZoneModel,
    Discretisation,
    SampledOptions,
    StrictFeedbackSystem,
    step_function,
)
from rabc.deploy.codegen import c_sources
from rabc.design.discrete import guard_bounds
from rabc.study import example1, example2


@pytest.fixture(scope="module")
def loop2():
    return example2.loop("rabc")


def points(loop, k=5, seed=1):
    rng = np.random.default_rng(seed)
    n, nxi = loop.plant.system.n, loop.law.n_states
    for _ in range(k):
        t = rng.uniform(0, 80)
        x = rng.normal(0, 0.5, n)
        xi = loop.law.xi0 + rng.uniform(0, 2, nxi)
        yield t, x, xi


def test_euler_step_is_one_step_of_the_law(loop2):
    law, ref = loop2.law, loop2.reference
    Ts = 1e-3
    ctrl = ControllerRuntime(law, Discretisation(Ts, "euler"), reference=ref)
    for t, x, xi in points(loop2):
        r = np.asarray(ref.derivatives(2)(t)).ravel()
        want = law.evaluate(t, x, xi, r)  # the MX law itself, not the expanded step
        ctrl.state = xi
        v = ctrl.step(t, x)
        assert v == pytest.approx(want["v"], rel=1e-12, abs=1e-12)
        expect = np.clip(xi + Ts * want["xi_dot"], ctrl.lower, ctrl.upper)
        np.testing.assert_allclose(ctrl.state, expect, rtol=1e-12, atol=1e-12)


def test_rk4_step_matches_a_numpy_rk4_of_the_law(loop2):
    law, ref = loop2.law, loop2.reference
    Ts = 2e-3
    ctrl = ControllerRuntime(law, Discretisation(Ts, "rk4", guard=False), reference=ref)
    for t, x, xi in points(loop2, seed=2):
        r = np.asarray(ref.derivatives(2)(t)).ravel()

        def f(s, t=t, x=x, r=r):
            return law.evaluate(t, x, s, r)["xi_dot"]

        k1 = f(xi)
        k2 = f(xi + Ts / 2 * k1)
        k3 = f(xi + Ts / 2 * k2)
        k4 = f(xi + Ts * k3)
        ctrl.state = xi
        ctrl.step(t, x)
        np.testing.assert_allclose(ctrl.state, xi + Ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4),
                                   rtol=1e-11, atol=1e-12)


@pytest.mark.parametrize("method", ["euler", "rk4"])
def test_given_reference_derivatives_equal_the_reference(loop2, method):
    law, ref = loop2.law, loop2.reference
    a = ControllerRuntime(law, Discretisation(1e-3, method), reference=ref)
    b = ControllerRuntime(law, Discretisation(1e-3, method))  # no reference: yd_derivs required
    for k in range(50):
        t = 0.37 + k * 1e-3
        x = [np.sin(t), np.cos(t)]
        r = np.asarray(ref.derivatives(2)(t)).ravel()
        assert a.step(t, x) == pytest.approx(b.step(t, x, yd_derivs=r), rel=1e-13, abs=1e-14)
    np.testing.assert_allclose(a.state, b.state, rtol=1e-13, atol=1e-14)
    with pytest.raises(ValueError, match="yd_derivs is required"):
        b.step(0.0, [0.0, 0.0])
    with pytest.raises(ValueError, match="yd_derivs must have n \\+ 1 = 3"):
        a.step(0.0, [0.0, 0.0], yd_derivs=[0.0, 0.0])


def test_state_is_readable_restorable_and_resettable(loop2):
    ctrl = ControllerRuntime.from_loop(loop2)
    for k in range(10):
        ctrl.step(k * 1e-3, [0.01 * k, 0.1])
    saved = ctrl.state
    saved[0] += 0.0  # a copy: changing it does not change the controller
    seq = [ctrl.step(0.01 + k * 1e-3, [0.1, 0.2 - 0.01 * k]) for k in range(5)]
    ctrl.state = saved
    assert [ctrl.step(0.01 + k * 1e-3, [0.1, 0.2 - 0.01 * k]) for k in range(5)] == seq
    ctrl.reset()
    np.testing.assert_array_equal(ctrl.state, loop2.law.xi0)
    ctrl.reset(np.ones(5))
    np.testing.assert_array_equal(ctrl.state, np.ones(5))
    with pytest.raises(ValueError, match="state must have length 5"):
        ctrl.state = [1.0, 2.0]
    assert ctrl.output(0.0, [0.1, 0.0]) == ctrl.output(0.0, [0.1, 0.0])  # does not advance
    np.testing.assert_array_equal(ctrl.state, np.ones(5))
    assert "z1" in ctrl.signals()


def test_guards_clip_raw_estimates_to_their_projection_sets(loop2):
    law = loop2.law
    g = guard_bounds(law)
    assert [(law.state_names[i], lo) for i, lo, *_ in g] == [
        ("vartheta[0]", "theta_min"), ("kappa[0]", "Theta_min"), ("kappa[1]", "Theta_min")]
    for i, lo, hi, w, j in g:  # read from the state blocks' boxes, not from entry names
        block = next(b for b in law.states if i in b.indices)
        assert (lo, hi, w) == block.box and i == block.offset + j
    ctrl = ControllerRuntime.from_loop(loop2, params={"theta_max": 4.0})
    np.testing.assert_allclose(ctrl.lower[:3], [-0.1, -0.1, -0.1])
    np.testing.assert_allclose(ctrl.upper[:3], [4.1, 60.1, 60.1])
    assert np.isinf(ctrl.lower[3:]).all()  # η has no box in Example 2
    ctrl.state = [1e3, 1e3, -1e3, 7.0, -7.0]
    ctrl.step(1.0, [0.3, -0.2])
    s = ctrl.state
    assert s[0] == pytest.approx(4.1) and s[1] == pytest.approx(60.1)
    assert s[2] == pytest.approx(-0.1)
    free = ControllerRuntime.from_loop(loop2, Discretisation(guard=False))
    free.state = [1e3, 1e3, -1e3, 7.0, -7.0]
    free.step(1.0, [0.3, -0.2])
    assert free.state[0] > 999.0


def test_eta_is_guarded_only_when_the_dead_zone_model_has_a_box():
    law = example1.rabc().synthesize(example1.system())
    assert [law.state_names[i] for i, *_ in guard_bounds(law)] == ["vartheta[0]", "kappa[0]"]
    sys4 = StrictFeedbackSystem(1, lambda x, t: [[x[0]]], [0.0], [2.0],
                                DeadZoneModel.all_unknown(0.5, 2.0, 3.0))
    law4 = RABC(k=5.0, eta_hat0=[1.0, 0.0, 1.0, 0.0]).synthesize(sys4)
    names = [law4.state_names[i] for i, *_ in guard_bounds(law4)]
    assert names == ["vartheta[0]", "kappa[0]", "eta[0]", "eta[1]", "eta[2]", "eta[3]"]
    ctrl = ControllerRuntime(law4, reference=example1.reference())
    np.testing.assert_allclose(ctrl.lower[2:], [0.4, -0.1, 0.4, -6.1])
    np.testing.assert_allclose(ctrl.upper[2:], [2.1, 6.1, 2.1, 0.1])


def test_step_function_is_the_law_with_signals(loop2):
    fn = step_function(loop2.law, "euler", loop2.reference)
    assert fn.name_in() == ["t", "x", "xi", "p", "Ts"]
    assert fn.name_out() == ["v", "xi_next", "signals"]
    fn_r = step_function(loop2.law, "rk4", None, signals=False)
    assert fn_r.name_in() == ["t", "x", "xi", "r", "p", "Ts"]
    assert fn_r.name_out() == ["v", "xi_next"]


def test_bad_input_is_refused_in_the_users_terms(loop2):
    law = loop2.law
    for Ts in (0.0, -1e-3):
        with pytest.raises(ValueError, match="Ts must be > 0"):
            ControllerRuntime(law, Discretisation(Ts))
    with pytest.raises(ValueError, match="method must be one of euler, rk4"):
        ControllerRuntime(law, Discretisation(1e-3, "heun"))
    with pytest.raises(ValueError, match="unknown parameter"):
        ControllerRuntime(law, params={"kk": 1.0})
    ctrl = ControllerRuntime(law, reference=loop2.reference)
    with pytest.raises(ValueError, match="x must have length n = 2"):
        ctrl.step(0.0, [0.0, 0.0, 0.0])
    with pytest.raises(TypeError, match="law must be a ControllerLaw"):
        ControllerRuntime(loop2)
    with pytest.raises(TypeError, match=r"discretisation must be a Discretisation \(Ts, method"):
        ControllerRuntime(law, 1e-3)
    with pytest.raises(TypeError, match="guard must be true or false"):
        Discretisation(guard="no")


def test_one_discretisation_for_sampled_runs_the_runtime_and_the_export(loop2):
    """The defaults live in Discretisation; SampledOptions carries one, and the stepping
    controller and the C export use the one they are given."""
    assert SampledOptions().discretisation == Discretisation()
    d = Discretisation(2e-3, "rk4", guard=False)
    o = SampledOptions(Ts=2e-3, method="rk4", guard=False, noise=1e-4)
    assert o.discretisation == d
    ctrl = ControllerRuntime.from_loop(loop2, o.discretisation)
    assert ctrl.discretisation == d
    assert np.isinf(ctrl.lower).all() and np.isinf(ctrl.upper).all()  # guard=False
    files, ctx = c_sources(loop2.law, reference=loop2.reference, discretisation=d)
    assert ctx.discretisation == d and ctx.sizes.sz_w >= 1
    header = files["rabc.h"]
    assert "#define RABC_TS   0.002  /*" in header and "over Ts by rk4," in header
