"""The gain condition (53): ``Λ`` must be positive definite."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["GainCondition", "gain_condition"]


@dataclass(frozen=True)
class GainCondition:
    """``Λ`` (tridiagonal, ``Λ_ii = k_i c_i``, ``Λ_{i,i+1} = -c_i/2``) and its smallest eigenvalue."""

    Lambda: np.ndarray
    lambda_min: float
    weakest_step: int

    @property
    def ok(self) -> bool:
        return self.lambda_min > 0

    def message(self) -> str:
        if self.ok:
            return f"gain condition (53) holds: λ_min(Λ) = {self.lambda_min:.4g} > 0"
        return (
            f"gain condition (53) fails: λ_min(Λ) = {self.lambda_min:.4g} <= 0; "
            f"raise k[{self.weakest_step}] (k{self.weakest_step + 1}), the gain of the step "
            "that weighs most in the weakest direction"
        )


def gain_condition(k, c) -> GainCondition:
    """Build ``Λ`` of (53) and check it.

    Examples
    --------
    >>> gc = gain_condition([200.0, 20.0], [1.0, 1.0])
    >>> gc.ok, round(gc.lambda_min, 4)
    (True, 19.9986)
    """
    k = np.asarray(k, dtype=float).ravel()
    c = np.asarray(c, dtype=float).ravel()
    n = k.size
    L = np.diag(k * c)
    for i in range(n - 1):
        L[i, i + 1] = L[i + 1, i] = -c[i] / 2
    w, vecs = np.linalg.eigh(L)
    weakest = int(np.argmax(np.abs(vecs[:, 0])))
    return GainCondition(L, float(w[0]), weakest)
