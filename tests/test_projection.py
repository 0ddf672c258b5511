"""Smooth projection (§4): identity on the box, bounded, smooth at the joins."""

import casadi as ca
import numpy as np
import pytest

from rabc.projection import project, projection_integral, smoothness_order


@pytest.mark.parametrize("K", [1, 2, 4])
def test_identity_bounded_monotone(K):
    lo, hi, w = -1.0, 2.0, 0.1
    inside = np.linspace(lo, hi, 301)
    np.testing.assert_array_equal(project(inside, lo, hi, w, K), inside)
    s = np.linspace(-1e3, 1e3, 200001)
    p = project(s, lo, hi, w, K)
    assert np.all(p >= lo - w) and np.all(p <= hi + w)
    assert np.all(np.diff(p) >= 0)
    assert np.all(np.isfinite(p))


@pytest.mark.parametrize("n", [1, 2, 3, 5, 8])
def test_derivatives_continuous_at_joins(n):
    """Left and right derivatives at both joins agree up to order n - 1 (and beyond)."""
    K = smoothness_order(n)
    lo, hi, w = 0.0, 5.0, 0.1
    s = ca.SX.sym("s")
    d = [project(s, lo, hi, w, K)]
    for _ in range(n + 1):
        d.append(ca.jacobian(d[-1], s))
    f = ca.Function("dpi", [s], d)
    h = 1e-7
    for join in (lo, hi):
        left = [float(v) for v in f(join - h)]
        right = [float(v) for v in f(join + h)]
        for k in range(1, n + 1):  # derivative of order k
            expected = 1.0 if k == 1 else 0.0
            assert left[k] == pytest.approx(expected, abs=1e-5), (join, k)
            assert right[k] == pytest.approx(expected, abs=1e-5), (join, k)
    # the derivatives stay bounded everywhere
    grid = np.linspace(-3, 8, 2201)
    vals = np.asarray(ca.Function("g", [s], [ca.vertcat(*d[1:n + 1])]).map(grid.size)(grid))
    assert np.all(np.isfinite(vals))


def test_projection_integral_against_quadrature_and_closed_form():
    lo, hi, w, K = 0.0, 5.0, 0.1, 2
    truth = 1.0
    # inside the box: ∫_θ^s (σ - θ) dσ = (s - θ)²/2
    s = np.array([0.0, 1.0, 2.5, 5.0])
    np.testing.assert_allclose(projection_integral(s, truth, lo, hi, w, K), (s - truth) ** 2 / 2,
                               rtol=1e-12, atol=1e-14)
    # outside: compare with a dense trapezoid rule
    for si in (5.05, 5.4, 9.0, -0.3):
        grid = np.linspace(truth, si, 200001)
        ref = np.trapezoid(project(grid, lo, hi, w, K) - truth, grid)
        assert projection_integral(si, truth, lo, hi, w, K)[0] == pytest.approx(ref, rel=1e-8)
        assert projection_integral(si, truth, lo, hi, w, K)[0] > 0
