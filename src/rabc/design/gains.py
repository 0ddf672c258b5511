"""The gain condition (53): ``Λ`` must be positive definite."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["GainCondition", "GainConditionWarning", "gain_condition"]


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
        L = self.Lambda
        n = L.shape[0]
        keep = [j for j in range(n) if j != i]
        rest = L[np.ix_(keep, keep)]
        if keep and np.linalg.eigvalsh(rest)[0] <= 0:
            return float("inf")
        b = L[keep, i]
        # Λ > 0  ⇔  rest > 0 and k_i c_i > bᵀ rest⁻¹ b (Schur complement)
        need = float(b @ np.linalg.solve(rest, b)) if keep else 0.0
        return need / float(self.c[i])

    def message(self) -> str:
        if self.ok:
            return f"gain condition (53) holds: λ_min(Λ) = {self.lambda_min:.4g} > 0"
        i = self.weakest_step
        thr = self.k_threshold(i)
        how = (f"raise k[{i}] (k{i + 1}) above {thr:.4g} (the other gains fixed)"
               if np.isfinite(thr) else
               f"raise k[{i}] (k{i + 1}) and the gains of its neighbouring steps")
        return (
            f"gain condition (53) fails: λ_min(Λ) = {self.lambda_min:.4g} <= 0, so Λ is not "
            f"positive definite and Theorem 1 does not apply; {how}"
        )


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
    Theorem 1 does not apply; raise k[0] (k1) above 2.5 (the other gains fixed)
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
