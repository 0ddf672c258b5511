"""The gain condition (53): ``Λ`` must be positive definite."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["GainCondition", "GainConditionWarning", "Lever", "gain_condition"]


class GainConditionWarning(UserWarning):
    """The gain condition (53) fails: Theorem 1 does not apply to these gains."""


@dataclass(frozen=True)
class GainCondition:
    """``Λ`` (tridiagonal, ``Λ_ii = k_i c_i``, ``Λ_{i,i+1} = -c_i ḡ_i/2``) and its smallest
    eigenvalue (``ḡ_i`` bounds the coupling ``|g_i|``; 1 in the paper's class).

    ``weakest_step`` is the step whose gain weighs most in the eigenvector of ``λ_min``;
    ``c`` holds the weights ``c_i``.
    """

    Lambda: np.ndarray
    lambda_min: float
    weakest_step: int
    c: np.ndarray

    @property
    def ok(self) -> bool:
        return self.lambda_min > 0

    def k_threshold(self, i: int) -> float:
        """The value ``k_i`` must exceed for ``Λ`` to be positive definite, the other gains fixed.

        ``inf`` when raising ``k_i`` alone cannot make ``Λ`` positive definite.
        """
        lo, _ = self._interval(i, "k")
        return lo

    def c_interval(self, i: int) -> tuple[float, float]:
        """The open interval ``(lo, hi)`` of ``c_i`` that makes ``Λ`` positive definite, the
        other gains and weights fixed (``(nan, nan)`` when none does).

        ``c_i`` scales row ``i`` of ``Λ`` (``k_i c_i`` and ``−c_i ḡ_i/2``), so a weight can be
        too large as well as too small: for ``i < n`` the interval is bounded above.
        """
        return self._interval(i, "c")

    def _interval(self, i: int, lever: str) -> tuple[float, float]:
        """Where ``Λ`` is positive definite as ``k_i`` (or ``c_i``) alone varies.

        Without row and column ``i``, ``Λ`` (``R``) does not depend on ``k_i`` or ``c_i``;
        ``Λ > 0`` ⇔ ``R > 0`` and the Schur complement ``Λ_ii − bᵀ R⁻¹ b > 0``, with ``b`` the
        rest of column ``i``. In ``k_i``: ``k_i c_i > bᵀR⁻¹b``. In ``c_i``:
        ``b = b₀ + c_i b₁`` (``b₁`` the entry ``−ḡ_i/2`` of step ``i + 1``), a quadratic
        ``a c² − β c + γ < 0`` with ``a = b₁ᵀR⁻¹b₁``, ``β = k_i − 2 b₀ᵀR⁻¹b₁``,
        ``γ = b₀ᵀR⁻¹b₀``.
        """
        L, c = self.Lambda, self.c
        n = L.shape[0]
        none = (float("inf"), float("inf")) if lever == "k" else (float("nan"), float("nan"))
        keep = [j for j in range(n) if j != i]
        rest = L[np.ix_(keep, keep)]
        if keep and np.linalg.eigvalsh(rest)[0] <= 0:
            return none
        b = L[keep, i]
        if lever == "k":
            need = float(b @ np.linalg.solve(rest, b)) if keep else 0.0
            return need / float(c[i]), float("inf")
        k_i = L[i, i] / c[i]
        b1 = np.zeros(len(keep))
        if i + 1 < n:  # Λ_{i,i+1} = −c_i ḡ_i/2 scales with c_i; Λ_{i−1,i} does not
            b1[keep.index(i + 1)] = L[i, i + 1] / c[i]
        b0 = b - c[i] * b1
        if keep:
            Rb0, Rb1 = np.linalg.solve(rest, b0), np.linalg.solve(rest, b1)
            a, beta, gam = float(b1 @ Rb1), float(k_i - 2 * b0 @ Rb1), float(b0 @ Rb0)
        else:
            a, beta, gam = 0.0, float(k_i), 0.0
        if a <= 0:  # the last step: c_n k_n > γ
            return (gam / beta, float("inf")) if beta > 0 else none
        disc = beta * beta - 4 * a * gam
        if beta <= 0 or disc <= 0:
            return none
        root = np.sqrt(disc)
        return max(float((beta - root) / (2 * a)), 0.0), float((beta + root) / (2 * a))

    def levers(self) -> list[Lever]:
        """Every gain ``k_i`` and weight ``c_i`` that alone (the others held) makes ``Λ``
        positive definite, with the range that does and a value inside it.

        Empty when the condition holds, or when no single change suffices.

        Examples
        --------
        >>> for lv in gain_condition([0.1, 0.1], [1.0, 1.0]).levers():
        ...     print(lv.describe())
        raise k[0] (k1) above 2.5, e.g. k1 = 3.8
        raise k[1] (k2) above 2.5, e.g. k2 = 3.8
        set c[0] (c1) between 0 and 0.04, e.g. c1 = 0.02
        raise c[1] (c2) above 25, e.g. c2 = 38
        """
        if self.ok:
            return []
        out = []
        n = self.Lambda.shape[0]
        for name in ("k", "c"):
            for i in range(n):
                lo, hi = self._interval(i, name)
                if not np.isfinite(lo):
                    continue
                out.append(Lever(name, i, lo, hi, _inside(lo, hi)))
        return out

    def message(self) -> str:
        if self.ok:
            return f"gain condition (53) holds: λ_min(Λ) = {self.lambda_min:.4g} > 0"
        levers = self.levers()
        how = ("any one of these alone satisfies it, the others held: "
               + "; ".join(lv.describe() for lv in levers) if levers else
               f"no single gain or weight satisfies it alone: raise k[{self.weakest_step}] "
               f"(k{self.weakest_step + 1}) and the gains of its neighbouring steps")
        return (
            f"gain condition (53) fails: λ_min(Λ) = {self.lambda_min:.4g} <= 0, so Λ is not "
            f"positive definite and Theorem 1 does not apply; {how}"
        )


@dataclass(frozen=True)
class Lever:
    """One gain (``"k"``) or weight (``"c"``) of step ``index`` that alone satisfies (53):
    any value in the open interval ``(lo, hi)`` does, ``value`` is one of them."""

    name: str
    index: int
    lo: float
    hi: float
    value: float

    def describe(self) -> str:
        i, nm = self.index, self.name
        what = (f"raise {nm}[{i}] ({nm}{i + 1}) above {self.lo:.3g}" if not np.isfinite(self.hi)
                else f"set {nm}[{i}] ({nm}{i + 1}) between {self.lo:.3g} and {self.hi:.3g}")
        return f"{what}, e.g. {nm}{i + 1} = {self.value:.6g}"


def _inside(lo: float, hi: float) -> float:
    """A short value strictly inside ``(lo, hi)``: 1.5 lo for an unbounded range, the middle
    of a bounded one, rounded to two significant digits when that stays inside."""
    x = 1.5 * lo if not np.isfinite(hi) else 0.5 * (lo + hi)
    if x <= 0:
        x = 1.0
    r = float(f"{x:.2g}")
    return r if lo < r < hi else x


def gain_condition(k, c, g=None) -> GainCondition:
    """Build ``Λ`` of (53) and check it.

    ``g`` bounds the couplings ``|g_i|`` where the plant operates (``n`` entries, the last
    unused; default ones, the paper's class). The cross term of steps i and i+1 in ``V̇`` is
    ``c_i g_i z_i z_{i+1}``; ``λ_min(Λ)`` falls as ``|g_i|`` grows, so the bound covers every
    state of the region.

    Examples
    --------
    >>> gc = gain_condition([200.0, 20.0], [1.0, 1.0])
    >>> gc.ok, round(gc.lambda_min, 4)
    (True, 19.9986)
    >>> print(gain_condition([0.1, 0.1], [1.0, 1.0]).message())  # doctest: +NORMALIZE_WHITESPACE
    gain condition (53) fails: λ_min(Λ) = -0.4 <= 0, so Λ is not positive definite and
    Theorem 1 does not apply; any one of these alone satisfies it, the others held: raise k[0]
    (k1) above 2.5, e.g. k1 = 3.8; raise k[1] (k2) above 2.5, e.g. k2 = 3.8; set c[0] (c1)
    between 0 and 0.04, e.g. c1 = 0.02; raise c[1] (c2) above 25, e.g. c2 = 38
    """
    k = np.asarray(k, dtype=float).ravel()
    c = np.asarray(c, dtype=float).ravel()
    n = k.size
    gb = np.ones(n) if g is None else np.abs(np.asarray(g, dtype=float).ravel())
    L = np.diag(k * c)
    for i in range(n - 1):
        L[i, i + 1] = L[i + 1, i] = -c[i] / 2 if g is None else -c[i] * gb[i] / 2
    w, vecs = np.linalg.eigh(L)
    weakest = int(np.argmax(np.abs(vecs[:, 0])))
    return GainCondition(L, float(w[0]), weakest, c)
