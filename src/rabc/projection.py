"""Smooth projection (§4, (19)–(27)).

``π(s) = s`` on ``[lo, hi]``; above the box ``π(s) = hi + w g((s - hi)/w)`` and the mirror
image below it, with ``g(r) = tanh(r + r³/3 + … + r^{2K+1}/(2K+1))``. The odd polynomial is the
Taylor series of ``atanh``, so ``g(r) = r + O(r^{2K+3})``: ``π`` is ``C^{2K+2}`` at the joins,
nondecreasing (strictly increasing until ``g`` saturates in floating point), and
``π(R) ⊂ [lo - w, hi + w]``. **[resolved]** The paper leaves the formula
to its reference [14]; any function with these properties satisfies the design.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

__all__ = ["smoothness_order", "g", "project", "projection_integral"]

_R_MAX = 30.0  # g(r) == 1 to double precision well before this; avoids overflow


def smoothness_order(n: int) -> int:
    """The ``K`` that makes ``π`` at least ``C^{n+1}`` at the joins.

    The design differentiates virtual controls up to order ``n - 1``; one more order keeps the
    closed-loop Jacobian continuous and one more the certificate's ``V̇``.
    """
    return max(1, (n + 1) // 2)


def _poly(r, K: int):
    return sum(r ** (2 * k + 1) / (2 * k + 1) for k in range(K + 1))


def g(r, K: int):
    """The saturating join function ``g`` (odd, ``g(0)=0``, ``g'(0)=1``, ``|g| < 1``)."""
    if isinstance(r, (ca.SX, ca.MX, ca.DM)):
        return ca.tanh(_poly(ca.fmin(ca.fmax(r, -_R_MAX), _R_MAX), K))
    r = np.clip(np.asarray(r, dtype=float), -_R_MAX, _R_MAX)
    return np.tanh(_poly(r, K))


def project(s, lo, hi, width, K: int):
    """Smooth projection ``π(s)`` of a scalar into ``[lo - width, hi + width]``.

    Parameters
    ----------
    s : float, array or CasADi scalar
        The raw adaptation state.
    lo, hi : float or CasADi scalar
        The box; ``lo <= hi``.
    width : float or CasADi scalar
        The margin ``ε_i > 0`` the projection may leave the box by.
    K : int
        Smoothness: ``π`` is ``C^{2K+2}`` at the joins.

    Examples
    --------
    >>> float(project(0.3, 0.0, 1.0, 0.1, 2))
    0.3
    >>> 1.0 < float(project(50.0, 0.0, 1.0, 0.1, 2)) <= 1.1
    True
    """
    _check_box(lo, hi, width)
    if isinstance(s, (ca.SX, ca.MX)) or any(isinstance(q, (ca.SX, ca.MX)) for q in (lo, hi, width)):
        above = hi + width * g((s - hi) / width, K)
        below = lo - width * g((lo - s) / width, K)
        return ca.if_else(s > hi, above, ca.if_else(s < lo, below, s))
    s = np.asarray(s, dtype=float)
    with np.errstate(invalid="ignore", over="ignore"):
        above = hi + width * g((s - hi) / width, K)
        below = lo - width * g((lo - s) / width, K)
    return np.where(s > hi, above, np.where(s < lo, below, s))


def projection_integral(s, truth, lo, hi, width, K: int):
    """``∫_{truth}^{s} (π(σ) - truth) dσ`` (the integrand of (22) and (26)), numerically.

    Non-negative when ``truth`` lies in the box, and zero only at ``s = truth``. Its
    derivative in ``s`` is ``π(s) - truth`` (23). Closed form where ``s`` and ``truth`` lie in
    the box; elsewhere the closed form on the box plus Gauss–Legendre quadrature on the joins.

    Examples
    --------
    >>> float(projection_integral(0.5, 0.2, 0.0, 1.0, 0.1, 1)[0])  # (0.5 - 0.2)² / 2
    0.045
    """
    _check_box(lo, hi, width)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    out = 0.5 * (s - truth) ** 2  # exact where π(σ) = σ on the whole path
    outside = (np.minimum(s, truth) < lo) | (np.maximum(s, truth) > hi)
    if not outside.any():
        return out
    nodes, weights = np.polynomial.legendre.leggauss(40)
    for i in np.flatnonzero(outside):
        a, b = float(truth), float(s[i])
        # split at the joins (and where g has saturated) so each piece is smooth
        joins = (lo, hi, lo - 3 * width, hi + 3 * width)
        cuts = sorted({a, b, *[c for c in joins if min(a, b) < c < max(a, b)]})
        total = 0.0
        for c0, c1 in zip(cuts[:-1], cuts[1:]):
            mid, half = 0.5 * (c0 + c1), 0.5 * (c1 - c0)
            sig = mid + half * nodes
            total += half * float(np.sum(weights * (project(sig, lo, hi, width, K) - a)))
        out[i] = total if b >= a else -total
    return out


def _check_box(lo, hi, width) -> None:
    """Reject an inverted box or a non-positive width given as numbers."""
    if any(isinstance(q, (ca.SX, ca.MX)) for q in (lo, hi, width)):
        return
    lo_, hi_, w_ = (np.asarray(q, dtype=float) for q in (lo, hi, width))
    if np.any(~np.isfinite(lo_)) or np.any(~np.isfinite(hi_)):
        raise ValueError(f"the projection box must be finite, got [{lo}, {hi}]")
    if np.any(lo_ > hi_):
        raise ValueError(f"the projection box is inverted: lo = {lo} exceeds hi = {hi}; "
                         "a box needs lo <= hi")
    if np.any(~(w_ > 0)) or np.any(~np.isfinite(w_)):
        raise ValueError(f"the projection width must be finite and > 0, got {width}")
