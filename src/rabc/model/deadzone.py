"""The actuator dead-zone, its smooth inverse and the Lemma 1 bound (§2–3).

A dead-zone maps the command ``v`` to the actuator output ``u``::

    u = DZ(v) = m_r (v - b_r)   if v >= b_r
              = 0               if b_l < v < b_r
              = m_l (v - b_l)   if v <= b_l                          (2)

Every function here accepts NumPy arrays and CasADi symbols alike.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import ParameterError
from .values import Expr

__all__ = [
    "DeadZone",
    "DeadZoneModel",
    "lemma1_bound",
    "omega_hat",
    "phi_l",
    "phi_r",
    "smooth_inverse",
]


def _is_symbolic(x: object) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def _tanh(x):
    return ca.tanh(x) if _is_symbolic(x) else np.tanh(x)


def _eps(eps):
    """``ε`` checked when it is a number (a symbol is checked where its value is set)."""
    return eps if _is_symbolic(eps) else V.positive("eps", eps)


def phi_r(s: Expr, eps: float) -> Expr:
    """Smooth right indicator ``Φ_r(s) = e^{s/ε} / (e^{s/ε} + e^{-s/ε})`` (3).

    Written as ``(1 + tanh(s/ε)) / 2``, which is the same function without overflow.

    Examples
    --------
    >>> float(phi_r(0.0, 0.1))
    0.5
    """
    return 0.5 * (1 + _tanh(s / _eps(eps)))


def phi_l(s: Expr, eps: float) -> Expr:
    """Smooth left indicator ``Φ_l(s) = 1 - Φ_r(s)`` (4)."""
    return 0.5 * (1 - _tanh(s / _eps(eps)))


def omega_hat(v: Expr, eps: float) -> list[Expr]:
    """Smooth dead-zone regressor ``ω̂ = [Φ_r v, -Φ_r, Φ_l v, -Φ_l]`` (7), as a 4-list."""
    pr, pl = phi_r(v, eps), phi_l(v, eps)
    return [pr * v, -pr, pl * v, -pl]


def smooth_inverse(u_d: Expr, theta_d_hat: Sequence[Expr], eps: float) -> Expr:
    """Smooth dead-zone inverse ``v = DI(u_d)`` (9).

    ``v = (u_d + θ̂_d2)/θ̂_d1 Φ_r(u_d) + (u_d + θ̂_d4)/θ̂_d3 Φ_l(u_d)``, with
    ``θ̂_d = [m̂_r, m̂_r b̂_r, m̂_l, m̂_l b̂_l]``.

    Examples
    --------
    >>> dz = DeadZone(1.0, 1.0, 1.0, -1.0)
    >>> round(float(dz(smooth_inverse(2.0, dz.theta_d, 1e-3))), 9)
    2.0
    """
    eps = _eps(eps)
    t1, t2, t3, t4 = (theta_d_hat[k] for k in range(4))
    for k, nm in ((0, "m̂_r"), (2, "m̂_l")):
        tk = theta_d_hat[k]
        if not _is_symbolic(tk) and not float(tk) > 0:
            raise ParameterError(f"theta_d_hat[{k}]",
                                 f"theta_d_hat[{k}] (the slope estimate {nm}) must be > 0: the "
                             f"inverse divides by it; got {float(tk):g}")
    return (u_d + t2) / t1 * phi_r(u_d, eps) + (u_d + t4) / t3 * phi_l(u_d, eps)


@dataclass(frozen=True)
class DeadZone:
    """A dead-zone with slopes ``mr, ml > 0`` and breakpoints ``br >= 0 >= bl`` (2).

    Parameters
    ----------
    mr, ml : float
        Right and left slopes, > 0.
    br, bl : float
        Right breakpoint (>= 0) and left breakpoint (<= 0).

    Examples
    --------
    >>> dz = DeadZone(mr=1.0, ml=1.0, br=5.0, bl=-3.0)
    >>> dz([-4.0, 0.0, 6.0]).tolist()
    [-1.0, 0.0, 1.0]
    """

    mr: float
    ml: float
    br: float
    bl: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mr", V.positive("mr", self.mr))
        object.__setattr__(self, "ml", V.positive("ml", self.ml))
        object.__setattr__(self, "br", V.nonnegative("br", self.br))
        bl = V.real("bl", self.bl)
        if bl > 0:
            raise ParameterError("bl", f"bl must be <= 0, got {bl:g}")
        object.__setattr__(self, "bl", bl)

    @property
    def theta_d(self) -> np.ndarray:
        """``θ_d = [m_r, m_r b_r, m_l, m_l b_l]`` (5)."""
        return np.array([self.mr, self.mr * self.br, self.ml, self.ml * self.bl])

    def __call__(self, v):
        """``u = DZ(v)``; NumPy arrays in, arrays out; CasADi symbols in, symbols out."""
        return evaluate(v, self.mr, self.ml, self.br, self.bl)


def evaluate(v: Expr, mr: float, ml: float, br: float, bl: float) -> Expr:
    """``DZ(v)`` with possibly symbolic parameters (the true values in a built loop)."""
    if _is_symbolic(v) or any(_is_symbolic(q) for q in (mr, ml, br, bl)):
        return mr * ca.fmax(v - br, 0) + ml * ca.fmin(v - bl, 0)
    v = np.asarray(v, dtype=float)
    return mr * np.maximum(v - br, 0.0) + ml * np.minimum(v - bl, 0.0)


def lemma1_bound(v: Expr, dz: DeadZone, eps: float) -> Expr:
    """Upper bound (12) on ``|d_ω| = |DZ(v) - θ_dᵀ ω̂(v)|``.

    Derived from ``d_ω = Φ_l(v)[(m_r - m_l) v - (m_r b_r - m_l b_l)]`` for ``v >= b_r``
    (and its mirror for ``v <= b_l``) with ``sup |v| Φ_l(v) <= ε/(2e)``. **[resolved]** The
    garbled text of (12) shows ``e^{2 b_r/ε}`` in the third case too; the derivation gives
    ``e^{-2 b_l/ε}`` there, which is used.

    Examples
    --------
    >>> dz = DeadZone(1.0, 1.0, 1.0, -1.0)
    >>> float(lemma1_bound(0.0, dz, 0.01))
    2.0
    """
    eps = V.positive("eps", eps)
    v = np.asarray(v, dtype=float)
    dm = abs(dz.mr - dz.ml) * eps / (2 * math.e)
    db = abs(dz.mr * dz.br - dz.ml * dz.bl)
    with np.errstate(over="ignore"):
        right = dm + db / (np.exp(2 * dz.br / eps) + 1)
        left = dm + db / (np.exp(-2 * dz.bl / eps) + 1)
    inner = max(dz.mr, dz.ml) * (dz.br - dz.bl)
    return np.where(v >= dz.br, right, np.where(v <= dz.bl, left, inner))


@dataclass(frozen=True)
class DeadZoneModel:
    """What the controller knows of the dead-zone: ``θ_d = A η + a`` (§3, [resolved]).

    ``η`` holds the unknown entries, ``A`` (4 × q) and ``a`` (4) are known. Build it with one of
    :meth:`all_unknown`, :meth:`known_slopes` or :meth:`symmetric`.

    Parameters
    ----------
    A : array, shape (4, q)
    a : array, shape (4,)
    names : tuple of str
        Names of the entries of ``η``.
    eta_min, eta_max : array, shape (q,), optional
        A box for the estimate of ``η``. When given, the estimate is smoothly projected into
        it (required when a slope is unknown: the inverse divides by it).
    """

    A: np.ndarray
    a: np.ndarray
    names: tuple[str, ...]
    eta_min: np.ndarray | None = None
    eta_max: np.ndarray | None = None
    kind: str = field(default="custom")

    def __post_init__(self) -> None:
        A = np.atleast_2d(np.asarray(self.A, dtype=float))
        if A.shape[0] != 4:
            raise ParameterError("A", f"A must have 4 rows (one per entry of θ_d), got shape "
                                      f"{A.shape}")
        a = V.vector("a", self.a, 4)
        if len(self.names) != A.shape[1]:
            raise ParameterError("names", f"names must have {A.shape[1]} entries, got "
                                          f"{len(self.names)}")
        object.__setattr__(self, "A", A)
        object.__setattr__(self, "a", a)
        if (self.eta_min is None) != (self.eta_max is None):
            raise ParameterError("eta_min", "eta_min and eta_max must be given together")
        if self.eta_min is not None:
            lo, hi = V.box("eta", self.eta_min, self.eta_max, A.shape[1])
            object.__setattr__(self, "eta_min", lo)
            object.__setattr__(self, "eta_max", hi)

    @property
    def q(self) -> int:
        """Number of unknown dead-zone entries."""
        return self.A.shape[1]

    @classmethod
    def all_unknown(cls, m_min: float, m_max: float, b_max: float) -> DeadZoneModel:
        """All four entries of ``θ_d`` unknown: ``A = I``, ``a = 0``.

        The slope estimates are projected into ``[m_min, m_max]`` (``m_min > 0``) and the
        products ``m b`` into ``[0, m_max b_max]`` and ``[-m_max b_max, 0]``.
        """
        m_min = V.positive("m_min", m_min)
        m_max = V.positive("m_max", m_max)
        b_max = V.nonnegative("b_max", b_max)
        if m_min > m_max:
            raise ParameterError("m_min", f"m_min = {m_min:g} exceeds m_max = {m_max:g}")
        return cls(
            np.eye(4),
            np.zeros(4),
            ("mr", "mr_br", "ml", "ml_bl"),
            np.array([m_min, 0.0, m_min, -m_max * b_max]),
            np.array([m_max, m_max * b_max, m_max, 0.0]),
            kind="all_unknown",
        )

    @classmethod
    def known_slopes(cls, mr: float, ml: float, br_max: float | None = None,
                     bl_min: float | None = None) -> DeadZoneModel:
        """Known slopes, unknown ``η = [m_r b_r, m_l b_l]`` (Example 2).

        With declared bounds of the dead band, ``b_r ∈ [0, br_max]`` and ``b_l ∈ [bl_min, 0]``,
        the estimates are projected into ``[0, m_r br_max]`` and ``[m_l bl_min, 0]``; without
        them they are not projected (the paper's law).

        Examples
        --------
        >>> DeadZoneModel.known_slopes(1.0, 2.0, br_max=10.0, bl_min=-5.0).eta_min.tolist()
        [0.0, -10.0]
        """
        mr, ml = V.positive("mr", mr), V.positive("ml", ml)
        A = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
        lo = hi = None
        if (br_max is None) != (bl_min is None):
            raise ParameterError("br_max", "br_max and bl_min must be given together")
        if br_max is not None:
            br_max, bl_min = V.nonnegative("br_max", br_max), V.nonpositive("bl_min", bl_min)
            lo, hi = np.array([0.0, ml * bl_min]), np.array([mr * br_max, 0.0])
        return cls(A, np.array([mr, 0.0, ml, 0.0]), ("mr_br", "ml_bl"), lo, hi,
                   kind="known_slopes")

    @classmethod
    def symmetric(cls, m: float, b_max: float | None = None) -> DeadZoneModel:
        """Known equal slopes ``m`` and a symmetric breakpoint ``η = b = b_r = -b_l`` (Example 1).

        With a declared bound ``b ∈ [0, b_max]`` the estimate is projected into that box.
        """
        m = V.positive("m", m)
        A = np.array([[0.0], [m], [0.0], [-m]])
        lo = hi = None
        if b_max is not None:
            lo, hi = np.zeros(1), np.array([V.nonnegative("b_max", b_max)])
        return cls(A, np.array([m, 0.0, m, 0.0]), ("b",), lo, hi, kind="symmetric")

    @functools.cached_property
    def _pinv(self) -> np.ndarray:
        return np.linalg.pinv(self.A)

    def theta_d(self, eta: Sequence[Expr]) -> list[Expr]:
        """``θ_d = A η + a`` as a 4-list (symbolic or numeric)."""
        return [
            sum(float(self.A[r, c]) * eta[c] for c in range(self.q) if self.A[r, c] != 0)
            + float(self.a[r])
            for r in range(4)
        ]

    def regressor(self, v: Expr, eps: float) -> list[Expr]:
        """``Aᵀ ω̂(v)``, the regressor of ``η`` (a q-list)."""
        w = omega_hat(v, eps)
        return [
            sum(float(self.A[r, c]) * w[r] for r in range(4) if self.A[r, c] != 0)
            for c in range(self.q)
        ]

    def eta_of(self, dz: DeadZone) -> np.ndarray:
        """The true ``η`` of a dead-zone, checked against the known entries ``a``.

        Raises ``ValueError`` when the dead-zone does not fit this model (a known slope that
        differs from the true one, or an asymmetric breakpoint for :meth:`symmetric`).
        """
        eta = self._pinv @ (dz.theta_d - self.a)  # least squares: A has full column rank
        mismatch = self.A @ eta + self.a - dz.theta_d
        if np.max(np.abs(mismatch)) > 1e-9 * max(1.0, np.max(np.abs(dz.theta_d))):
            raise ParameterError(
                "deadzone",
                f"the dead-zone {dz} does not fit the controller's dead-zone model "
                f"({self.kind}: known θ_d entries {self.a.tolist()}); "
                "check the known slopes or the symmetry of the breakpoints"
            )
        return eta
