"""Strict-feedback systems with an input dead-zone (1).

The description is split in two, so that the controller can never see the truth:

- :class:`StrictFeedbackSystem` is what the controller may use: the order, the regressors
  ``φ_i``, the prior box of ``θ`` and the structure of the dead-zone (:class:`DeadZoneModel`).
- :class:`Plant` adds the true values: ``θ``, the dead-zone, the disturbances ``d_i`` and the
  initial state. Only the closed-loop assembly reads it; a controller is synthesised from a
  :class:`StrictFeedbackSystem` alone and has no way to reach a :class:`Plant`.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import _validate as V
from .deadzone import DeadZone, DeadZoneModel

__all__ = ["StrictFeedbackSystem", "Plant"]

Regressors = Callable[[Sequence, object], Sequence[Sequence]]
Disturbances = Callable[..., Sequence]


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
        if isinstance(self.n, bool) or not isinstance(self.n, (int, np.integer)) or self.n < 1:
            raise ValueError(f"n (the order) must be an integer >= 1, got {self.n!r}")
        object.__setattr__(self, "n", int(self.n))
        if not callable(self.phi):
            raise ValueError("phi must be a callable phi(x, t) returning n rows of p entries")
        if not isinstance(self.deadzone, DeadZoneModel):
            raise ValueError("deadzone must be a DeadZoneModel (what the controller knows)")
        rows = self._phi_rows(ca.SX.sym("x", self.n), ca.SX.sym("t"))
        p = len(rows[0])
        object.__setattr__(self, "p", p)
        lo, hi = V.box("theta", self.theta_min, self.theta_max, p)
        object.__setattr__(self, "theta_min", lo)
        object.__setattr__(self, "theta_max", hi)
        names = self.state_names or tuple(f"x{i + 1}" for i in range(self.n))
        if len(names) != self.n:
            raise ValueError(f"state_names must have n = {self.n} entries, got {len(names)}")
        object.__setattr__(self, "state_names", tuple(names))
        tnames = self.theta_names or tuple(f"theta[{j}]" for j in range(p))
        if len(tnames) != p:
            raise ValueError(f"theta_names must have p = {p} entries, got {len(tnames)}")
        object.__setattr__(self, "theta_names", tuple(tnames))

    def _phi_rows(self, x, t) -> list[list]:
        """Evaluate ``phi`` and check its shape and the strict-feedback structure."""
        xs = [x[i] for i in range(self.n)]
        try:
            rows = self.phi(xs, t)
        except Exception as exc:
            raise ValueError(f"phi(x, t) could not be evaluated: {exc}") from None
        try:
            rows = [list(r) if isinstance(r, (list, tuple)) else _entries(r) for r in rows]
        except TypeError:
            raise ValueError("phi(x, t) must return n rows of p entries") from None
        if len(rows) != self.n:
            raise ValueError(f"phi must return n = {self.n} rows (one per step), got {len(rows)}")
        p = len(rows[0])
        if p < 1:
            raise ValueError("phi rows must have p >= 1 entries (one per unknown parameter)")
        for i, r in enumerate(rows):
            if len(r) != p:
                raise ValueError(
                    f"phi row {i + 1} has {len(r)} entries; every row must have p = {p}"
                )
        if isinstance(x, ca.SX):
            for i, r in enumerate(rows):
                later = [x[j] for j in range(i + 1, self.n)]
                if later and any(ca.depends_on(ca.SX(e), ca.vertcat(*later)) for e in r):
                    raise ValueError(
                        f"phi row {i + 1} depends on x{i + 2} or later; a strict-feedback "
                        f"regressor φ_{i + 1} may use x1 … x{i + 1} only"
                    )
        return rows

    def regressors(self, x, t) -> list[list]:
        """``[φ_1, …, φ_n]`` at symbolic or numeric ``x`` (a length-``n`` sequence) and ``t``."""
        return self._phi_rows(x, t)


def _entries(r) -> list:
    if isinstance(r, (ca.SX, ca.MX, ca.DM)):
        return [r[k] for k in range(r.numel())]
    if np.ndim(r) == 0:
        return [r]
    return list(r)


@dataclass(frozen=True)
class Plant:
    """A :class:`StrictFeedbackSystem` together with its true values (simulation only).

    Parameters
    ----------
    system : StrictFeedbackSystem
    theta : array_like, shape (p,)
        True ``θ``.
    deadzone : DeadZone
        True dead-zone; it must fit ``system.deadzone`` (the known entries must agree).
    x0 : array_like, shape (n,)
        Initial state.
    disturbance : callable, optional
        ``disturbance(x, t, c)`` (or ``disturbance(x, t)``) returns ``[d_1, …, d_n]``; ``c``
        maps each name in ``constants`` to a symbol, so that those values can change between
        runs of one built loop.
    constants : mapping of str to float, optional
        Named numeric values used by ``disturbance`` (amplitudes, frequencies, …).

    Examples
    --------
    >>> import casadi as ca
    >>> sys1 = StrictFeedbackSystem(1, lambda x, t: [[x[0]]], [0.0], [5.0],
    ...                             DeadZoneModel.symmetric(1.0))
    >>> plant = Plant(sys1, theta=[1.0], deadzone=DeadZone(1.0, 1.0, 1.0, -1.0), x0=[0.0],
    ...               disturbance=lambda x, t, c: [c["A"] * ca.sin(t)], constants={"A": 0.6})
    >>> plant.eta.round(12).tolist()
    [1.0]
    """

    system: StrictFeedbackSystem
    theta: Sequence[float] | np.ndarray
    deadzone: DeadZone
    x0: Sequence[float] | np.ndarray
    disturbance: Disturbances | None = None
    constants: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.system, StrictFeedbackSystem):
            raise ValueError("system must be a StrictFeedbackSystem")
        if not isinstance(self.deadzone, DeadZone):
            raise ValueError("deadzone must be a DeadZone (the true dead-zone)")
        object.__setattr__(self, "theta", V.vector("theta", self.theta, self.system.p))
        object.__setattr__(self, "x0", V.vector("x0", self.x0, self.system.n))
        consts = {}
        for k, v in dict(self.constants).items():
            if not isinstance(k, str) or not k.isidentifier():
                raise ValueError(f"constant names must be identifiers, got {k!r}")
            consts[k] = V.real(f"constants[{k!r}]", v)
        object.__setattr__(self, "constants", consts)
        self.system.deadzone.eta_of(self.deadzone)  # raises if the truth does not fit
        if self.disturbance is not None and not callable(self.disturbance):
            raise ValueError("disturbance must be a callable disturbance(x, t, c)")
        x = ca.SX.sym("x", self.system.n)
        d = self.disturbances([x[i] for i in range(self.system.n)], ca.SX.sym("t"),
                              {k: ca.SX.sym(k) for k in consts})
        if len(d) != self.system.n:
            raise ValueError(
                f"disturbance must return n = {self.system.n} entries, got {len(d)}"
            )

    @property
    def eta(self) -> np.ndarray:
        """The true unknown dead-zone entries ``η``."""
        return self.system.deadzone.eta_of(self.deadzone)

    def disturbances(self, x, t, c: Mapping[str, object]) -> list:
        """``[d_1, …, d_n]`` at ``x``, ``t``, with constants ``c`` (symbols or numbers)."""
        n = self.system.n
        if self.disturbance is None:
            return [0.0] * n
        nargs = len(inspect.signature(self.disturbance).parameters)
        try:
            d = self.disturbance(x, t, c) if nargs >= 3 else self.disturbance(x, t)
        except KeyError as exc:
            raise ValueError(
                f"disturbance uses the constant {exc.args[0]!r}, which is not in constants "
                f"(known: {sorted(c)})"
            ) from None
        except Exception as exc:
            raise ValueError(f"disturbance(x, t, c) could not be evaluated: {exc}") from None
        return _entries(d) if not isinstance(d, (list, tuple)) else list(d)
