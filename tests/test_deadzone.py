"""Dead-zone (2), its smooth inverse (9) and the Lemma 1 bound (12)."""

import casadi as ca
import numpy as np
import pytest

from rabc import DeadZone, DeadZoneModel, lemma1_bound, omega_hat, smooth_inverse
from rabc.model.deadzone import evaluate

ZONES = [DeadZone(1.0, 1.0, 1.0, -1.0), DeadZone(1.0, 1.0, 5.0, -3.0),
         DeadZone(1.3, 0.7, 0.4, -1.2), DeadZone(2.0, 0.5, 0.0, 0.0)]


@pytest.mark.parametrize("dz", ZONES)
def test_numeric_matches_piecewise_definition(dz):
    v = np.linspace(-10, 10, 2001)
    expected = np.where(v >= dz.br, dz.mr * (v - dz.br),
                        np.where(v <= dz.bl, dz.ml * (v - dz.bl), 0.0))
    np.testing.assert_array_equal(dz(v), expected)
    assert dz(dz.br + 1.0) == pytest.approx(dz.mr)


@pytest.mark.parametrize("dz", ZONES)
def test_symbolic_matches_numeric(dz):
    s = ca.SX.sym("v")
    f = ca.Function("dz", [s], [dz(s)])
    v = np.linspace(-8, 8, 97)
    np.testing.assert_allclose(np.asarray(f.map(v.size)(v)).ravel(), dz(v), rtol=0, atol=1e-14)
    # linear parameterisation u = θ_dᵀ ω with the exact indicators (5)-(6)
    chi_r, chi_l = (v > dz.br).astype(float), (v < dz.bl).astype(float)
    omega = np.stack([chi_r * v, -chi_r, chi_l * v, -chi_l])
    np.testing.assert_allclose(dz.theta_d @ omega, dz(v), atol=1e-12)


@pytest.mark.parametrize("dz", ZONES[:3])
def test_inverse_converges_as_eps_vanishes(dz):
    """DZ(DI(u_d)) -> u_d as ε -> 0, away from u_d = 0."""
    u_d = np.concatenate([np.linspace(-5, -0.2, 50), np.linspace(0.2, 5, 50)])
    errs = []
    for eps in (0.2, 0.05, 0.01):
        v = smooth_inverse(u_d, dz.theta_d, eps)
        errs.append(np.max(np.abs(dz(v) - u_d)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 1e-6
    # and DI(0) is close to the middle of the dead band, not a jump
    assert dz.bl <= smooth_inverse(0.0, dz.theta_d, 0.01) <= dz.br


@pytest.mark.parametrize("dz", ZONES)
@pytest.mark.parametrize("eps", [0.01, 0.1, 1.0])
def test_lemma1_bound_holds_on_grid(dz, eps):
    v = np.linspace(-20, 20, 40001)
    w = np.stack(omega_hat(v, eps))
    d_omega = dz(v) - dz.theta_d @ w
    bound = lemma1_bound(v, dz, eps)
    assert np.all(np.abs(d_omega) <= bound * (1 + 1e-12) + 1e-12)
    # the bound is conservative inside the band but not vacuous: |d_ω| reaches a fair share
    # of it somewhere
    pos = bound > 1e-9
    assert np.max(np.abs(d_omega[pos]) / bound[pos]) > 0.1


def test_known_slope_models():
    dz = DeadZone(1.0, 1.0, 5.0, -3.0)
    m2 = DeadZoneModel.known_slopes(1.0, 1.0)
    np.testing.assert_allclose(m2.eta_of(dz), [5.0, -3.0])
    np.testing.assert_allclose(m2.theta_d(m2.eta_of(dz)), dz.theta_d)
    m1 = DeadZoneModel.symmetric(2.0)
    dz1 = DeadZone(2.0, 2.0, 0.7, -0.7)
    np.testing.assert_allclose(m1.eta_of(dz1), [0.7])
    # the symmetric inverse is u_d/m + b tanh(u_d/ε) (§3)
    u = np.linspace(-3, 3, 61)
    v = smooth_inverse(u, m1.theta_d([0.7]), 0.05)
    np.testing.assert_allclose(v, u / 2.0 + 0.7 * np.tanh(u / 0.05), atol=1e-12)
    # and its regressor is -m (Φ_r(v) - Φ_l(v)) = -m tanh(v/ε)
    np.testing.assert_allclose(m1.regressor(v, 0.05)[0], -2.0 * np.tanh(v / 0.05), atol=1e-12)
    m4 = DeadZoneModel.all_unknown(0.5, 2.0, 6.0)
    np.testing.assert_allclose(m4.eta_of(dz), dz.theta_d)


def test_truth_must_fit_the_model():
    with pytest.raises(ValueError, match="does not fit"):
        DeadZoneModel.symmetric(1.0).eta_of(DeadZone(1.0, 1.0, 5.0, -3.0))
    with pytest.raises(ValueError, match="does not fit"):
        DeadZoneModel.known_slopes(1.0, 1.0).eta_of(DeadZone(2.0, 1.0, 5.0, -3.0))


def test_evaluate_with_symbolic_parameters():
    mr, br = ca.SX.sym("mr"), ca.SX.sym("br")
    f = ca.Function("f", [mr, br], [evaluate(3.0, mr, 1.0, br, -1.0)])
    assert float(f(2.0, 1.0)) == pytest.approx(4.0)
