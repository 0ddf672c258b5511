"""Outputs that are expressions of the states: ``y = h(x) + w``, ``H = ∂h/∂x`` by AD."""

import casadi as ca
import numpy as np
import pytest

from rabc import Measurement, build_estimator, simulate_sampled
from rabc.errors import ParameterError
from rabc.estimation import EstimatorOptions, check_observable
from rabc.scenarios import ScenarioError, loads
from rabc.study import example2

NO_DZ = [1.0, 0.0, 1.0, 0.0]
SAMPLED = ('base = "example2.toml"\nname = "t"\n[simulation]\nt_final = 1.0\n'
           'sample_time = 1e-3\n')


def test_H_is_the_gradient_of_the_output():
    m = Measurement(("x1", "y"), 1e-3, expressions={"y": lambda x: ca.sin(x[0]) + x[1] ** 2})
    x = [0.3, -0.7]
    np.testing.assert_allclose(m.H(["x1", "x2"], x), [[1.0, 0.0], [np.cos(0.3), -1.4]],
                               rtol=1e-15)
    np.testing.assert_allclose(np.asarray(m.function(["x1", "x2"])(x)).ravel(),
                               [0.3, np.sin(0.3) + 0.49], rtol=1e-15)


def test_an_expression_that_is_a_state_gives_the_same_filter_bit_for_bit():
    sys2 = example2.system()
    a = build_estimator(sys2, Measurement(("x1",), 1e-4), 1e-3)
    b = build_estimator(sys2, Measurement(("y",), 1e-4, expressions={"y": lambda x: 1 * x[0]}),
                        1e-3)
    assert a.na == b.na == 3                     # x1 only: both carry the lumped input
    args = (np.array([0.1, -0.2, 0.05]), np.diag([1e-4, 1e-2, 1.0]).ravel(), [0.11], 0.0, 0.5,
            [2.0], NO_DZ)
    for u, v in zip(a.step(*args), b.step(*args), strict=True):
        assert np.array_equal(np.asarray(u), np.asarray(v))


def test_ekf_update_with_a_nonlinear_output_matches_a_numpy_reference():
    """One update with ``y = sin(x1) + 0.5 x2``, against the textbook EKF written in numpy."""
    est = build_estimator(example2.system(),
                          Measurement(("s",), 1e-2, expressions={
                              "s": lambda x: ca.sin(x[0]) + 0.5 * x[1]}), 1e-3)
    assert est.na == 3                       # x2 unmeasured: the lumped input d̂ is carried
    xm, y = np.array([0.4, 0.3, 0.1]), 0.62
    Pm = np.array([[2e-2, 5e-3, 1e-3], [5e-3, 4e-2, 2e-3], [1e-3, 2e-3, 1e-1]])
    x, P, nu, S = (np.asarray(v) for v in est.update(xm, Pm.ravel(order="F"), [y]))
    H = np.array([[np.cos(0.4), 0.5, 0.0]])
    R = np.array([[1e-4]])
    S_ref = H @ Pm @ H.T + R
    K = Pm @ H.T @ np.linalg.inv(S_ref)
    nu_ref = y - (np.sin(0.4) + 0.15)
    IKH = np.eye(3) - K @ H
    np.testing.assert_allclose(nu.ravel(), [nu_ref], rtol=1e-12)
    np.testing.assert_allclose(S.ravel(), S_ref.ravel(), rtol=1e-12)
    np.testing.assert_allclose(x.ravel(), xm + K.ravel() * nu_ref, rtol=1e-12)
    np.testing.assert_allclose(P.reshape(3, 3, order="F"),
                               IKH @ Pm @ IKH.T + K @ R @ K.T, rtol=1e-12)


def test_the_rank_test_reads_the_expressions_gradient():
    sys2 = example2.system()
    # 2 x2 sees no more than x2: x1 is missing, and named
    with pytest.raises(ParameterError, match="x1 cannot be reconstructed"):
        check_observable(sys2, Measurement(("v",), 1e-3, expressions={"v": lambda x: 2 * x[1]}))
    check_observable(sys2, Measurement(("s",), 1e-3,
                                       expressions={"s": lambda x: x[0] + 0.1 * x[1]}))


@pytest.mark.parametrize("kw, field, text", [
    ({"outputs": ("y",), "noise": 1e-3}, "outputs", "'y' names no state"),
    ({"outputs": ("y",), "noise": 1e-3, "expressions": {"y": lambda x: 2.0}}, "expressions",
     "depends on no state"),
    ({"outputs": ("y",), "noise": 1e-3, "expressions": {"y": lambda x: [x[0], x[1]]}},
     "expressions", "one value"),
    ({"outputs": ("y",), "noise": 1e-3, "expressions": {"z": lambda x: x[0]}}, "expressions",
     "not one of the outputs"),
    ({"outputs": ("x1",), "noise": 1e-3, "expressions": {"x1": lambda x: x[1]}},
     "expressions", "is a state"),
])
def test_bad_expressions_are_refused_naming_the_field(kw, field, text):
    with pytest.raises(ParameterError, match=text) as exc:
        build_estimator(example2.system(), Measurement(**kw), 1e-3)
    assert exc.value.name == field


def test_the_high_gain_observer_refuses_an_expression():
    m = Measurement(("y",), 1e-3, expressions={"y": lambda x: x[0] + 0.1 * x[1]})
    with pytest.raises(ParameterError, match="reads the first state only"):
        build_estimator(example2.system(), m, 1e-3, EstimatorOptions("high-gain"))


def test_a_run_reads_the_expression_of_the_true_state():
    loop = example2.loop("rabc")
    m = Measurement(("x1", "lead"), [1e-4, 1e-3],
                    expressions={"lead": lambda x: x[0] + 0.1 * x[1]})
    r = simulate_sampled(loop, 2.0, Ts=1e-3, saturation=20.0, plant_integrator="rk4", seed=5,
                         measurement=m, estimator=EstimatorOptions("ekf", disturbance=[0, 0.5]))
    assert r.success and r.extra["estimation"]["outputs"] == ["x1", "lead"]
    k = slice(0, r.extra["samples"]["t"].size * r.options.substeps, r.options.substeps)
    lead = r["x1"][k] + 0.1 * r["x2"][k]
    assert np.std(r["y2_meas"][k] - lead) == pytest.approx(1e-3, rel=0.1)
    assert np.std(r["x1_meas"][k] - r["x1"][k]) == pytest.approx(1e-4, rel=0.1)


MEAS = SAMPLED + '[measurement]\nnoise = [1e-4, 1e-3]\n[estimator]\ntype = "ekf"\n'


def test_a_scenario_output_may_be_an_expression():
    sc = loads(MEAS.replace("noise =", 'outputs = ["x1", "x1 + 0.1*x2"]\nnoise ='))
    assert sc.measurement.outputs == ("x1", "x1 + 0.1*x2")
    np.testing.assert_allclose(sc.measurement.H(sc.states), [[1.0, 0.0], [1.0, 0.1]])
    r = sc.simulate(certificate=False).result
    assert r.success and "y2_meas" in r.signals


@pytest.mark.parametrize("outputs, match", [
    ('["x1", "x1 +"]', r"t:\d+:\d+: measurement\.outputs\[1\]: invalid syntax"),
    ('["x1", "x3"]', r"measurement\.outputs\[1\]: 'x3' names no state; the states are x1, x2"),
    ('["x1", "2*x3"]', r"measurement\.outputs\[1\]: unknown name 'x3'"),
    ('["x1", "2.5"]', r"measurement\.outputs\[1\]: '2.5' names no state"),
    ('["x2", "3*x2"]', r"measurement\.outputs: .*x1 cannot be reconstructed"),
])
def test_a_bad_scenario_output_names_the_field(outputs, match):
    with pytest.raises(ScenarioError, match=match):
        loads(MEAS.replace("noise =", f"outputs = {outputs}\nnoise ="), "t")


def test_without_an_estimator_an_expression_is_refused():
    text = (SAMPLED + '[measurement]\noutputs = ["x1", "x2", "x1 + x2"]\n'
            'noise = [1e-4, 1e-4, 1e-4]\n')
    with pytest.raises(ScenarioError, match=r"outputs\[2\]: .*needs \[estimator\]"):
        loads(text)
