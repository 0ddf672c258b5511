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

from ..errors import ParameterError
from .values import Expr

__all__ = ["g", "project", "projection_integral", "smoothness_order"]

_R_MAX = 30.0  # g(r) == 1 to double precision well before this; avoids overflow


def smoothness_order(n: int) -> int:
    """The ``K`` that makes ``π`` at least ``C^{n+1}`` at the joins.

    The design differentiates virtual controls up to order ``n - 1``; one more order keeps the
    closed-loop Jacobian continuous and one more the certificate's ``V̇``.
    """
    return max(1, (n + 1) // 2)


def _poly(r, K: int):
    return sum(r ** (2 * k + 1) / (2 * k + 1) for k in range(K + 1))


def g(r: Expr, K: int) -> Expr:
    """The saturating join function ``g`` (odd, ``g(0)=0``, ``g'(0)=1``, ``|g| < 1``)."""
    if isinstance(r, (ca.SX, ca.MX, ca.DM)):
        return ca.tanh(_poly(ca.fmin(ca.fmax(r, -_R_MAX), _R_MAX), K))
    r = np.clip(np.asarray(r, dtype=float), -_R_MAX, _R_MAX)
    return np.tanh(_poly(r, K))


def project(s: Expr, lo: Expr, hi: Expr, width: Expr, K: int) -> Expr:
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


def projection_integral(s: Expr, truth: Expr, lo: Expr, hi: Expr, width: Expr,
                        K: int) -> Expr:
    """``∫_{truth}^{s} (π(σ) - truth) dσ`` (the integrand of (22) and (26)), on an array of ``s``.

    Non-negative when ``truth`` lies in the box, and zero only at ``s = truth``; its derivative
    in ``s`` is ``π(s) - truth`` (23). The path from ``truth`` to ``s`` is split where it
    crosses the box's edges, and each piece is integrated without cancellation: in the box
    ``∫ (σ - truth) dσ = (b - a)((a - truth) + (b - truth))/2``; above it, with
    ``σ = hi + w ρ``, ``w (hi - truth)(ρ_b - ρ_a) + w² ∫ g(ρ) dρ``, and the mirror image below.
    ``∫ g`` is Gauss–Legendre quadrature on two panels up to ``ρ = 4`` (where ``g`` has reached
    1 in double precision) and exact beyond. The work is vectorised over ``s``; only the
    pieces outside the box are integrated. For ``truth`` in the box all pieces have the sign
    of ``s - truth``, so the value has a small relative error however far ``s`` lies outside.

    Examples
    --------
    >>> float(projection_integral(0.5, 0.2, 0.0, 1.0, 0.1, 1)[0])  # (0.5 - 0.2)² / 2
    0.045
    """
    _check_box(lo, hi, width)
    s = np.atleast_1d(np.asarray(s, dtype=float))
    lo, hi, w, th = float(lo), float(hi), float(width), float(truth)
    # the box: where the path [truth, s] meets [lo, hi], π(σ) = σ
    a, b = np.clip(th, lo, hi), np.clip(s, lo, hi)
    out = 0.5 * (b - a) * ((a - th) + (b - th))
    # above: σ = hi + w ρ, ∫ (hi + w g(ρ) - truth) w dρ (+0 where no path leaves the box)
    if th > hi or np.any(s > hi):
        ra, rb = max(th - hi, 0.0) / w, np.maximum(s - hi, 0.0) / w
        out += w * ((hi - th) * (rb - ra) + w * _g_integral(ra, rb, K))
    else:
        out += 0.0
    # below: σ = lo - w ρ, ∫ (lo - w g(ρ) - truth) (-w dρ)
    if th < lo or np.any(s < lo):
        ra, rb = max(lo - th, 0.0) / w, np.maximum(lo - s, 0.0) / w
        out += w * ((th - lo) * (rb - ra) + w * _g_integral(ra, rb, K))
    else:
        out += 0.0
    return out


_G_CUT = 4.0  # g(r) == 1.0 in double precision for r >= 4 (any K >= 1)
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(40)


def _g_integral(ra: float, rb: np.ndarray, K: int) -> np.ndarray:
    """``∫_{ra}^{rb} g(ρ) dρ`` for ``ra >= 0`` and each ``rb >= 0``: Gauss–Legendre on
    ``[min(ra, 4), min(rb, 4)]`` (two panels), plus ``max(rb, 4) - max(ra, 4)`` where
    ``g = 1``."""
    c0, c1 = min(ra, _G_CUT), np.minimum(rb, _G_CUT)
    out = np.maximum(rb, _G_CUT) - max(ra, _G_CUT)
    todo = np.flatnonzero(c1 != c0)
    if todo.size:
        # each distinct end once: a run's saturated points all end at 4, a frozen estimate
        # repeats its value
        e1, which = np.unique(c1[todo], return_inverse=True)
        part = np.zeros(e1.size)
        for f0, f1 in ((0.0, 0.4), (0.4, 1.0)):  # panels at 0-40 % and 40-100 % of the piece
            p0, p1 = c0 + f0 * (e1 - c0), c0 + f1 * (e1 - c0)
            mid, half = 0.5 * (p0 + p1), 0.5 * (p1 - p0)
            part += half * (_g_nodes(mid[:, None] + half[:, None] * _NODES[None, :], K)
                            @ _WEIGHTS)
        out[todo] += part[which]
    return out


def _g_nodes(r: np.ndarray, K: int) -> np.ndarray:
    """:func:`g` on the quadrature's nodes (``0 <= r <= 4``), its odd polynomial by Horner's
    rule in ``r²``: the same function to rounding, without the powers' cost."""
    r2 = r * r
    acc = np.full_like(r, 1.0 / (2 * K + 1))
    for k in range(K - 1, -1, -1):
        acc *= r2
        acc += 1.0 / (2 * k + 1)
    return np.tanh(r * acc)


def _check_box(lo, hi, width) -> None:
    """Reject an inverted box or a non-positive width given as numbers."""
    if any(isinstance(q, (ca.SX, ca.MX)) for q in (lo, hi, width)):
        return
    lo_, hi_, w_ = (np.asarray(q, dtype=float) for q in (lo, hi, width))
    if np.any(~np.isfinite(lo_)) or np.any(~np.isfinite(hi_)):
        raise ParameterError("lo" if np.any(~np.isfinite(lo_)) else "hi",
                             f"the projection box must be finite, got [{lo}, {hi}]")
    if np.any(lo_ > hi_):
        raise ParameterError("lo", f"the projection box is inverted: lo = {lo} exceeds "
                                    f"hi = {hi}; a box needs lo <= hi")
    if np.any(~(w_ > 0)) or np.any(~np.isfinite(w_)):
        raise ParameterError("width", f"the projection width must be finite and > 0, got "
                                      f"{width}")
