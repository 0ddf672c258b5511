"""Integrable robust-term functions ``δ_i(t) = a3 / (a1 t² + a2)`` (18)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .. import _validate as V
from .values import Expr

__all__ = ["Delta"]


@dataclass(frozen=True)
class Delta:
    """``δ(t) = a3 / (a1 t² + a2)``: smooth, positive, with a finite integral (Assumption 4).

    Parameters
    ----------
    a3, a1, a2 : float
        Positive constants. The paper's examples use ``δ(t) = 5000 / (t² + 1)``.

    Examples
    --------
    >>> d = Delta(5000.0)
    >>> d(0.0), round(float(d.integral(np.inf)), 1)
    (5000.0, 7854.0)
    """

    a3: float = 5000.0
    a1: float = 1.0
    a2: float = 1.0

    def __post_init__(self) -> None:
        for nm in ("a3", "a1", "a2"):
            object.__setattr__(self, nm, V.positive(f"delta.{nm}", getattr(self, nm)))

    def __call__(self, t):
        """``δ(t)`` for a float, an array or a CasADi symbol."""
        return self.a3 / (self.a1 * t**2 + self.a2)

    def integral(self, t: float | np.ndarray) -> float | np.ndarray:
        """``∫_0^t δ = a3 / sqrt(a1 a2) · atan(t sqrt(a1/a2))`` (closed form)."""
        t = np.asarray(t, dtype=float)
        return self.a3 / math.sqrt(self.a1 * self.a2) * np.arctan(t * math.sqrt(self.a1 / self.a2))

    @staticmethod
    def symbolic(t: Expr, a3: Expr, a1: Expr, a2: Expr) -> Expr:
        """``δ(t)`` with symbolic constants (the inputs of a built loop)."""
        return a3 / (a1 * t**2 + a2)
