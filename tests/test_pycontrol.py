"""python-control adapter: the controller as a NonlinearIOSystem, interconnected with a plant."""

import numpy as np
import pytest

from rabc import to_nlsys
from rabc.study import example1, example2

ct = pytest.importorskip("control")


def test_the_system_is_the_law():
    law, ref = example2.rabc().synthesize(example2.system()), example2.reference()
    sys_ = to_nlsys(law, ref)
    assert sys_.input_labels == ["x1", "x2"] and sys_.output_labels == ["v"]
    assert sys_.state_labels == law.state_names
    rng = np.random.default_rng(0)
    for _ in range(5):
        t, x, xi = rng.uniform(0, 80), rng.normal(0, 0.5, 2), rng.uniform(0, 2, 5)
        want = law.evaluate(t, x, xi, np.asarray(ref.derivatives(2)(t)).ravel())
        assert float(sys_.output(t, xi, x)[0]) == pytest.approx(want["v"], rel=1e-12)
        np.testing.assert_allclose(sys_.dynamics(t, xi, x), want["xi_dot"], rtol=1e-12)
    # reference as an input, and parameter overrides (own names only; others ignored)
    sys_r = to_nlsys(law, params={"k": [100.0, 10.0]})
    assert sys_r.input_labels == ["x1", "x2", "yd", "yd_d1", "yd_d2"]
    r = [0.1, 0.2, 0.3]
    want = law.evaluate(1.0, [0.0, 0.1], law.xi0, r, params={"k": [100.0, 10.0]})
    got = sys_r.output(1.0, law.xi0, [0.0, 0.1, *r])
    assert float(got[0]) == pytest.approx(want["v"], rel=1e-12)
    want2 = law.evaluate(1.0, [0.0, 0.1], law.xi0, r, params={"k": [50.0, 10.0]})
    got2 = sys_r.output(1.0, law.xi0, [0.0, 0.1, *r], params={"k": [50.0, 10.0], "mr": 2.0})
    assert float(got2[0]) == pytest.approx(want2["v"], rel=1e-12)
    with pytest.raises(ValueError, match="input_names must have n = 2"):
        to_nlsys(law, ref, input_names=["y"])


@pytest.mark.slow  # about 10–20 s: python-control evaluates the loop in Python
def test_example1_with_a_python_control_plant_matches_rabc():
    loop = example1.loop("rabc")
    ref = loop.reference
    ctrl = to_nlsys(loop.law, ref, name="ctrl")

    def plant_rhs(t, x, u, params):  # (59), written independently of rabc
        v = u[0]
        dz = v - 1.0 if v >= 1.0 else (v + 1.0 if v <= -1.0 else 0.0)
        return [dz + (1 - np.exp(-x[0])) / (1 + np.exp(-x[0])) + 0.6 * np.sin(t)]

    plant = ct.nlsys(plant_rhs, None, inputs=["v"], outputs=["x1"], states=["x1"],
                     name="plant")
    closed = ct.interconnect([plant, ctrl], inplist=[], outlist=["plant.x1"],
                             connections=[["plant.v", "ctrl.v"], ["ctrl.x1", "plant.x1"]])
    T = np.linspace(0.0, 80.0, 8001)
    resp = ct.input_output_response(
        closed, T, 0, np.concatenate([[0.0], loop.law.xi0]), solve_ivp_method="LSODA",
        solve_ivp_kwargs={"rtol": 1e-10, "atol": 1e-12})
    assert resp.success
    e = np.asarray(resp.outputs).ravel() - ref(T)
    e_pc = np.max(np.abs(e[T >= 70]))
    res = loop.simulate(80.0, rtol=1e-10, atol=1e-12)
    e_rabc = res.max_abs_error(70, 80)
    assert abs(e_pc / e_rabc - 1) <= 0.02, (e_pc, e_rabc)
    # the trajectories, plant and controller states, in units of the solvers' tolerance:
    # two solvers' global errors over 80 s (measured: at most ≈ 430 units, in kappa[0])
    rtol, atol, K = 1e-10, 1e-12, 2000
    assert res.time.shape == T.shape and np.allclose(res.time, T)
    a, b = np.asarray(resp.states), res.states
    units = np.abs(a - b) / (rtol * np.abs(b) + atol)
    assert units.max() <= K, dict(zip(res.state_labels, units.max(axis=1), strict=True))


def test_the_sampled_system_with_an_ekf_replays_the_sampled_loop_bit_for_bit():
    """A sampled run measuring x1 with the EKF, |v| <= 20: its readings fed to the
    discrete-time system give the run's commands, law states and estimates to the bit."""
    from rabc import ControllerRuntime, Discretisation, simulate_sampled
    from rabc.deploy.observer import deploy_estimator
    from rabc.estimation import Measurement, build_estimator

    loop, Ts, meas = example2.loop("rabc"), 1e-3, Measurement(("x1",), 1e-4)
    res = simulate_sampled(loop, 3.0, Ts=Ts, plant_integrator="rk4", measurement=meas,
                           estimator="ekf", seed=11, saturation=20.0)
    assert res.success, res.message
    smp, est = res.extra["samples"], res.extra["estimation"]
    assert np.abs(smp["v_cmd"]).max() > 20.0  # the limit acts: the EKF sees the clipped v
    dep = deploy_estimator(build_estimator(loop.law.system, meas, Ts), loop.law,
                           saturation=20.0)
    d = Discretisation(Ts)
    sys_ = to_nlsys(loop.law, loop.reference, discretisation=d, estimator=dep)
    nxi, n = loop.law.n_states, loop.law.system.n
    assert sys_.dt == Ts and sys_.input_labels == ["x1"] and sys_.output_labels == ["v"]
    assert sys_.state_labels == [*loop.law.state_names, *dep.state_names, "v_prev"]
    T, Y = smp["t"], est["y"]
    resp = ct.input_output_response(sys_, T, Y.T, sys_.xi0)
    v, z = np.asarray(resp.outputs).ravel(), np.asarray(resp.states)
    np.testing.assert_array_equal(v, smp["v_cmd"])
    np.testing.assert_array_equal(z[:nxi].T, smp["xi"][:-1])  # ξ_k before sample k
    np.testing.assert_array_equal(z[nxi:nxi + n, 1:].T, est["x_hat"][:-1])  # x̂_k after it
    np.testing.assert_array_equal(z[-1, 1:], v[:-1])  # v_prev: the last sample's command
    ctrl = ControllerRuntime.from_loop(loop, d, estimator=dep)
    np.testing.assert_array_equal([ctrl.step(t, y) for t, y in zip(T, Y, strict=True)], v)


def test_the_sampled_system_takes_the_reference_as_an_input_or_the_state_without_estimator():
    """The reference's derivatives as inputs, and the state-feedback sampled controller: the
    stepping controller's commands on the same inputs."""
    import casadi as ca

    from rabc import ControllerRuntime, Discretisation
    from rabc.deploy.observer import deploy_estimator
    from rabc.estimation import Measurement, build_estimator

    law, ref, Ts = example2.rabc().synthesize(example2.system()), example2.reference(), 2e-3
    d = Discretisation(Ts, "rk4")
    rng = np.random.default_rng(3)
    T = np.arange(500) * Ts
    X = np.column_stack([0.2 * np.sin(0.5 * T), 0.1 * np.cos(0.5 * T)])
    X += 1e-4 * rng.standard_normal(X.shape)
    ts = ca.SX.sym("t")
    R = np.array(ca.Function("r", [ts], [ca.vertcat(*ref.expressions(2, ts))])
                 .map(T.size)(T[None, :])).T
    dep = deploy_estimator(build_estimator(law.system, Measurement(("x1",), 1e-4), Ts), law)
    for est, inputs in ((None, X), (dep, X[:, :1])):
        sys_ = to_nlsys(law, discretisation=d, estimator=est, params={"k": [60.0, 8.0]},
                        input_names=["y1", "y2"][:inputs.shape[1]])
        assert sys_.input_labels == ["y1", "y2"][:inputs.shape[1]] + ["yd", "yd_d1", "yd_d2"]
        resp = ct.input_output_response(sys_, T, np.column_stack([inputs, R]).T, sys_.xi0)
        ctrl = ControllerRuntime(law, d, params={"k": [60.0, 8.0]}, estimator=est)
        want = [ctrl.step(t, x, r) for t, x, r in zip(T, inputs, R, strict=True)]
        np.testing.assert_array_equal(np.asarray(resp.outputs).ravel(), want)
        assert np.ptp(want) > 1.0  # the command moves: the law runs, not a constant


def test_a_sampled_system_refuses_what_does_not_fit():
    from rabc import Discretisation
    from rabc.deploy.observer import deploy_estimator
    from rabc.errors import InputError, InputTypeError
    from rabc.estimation import Measurement, build_estimator

    law = example2.rabc().synthesize(example2.system())
    dep = deploy_estimator(build_estimator(law.system, Measurement(("x1",), 1e-4), 1e-3), law)
    with pytest.raises(InputError, match=r"discretisation=Discretisation\(Ts=0.001\)"):
        to_nlsys(law, example2.reference(), estimator=dep)
    with pytest.raises(InputError, match=r"sample time 0\.001 s, the controller runs at 0\.002"):
        to_nlsys(law, discretisation=Discretisation(2e-3), estimator=dep)
    with pytest.raises(InputTypeError, match="estimator must be a DeployedEstimator"):
        to_nlsys(law, discretisation=Discretisation(1e-3), estimator="ekf")
    with pytest.raises(InputError, match="input_names must have 1 measured outputs, got 2"):
        to_nlsys(law, discretisation=Discretisation(1e-3), estimator=dep,
                 input_names=["a", "b"])
