"""The known structure of a strict-feedback system with an input dead-zone (1).

The description is split in two, so that the controller can never see the truth:

- :class:`StrictFeedbackSystem` (here) is what the controller may use: the order, the
  regressors ``φ_i``, the prior box of ``θ`` and the structure of the dead-zone
  (:class:`~rabc.model.deadzone.DeadZoneModel`).
- :class:`~rabc.model.plant.Plant` adds the true values: ``θ``, the dead-zone, the
  disturbances ``d_i`` and the initial state. A controller is synthesised from a
  :class:`StrictFeedbackSystem` alone and has no way to reach a :class:`~rabc.model.plant.Plant`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from .deadzone import DeadZoneModel

__all__ = ["StrictFeedbackSystem"]

Regressors = Callable[[Sequence, object], Sequence[Sequence]]


@dataclass(frozen=True)
class StrictFeedbackSystem:
    """The known structure of ``ẋ_i = x_{i+1} + θᵀφ_i(x̄_i, t) + d_i``, ``ẋ_n = u + θᵀφ_n + d_n``.

    Parameters
    ----------
    n : int
        Order, ``n >= 1``.
    phi : callable
        ``phi(x, t)`` returns ``n`` rows of ``p`` entries: row ``i`` is ``φ_i(x̄_i, t)``. ``x``
        is a list of ``n`` CasADi scalars; use CasADi functions (``casadi.sin``, …).
    theta_min, theta_max : array_like, shape (p,)
        The prior box of the unknown ``θ`` (Assumption 3).
    deadzone : DeadZoneModel
        The known structure of the dead-zone, ``θ_d = A η + a``.
    state_names, theta_names : sequence of str, optional
        Names used in results (default ``x1 … xn`` and ``theta[0] …``).

    Examples
    --------
    >>> import casadi as ca
    >>> sys1 = StrictFeedbackSystem(
    ...     n=1, phi=lambda x, t: [[(1 - ca.exp(-x[0])) / (1 + ca.exp(-x[0]))]],
    ...     theta_min=[0.0], theta_max=[5.0], deadzone=DeadZoneModel.symmetric(1.0))
    >>> sys1.n, sys1.p
    (1, 1)
    """

    n: int
    phi: Regressors
    theta_min: Sequence[float] | np.ndarray
    theta_max: Sequence[float] | np.ndarray
    deadzone: DeadZoneModel
    state_names: tuple[str, ...] | None = None
    theta_names: tuple[str, ...] | None = None
    p: int = field(init=False)

    def __post_init__(self) -> None:
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)):
            raise InputTypeError(f"n (the order) must be an integer >= 1, got {self.n!r}")
        if self.n < 1:
            raise ParameterError("n", f"n (the order) must be an integer >= 1, got {self.n!r}")
        object.__setattr__(self, "n", int(self.n))
        if not callable(self.phi):
            raise InputTypeError("phi must be a callable phi(x, t) returning n rows of p entries")
        if not isinstance(self.deadzone, DeadZoneModel):
            raise InputTypeError("deadzone must be a DeadZoneModel (what the controller knows)")
        rows = self._phi_rows(ca.SX.sym("x", self.n), ca.SX.sym("t"))
        p = len(rows[0])
        object.__setattr__(self, "p", p)
        lo, hi = V.box("theta", self.theta_min, self.theta_max, p)
        object.__setattr__(self, "theta_min", lo)
        object.__setattr__(self, "theta_max", hi)
        names = self.state_names or tuple(f"x{i + 1}" for i in range(self.n))
        if len(names) != self.n:
            raise ParameterError("state_names", f"state_names must have n = {self.n} entries, "
                                                f"got {len(names)}")
        object.__setattr__(self, "state_names", tuple(names))
        tnames = self.theta_names or tuple(f"theta[{j}]" for j in range(p))
        if len(tnames) != p:
            raise ParameterError("theta_names", f"theta_names must have p = {p} entries, got "
                                                f"{len(tnames)}")
        object.__setattr__(self, "theta_names", tuple(tnames))

    def _phi_rows(self, x, t) -> list[list]:
        """Evaluate ``phi`` and check its shape and the strict-feedback structure."""
        xs = [x[i] for i in range(self.n)]
        try:
            rows = self.phi(xs, t)
        except Exception as exc:
            raise ParameterError("phi", f"phi(x, t) could not be evaluated: {exc}") from None
        try:
            rows = [list(r) if isinstance(r, (list, tuple)) else entries(r) for r in rows]
        except TypeError:
            raise ParameterError("phi", "phi(x, t) must return n rows of p entries") from None
        if len(rows) != self.n:
            raise ParameterError("phi", f"phi must return n = {self.n} rows (one per step), got "
                                        f"{len(rows)}")
        p = len(rows[0])
        if p < 1:
            raise ParameterError("phi", "phi rows must have p >= 1 entries (one per unknown "
                                        "parameter)")
        for i, r in enumerate(rows):
            if len(r) != p:
                raise ParameterError(
                    "phi", f"phi row {i + 1} has {len(r)} entries; every row must have p = {p}"
                )
        if isinstance(x, ca.SX):
            for i, r in enumerate(rows):
                later = [x[j] for j in range(i + 1, self.n)]
                if later and any(ca.depends_on(ca.SX(e), ca.vertcat(*later)) for e in r):
                    raise ParameterError(
                        "phi", f"phi row {i + 1} depends on x{i + 2} or later; a strict-feedback "
                        f"regressor φ_{i + 1} may use x1 … x{i + 1} only"
                    )
        return rows

    def regressors(self, x, t) -> list[list]:
        """``[φ_1, …, φ_n]`` at symbolic or numeric ``x`` (a length-``n`` sequence) and ``t``."""
        return self._phi_rows(x, t)


def entries(r) -> list:
    """The scalar entries of a CasADi vector, a NumPy array or a number, as a list."""
    if isinstance(r, (ca.SX, ca.MX, ca.DM)):
        return [r[k] for k in range(r.numel())]
    if np.ndim(r) == 0:
        return [r]
    return list(r)
