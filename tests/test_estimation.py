"""The measurement model and the state estimators (EKF, high-gain observer)."""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.stats import chi2

from rabc import DeadZoneModel, StrictFeedbackSystem
from rabc.errors import ParameterError
from rabc.estimation import (
    EstimatorOptions,
    Measurement,
    build_estimator,
    check_observable,
    high_gain_gains,
)
from rabc.study import example2

NO_DZ = [1.0, 0.0, 1.0, 0.0]


@pytest.mark.parametrize("kw, field, text", [
    ({"outputs": ("x1",), "noise": -1.0}, "noise", "> 0"),
    ({"outputs": ("x1",), "noise": float("nan")}, "noise", "finite"),
    ({"outputs": ("x1",), "noise": 1e-3, "quantisation": -1e-3}, "quantisation", ">= 0"),
    ({"outputs": ("x1", "x1"), "noise": 1e-3}, "outputs", "twice"),
    ({"outputs": ("x1", "x2"), "noise": [1e-3] * 3}, "noise", "one entry per output"),
])
def test_measurement_refuses_bad_input(kw, field, text):
    with pytest.raises(ParameterError, match=text) as exc:
        Measurement(**kw)
    assert exc.value.name.startswith(field)


def test_output_naming_no_state_lists_the_states():
    with pytest.raises(ParameterError, match="'x3' names no state; the states are x1, x2"):
        build_estimator(example2.system(), Measurement(("x3",), 1e-3), 1e-3)


def test_estimator_needs_a_sample_time():
    with pytest.raises(ParameterError, match="sample time") as exc:
        build_estimator(example2.system(), Measurement(("x1",), 1e-3), None)
    assert exc.value.name == "sample_time"


def test_unobservable_outputs_name_the_missing_state():
    # x1' = x2, x2' = u: x1 is not seen from x2
    with pytest.raises(ParameterError, match="x1 cannot be reconstructed"):
        check_observable(example2.system(), Measurement(("x2",), 1e-3))
    # a chain measured at its top is observable
    check_observable(example2.system(), Measurement(("x1",), 1e-3))


def _exact_zoh(sigma, Ts):
    """Example 2's linear nominal model x1' = x2, x2' = u − σ x2, discretised exactly."""
    M = np.zeros((3, 3))
    M[0, 1], M[1, 1], M[1, 2] = 1.0, -sigma, 1.0
    E = expm(M * Ts)
    return E[:2, :2], E[:2, 2]


def test_ekf_predicts_the_exact_discretisation():
    Ts, sigma = 1e-3, 3.0
    est = build_estimator(example2.system(), Measurement(("x1",), 1e-3), Ts,
                          EstimatorOptions("ekf", q=[1e-4, 1e-3], lumped=False))
    Ad, Bd = _exact_zoh(sigma, Ts)
    x, P = np.array([0.3, -0.2]), np.diag([1e-2, 2e-2])
    # a huge measurement noise leaves the prediction almost untouched: compare with y far off
    est_big = build_estimator(example2.system(), Measurement(("x1",), 1e6), Ts,
                              EstimatorOptions("ekf", q=[1e-4, 1e-3], lumped=False))
    xn, Pn, _, _ = est_big.step(x, P.ravel(order="F"), [0.0], 0.0, 0.7, [sigma], NO_DZ)
    np.testing.assert_allclose(np.asarray(xn).ravel(), Ad @ x + Bd * 0.7, rtol=1e-9,
                               atol=1e-12)
    Pref = Ad @ P @ Ad.T + np.diag([1e-8, 1e-6])
    np.testing.assert_allclose(np.asarray(Pn).reshape(2, 2, order="F"), Pref, rtol=1e-9)
    assert est.step.name_in() == list(est.STEP_IN)


def test_matched_model_mean_nis_in_the_95_percent_chi2_band():
    """Truth: the exact discretisation with the filter's own Q and R (model matched)."""
    Ts, sigma, N = 1e-3, 3.0, 10_000
    q, r = np.array([1e-4, 1e-3]), 1e-3
    est = build_estimator(example2.system(), Measurement(("x1",), r), Ts,
                          EstimatorOptions("ekf", q=q, lumped=False))
    Ad, Bd = _exact_zoh(sigma, Ts)
    rng = np.random.default_rng(5)
    F = est.step
    x = np.array([0.1, 0.0])
    xh, P = x.copy(), np.diag([r ** 2, 1.0]).ravel(order="F")
    v = np.sin(np.arange(N) * Ts * 3.0)
    nis = np.empty(N)
    for k in range(N):
        x = Ad @ x + Bd * v[k] + rng.standard_normal(2) * q
        y = x[0] + r * rng.standard_normal()
        xh, P, nu, S = (np.asarray(a).ravel() for a in
                        F(xh, P, [y], k * Ts, v[k], [sigma], NO_DZ))
        nis[k] = nu[0] ** 2 / S[0]
    lo, hi = chi2.ppf([0.025, 0.975], N) / N
    assert lo <= nis.mean() <= hi, (lo, nis.mean(), hi)


def test_overconfident_filter_leaves_the_nis_band():
    """The same test fails for a filter whose Q is far too small: the check can fail."""
    Ts, sigma, N = 1e-3, 3.0, 2000
    q, r = np.array([1e-4, 1e-3]), 1e-3
    est = build_estimator(example2.system(), Measurement(("x1",), r), Ts,
                          EstimatorOptions("ekf", q=q / 100, lumped=False))
    Ad, _ = _exact_zoh(sigma, Ts)
    rng = np.random.default_rng(5)
    x = np.array([0.1, 0.0])
    xh, P = x.copy(), np.diag([r ** 2, 1.0]).ravel(order="F")
    nis = []
    for k in range(N):
        x = Ad @ x + rng.standard_normal(2) * q
        y = x[0] + r * rng.standard_normal()
        xh, P, nu, S = (np.asarray(a).ravel() for a in
                        est.step(xh, P, [y], k * Ts, 0.0, [sigma], NO_DZ))
        nis.append(nu[0] ** 2 / S[0])
    assert np.mean(nis[200:]) > chi2.ppf(0.975, N) / N


def test_high_gain_observer_converges_on_a_chain():
    Ts = 1e-3
    sys2 = example2.system()
    est = build_estimator(sys2, Measurement(("x1",), 1e-6), Ts,
                          EstimatorOptions("high-gain", epsilon=0.02))
    Ad, Bd = _exact_zoh(3.0, Ts)
    x, xh, P = np.array([0.2, 0.5]), np.zeros(2), np.zeros(4)
    for k in range(2000):
        v = np.sin(k * Ts)
        x_next = Ad @ x + Bd * v
        xh, P, _, _ = (np.asarray(a).ravel() for a in
                       est.step(xh, P, [x_next[0]], k * Ts, v, [3.0], NO_DZ))
        x = x_next
    # from an initial error of 0.5 to the discretisation's offset (y held over a sample)
    np.testing.assert_allclose(xh, x, atol=5e-4)
    assert high_gain_gains(3, 0.1).tolist() == pytest.approx([30.0, 300.0, 1000.0])


def test_high_gain_saturates_against_peaking():
    est = build_estimator(example2.system(), Measurement(("x1",), 1e-6), 1e-3,
                          EstimatorOptions("high-gain", epsilon=0.005, bound=[2.0, 3.0]))
    xh, *_ = est.step([0.0, 0.0], np.zeros(4), [1.0], 0.0, 0.0, [3.0], NO_DZ)
    assert abs(float(xh[1])) <= 3.0


def test_high_gain_refuses_other_outputs():
    with pytest.raises(ParameterError, match="first state only"):
        build_estimator(example2.system(), Measurement(("x1", "x2"), 1e-3), 1e-3, "high-gain")


def test_estimated_deadzone_drives_the_nominal_model():
    """The command goes through the dead-zone estimate: inside it the input is 0."""
    s = StrictFeedbackSystem(n=1, phi=lambda x, t: [[0]], theta_min=[0.0], theta_max=[1.0],
                             deadzone=DeadZoneModel.symmetric(1.0, 2.0))
    est = build_estimator(s, Measurement(("x1",), 1e6), 0.1, EstimatorOptions("ekf", q=[1.0]))
    dz = [1.0, 0.5, 1.0, -0.5]  # m = 1, b = ±0.5
    inside = est.step([0.0], [1.0], [0.0], 0.0, 0.4, [0.0], dz)[0]
    outside = est.step([0.0], [1.0], [0.0], 0.0, 1.5, [0.0], dz)[0]
    assert float(inside) == pytest.approx(0.0, abs=1e-9)
    assert float(outside) == pytest.approx(0.1, rel=1e-6)


def _exact_zoh_lumped(sigma: float, Ts: float):
    """[x1, x2, d] with x1' = x2, x2' = u − σ x2 + d, d' = 0, discretised exactly."""
    M = np.zeros((4, 4))
    M[0, 1], M[1, 1], M[1, 2], M[1, 3] = 1.0, -sigma, 1.0, 1.0
    E = expm(M * Ts)
    return E[:3, :3], E[:3, 3]


def test_lumped_ekf_predicts_the_augmented_discretisation():
    """From x1 only the EKF carries d̂ on ẋ_2 (by default); its prediction is the exact
    discretisation of the augmented model and its walk is (rate Ts)² + (Δθ |dφ_2/dt| Ts)²
    with dφ_2/dt = −ẋ_2 along the model (Δθ = 10, the box [0, 10])."""
    Ts, sigma, rate = 1e-3, 3.0, 0.7
    est = build_estimator(example2.system(), Measurement(("x1",), 1e6), Ts,
                          EstimatorOptions("ekf", lumped_rate=rate))
    assert (est.n, est.na, est.state_size) == (2, 3, 12)
    Ad, Bd = _exact_zoh_lumped(sigma, Ts)
    x = np.array([0.3, -0.2, 0.4])
    xn, Pn, _, _ = est.step(x, np.zeros(9), [0.0], 0.0, 0.7, [sigma], NO_DZ)
    np.testing.assert_allclose(np.asarray(xn).ravel(), Ad @ x + Bd * 0.7, rtol=1e-9,
                               atol=1e-12)
    xdot2 = 0.7 - sigma * x[1] + x[2]
    walk = (rate * Ts) ** 2 + (10.0 * abs(xdot2) * Ts) ** 2
    P = np.asarray(Pn).reshape(3, 3, order="F")
    assert P[2, 2] == pytest.approx(walk, rel=1e-9)
    assert P[1, 1] == 0.0  # what the model misses on ẋ_2 is the lumped state's
    plain = build_estimator(example2.system(), Measurement(("x1",), 1e-4), Ts,
                            EstimatorOptions("ekf", lumped=False))
    assert plain.na == 2


def test_lumped_ekf_is_unbiased_under_a_wrong_input_model():
    """The plant's input is 2 below what the model applies (a dead-zone estimate off by 2):
    the plain EKF's velocity estimate is biased, the lumped state takes the offset."""
    Ts, sigma, N, r = 1e-3, 3.0, 6000, 1e-4
    Ad, Bd = _exact_zoh(sigma, Ts)
    rng = np.random.default_rng(2)
    filters = {lumped: build_estimator(example2.system(), Measurement(("x1",), r), Ts,
                                       EstimatorOptions("ekf", disturbance=[0.0, 0.5],
                                                        lumped_rate=0.5, lumped=lumped))
               for lumped in (False, True)}
    state = {k: (np.zeros(f.na), f.P0.ravel(order="F")) for k, f in filters.items()}
    x, err = np.zeros(2), {k: [] for k in filters}
    for k in range(N):
        v = 3.0 + np.sin(k * Ts * 2.0)
        x = Ad @ x + Bd * (v - 2.0)                      # the true input: v − 2
        y = x[0] + r * rng.standard_normal()
        for lumped, f in filters.items():
            xh, P = state[lumped]
            xh, P, _, _ = (np.asarray(a).ravel() for a in
                           f.step(xh, P, [y], k * Ts, v, [sigma], NO_DZ))
            state[lumped] = (xh, P)
            if k >= N // 2:
                err[lumped].append(xh[1] - x[1])
    bias_plain, bias_lumped = abs(np.mean(err[False])), abs(np.mean(err[True]))
    assert bias_plain > 0.01
    assert bias_lumped < bias_plain / 100
    assert state[True][0][2] == pytest.approx(-2.0, rel=0.05)


def test_lumped_options_refuse_bad_input():
    with pytest.raises(ParameterError, match="lumped must be true or false"):
        EstimatorOptions("ekf", lumped="yes")
    with pytest.raises(ParameterError, match="lumped_rate"):
        EstimatorOptions("ekf", lumped_rate=-1.0)
    assert not EstimatorOptions("high-gain").lumped_state(False)  # the EKF's only
