"""Smooth projection (§4): identity on the box, bounded, smooth at the joins."""

import itertools

import casadi as ca
import numpy as np
import pytest

from rabc.model.projection import project, projection_integral, smoothness_order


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


@pytest.mark.parametrize("w", [0.3, 1e-3])
@pytest.mark.parametrize("K", [1, 2, 3, 4])
def test_projection_integral_against_adaptive_quadrature(K, w):
    """The closed form plus Gauss-Legendre rule of ``projection_integral`` against SciPy's
    adaptive quadrature of ``π(σ) - θ``, on points inside, at and beyond the box (up to 1e7
    widths beyond it), for truths inside the box, on its edges, in its margin and beyond."""
    from scipy.integrate import quad
    from scipy.optimize import brentq

    lo, hi = -1.0, 2.0
    off = np.concatenate([w * np.array([1e-3, 0.1, 0.5, 1.0, 2.0, 3.9, 4.0, 4.1, 10.0, 100.0,
                                        1e3]), [1.0, 1e2, 1e4]])
    grid = np.concatenate([np.linspace(lo, hi, 13), np.linspace(lo - 6 * w, hi + 6 * w, 61),
                           hi + off, lo - off])
    truths = [lo, -0.4, 0.3, hi, hi + 0.5 * w, hi + 3 * w, lo - 0.2 * w, lo - 10 * w]
    for truth in truths:
        s = np.unique(np.append(grid, truth))

        def f(x, truth=truth):
            return float(project(x, lo, hi, w, K)) - truth

        # SciPy integrates between consecutive nodes: the points, θ, the joins, where g has
        # saturated to 1 (r = 4) and the one zero σ* of the monotone π - θ, if any; then
        # ∫_θ^s is a sum of pieces, and ∫_θ^s |π - θ| the sum of their magnitudes
        nodes = [truth, lo - 4 * w, lo, hi, hi + 4 * w]
        if f(s[0]) * f(s[-1]) < 0:
            nodes.append(brentq(f, s[0], s[-1], xtol=1e-15, rtol=4 * np.finfo(float).eps))
        nodes = np.unique(np.concatenate([s, nodes]))
        # near θ, π(σ) - θ has size about d = |σ - θ| but an absolute rounding error of
        # eps |θ|: no quadrature resolves points closer than 5e-5 |θ| (there eps |θ|/d would
        # exceed 4e-12), so they are left out. The smallest value compared is then about d²/2
        # at the nearest point: epsabs is far below that (and the error estimates are checked)
        d = np.abs(s - truth)
        far = d > 5e-5 * max(1.0, abs(truth))
        epsabs = 1e-13 * np.min(d[far]) ** 2 / 2
        pieces = np.array([quad(f, a, b, epsabs=epsabs, epsrel=1e-13, limit=200)[:2]
                           for a, b in itertools.pairwise(nodes)])
        # summed outwards from θ (never differenced: that would cancel)
        i0 = int(np.flatnonzero(nodes == truth)[0])
        ref, mag, err = (np.zeros(nodes.size) for _ in range(3))
        for cum, col in ((ref, pieces[:, 0]), (mag, np.abs(pieces[:, 0])), (err, pieces[:, 1])):
            cum[i0 + 1:] = np.cumsum(col[i0:])
            cum[:i0] = np.cumsum(col[:i0][::-1])[::-1]
        ref[:i0] *= -1  # ∫_θ^s = -∫_s^θ
        ref, mag, err = (c[np.searchsorted(nodes, s)] for c in (ref, mag, err))

        got = projection_integral(s, truth, lo, hi, w, K)
        assert got.shape == s.shape
        # mag = |ref| where π - θ keeps its sign; across σ* the integral can cancel, and the
        # agreement is then measured relative to ∫|π - θ|
        assert np.all(err[far] <= 1e-12 * mag[far])  # the reference is good enough
        rel = np.abs(got - ref)[far] / mag[far]
        assert np.max(rel) <= 1e-10, (truth, s[far][np.argmax(rel)], np.max(rel))
        # and exactly zero at s = θ, wherever θ lies
        assert np.all(got[s == truth] == 0.0)


def test_projection_integral_integrates_each_distinct_end_once(monkeypatch):
    """A run's points beyond the box where g has saturated (r >= 4) share one piece of
    quadrature, and so do repeated values: g is evaluated once per distinct end, and each
    point's value is the one it has on its own."""
    import rabc.model.projection as P

    lo, hi, w, K, truth = 0.0, 2.0, 0.1, 2, 0.7
    s = np.concatenate([np.full(500, hi + 9 * w), np.linspace(hi + 5 * w, hi + 50 * w, 300),
                        np.full(200, lo - 0.5 * w), np.linspace(lo, hi, 100)])
    alone = np.array([projection_integral(si, truth, lo, hi, w, K)[0] for si in s])
    evaluated = []
    g = P._g_nodes

    def counting(r, K):
        evaluated.append(np.size(r))
        return g(r, K)

    monkeypatch.setattr(P, "_g_nodes", counting)
    got = projection_integral(s, truth, lo, hi, w, K)
    # above: every point ends at r = 4 (one end); below: one repeated end; two panels each
    assert sum(evaluated) == 2 * 2 * P._NODES.size
    np.testing.assert_allclose(got, alone, rtol=4 * np.finfo(float).eps, atol=0.0)


@pytest.mark.parametrize("K", [1, 2, 3, 4])
def test_the_quadratures_integrand_is_g_to_rounding(K):
    """The quadrature evaluates g's polynomial by Horner's rule: the same g, to a few ulps."""
    import rabc.model.projection as P

    r = np.linspace(0.0, P._G_CUT, 4001)
    np.testing.assert_allclose(P._g_nodes(r, K), P.g(r, K), rtol=4 * np.finfo(float).eps,
                               atol=0.0)


def test_a_path_inside_the_box_integrates_nothing_outside_it(monkeypatch):
    """Points and truth in the box: the closed form alone, no quadrature of g."""
    import rabc.model.projection as P

    calls = []
    integral = P._g_integral
    monkeypatch.setattr(P, "_g_integral", lambda *a: calls.append(a) or integral(*a))
    s = np.linspace(-1.0, 2.0, 301)
    got = projection_integral(s, 0.25, -1.0, 2.0, 0.1, 2)
    assert calls == []
    np.testing.assert_array_equal(got, 0.5 * (s - 0.25) * (s - 0.25 + 0.0))
    projection_integral(np.append(s, 2.05), 0.25, -1.0, 2.0, 0.1, 2)
    assert len(calls) == 1  # above the box only
