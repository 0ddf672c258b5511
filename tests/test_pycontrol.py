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
