"""The true plant: a strict-feedback system with its true values, and its own ODE (1).

:class:`Plant` holds what only a simulation may know: ``θ``, the dead-zone, the disturbances
``d_i`` and the initial state. Its numeric values form a :class:`~rabc.model.params.ParamLayout`
(:attr:`Plant.params`), so that a built loop takes them as inputs and one loop serves many
plants; :meth:`Plant.dynamics` is the plant's right-hand side driven by the command ``v``.
"""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import NamedTuple

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from .deadzone import DeadZone, evaluate
from .params import ParamLayout
from .system import StrictFeedbackSystem, entries

__all__ = ["Plant", "PlantDynamics"]

Disturbances = Callable[..., Sequence]


class PlantDynamics(NamedTuple):
    """The plant's right-hand side at one point, as symbols or numbers."""

    xdot: list
    """``ẋ_1 … ẋ_n`` of (1)."""
    u: object
    """The dead-zone output ``u = DZ(v)`` (2), the plant's real input."""
    d: list
    """The disturbances ``d_1 … d_n``."""


@dataclass(frozen=True)
class Plant:
    """A :class:`~rabc.model.system.StrictFeedbackSystem` with its true values (simulation only).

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
    >>> from rabc.model.deadzone import DeadZoneModel
    >>> sys1 = StrictFeedbackSystem(1, lambda x, t: [[x[0]]], [0.0], [5.0],
    ...                             DeadZoneModel.symmetric(1.0))
    >>> plant = Plant(sys1, theta=[1.0], deadzone=DeadZone(1.0, 1.0, 1.0, -1.0), x0=[0.0],
    ...               disturbance=lambda x, t, c: [c["A"] * ca.sin(t)], constants={"A": 0.6})
    >>> plant.params.names
    ['theta', 'mr', 'ml', 'br', 'bl', 'A']
    >>> f = plant.function()
    >>> float(f(0.0, [0.5], 3.0, plant.params.pack())[0])  # u = 3 - 1 = 2, θ x = 0.5
    2.5
    """

    system: StrictFeedbackSystem
    theta: Sequence[float] | np.ndarray
    deadzone: DeadZone
    x0: Sequence[float] | np.ndarray
    disturbance: Disturbances | None = None
    constants: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.system, StrictFeedbackSystem):
            raise InputTypeError("system must be a StrictFeedbackSystem")
        if not isinstance(self.deadzone, DeadZone):
            raise InputTypeError("deadzone must be a DeadZone (the true dead-zone)")
        object.__setattr__(self, "theta", V.vector("theta", self.theta, self.system.p))
        object.__setattr__(self, "x0", V.vector("x0", self.x0, self.system.n))
        consts = {}
        for k, v in dict(self.constants).items():
            if not isinstance(k, str) or not k.isidentifier():
                raise ParameterError("constants", f"constant names must be identifiers, got {k!r}")
            if k in _PLANT_VALUES:
                raise ParameterError("constants", f"constant {k!r} clashes with a true plant value "
                                                  f"({', '.join(_PLANT_VALUES)})")
            consts[k] = V.real(f"constants[{k!r}]", v)
        object.__setattr__(self, "constants", consts)
        self.system.deadzone.eta_of(self.deadzone)  # raises if the truth does not fit
        if self.disturbance is not None and not callable(self.disturbance):
            raise InputTypeError("disturbance must be a callable disturbance(x, t, c)")
        x = ca.SX.sym("x", self.system.n)
        d = self.disturbances([x[i] for i in range(self.system.n)], ca.SX.sym("t"),
                              {k: ca.SX.sym(k) for k in consts})
        if len(d) != self.system.n:
            raise ParameterError(
                "disturbance",
                f"disturbance must return n = {self.system.n} entries, got {len(d)}")

    @property
    def eta(self) -> np.ndarray:
        """The true unknown dead-zone entries ``η``."""
        return self.system.deadzone.eta_of(self.deadzone)

    @property
    def params(self) -> ParamLayout:
        """The true values as named inputs: ``theta``, ``mr``, ``ml``, ``br``, ``bl`` and the
        disturbance constants, with this plant's values as defaults."""
        lay = ParamLayout()
        lay.add("theta", self.theta)
        dz = self.deadzone
        lay.add("mr", dz.mr, "positive")
        lay.add("ml", dz.ml, "positive")
        lay.add("br", dz.br, "nonnegative")
        lay.add("bl", dz.bl, "nonpositive")
        for nm, val in self.constants.items():
            lay.add(nm, val)
        return lay

    def disturbances(self, x, t, c: Mapping[str, object]) -> list:
        """``[d_1, …, d_n]`` at ``x``, ``t``, with constants ``c`` (symbols or numbers)."""
        n = self.system.n
        if self.disturbance is None:
            return [0.0] * n
        nargs = len(inspect.signature(self.disturbance).parameters)
        try:
            d = self.disturbance(x, t, c) if nargs >= 3 else self.disturbance(x, t)
        except KeyError as exc:
            raise ParameterError(
                "disturbance",
                f"disturbance uses the constant {exc.args[0]!r}, which is not in constants "
                f"(known: {sorted(c)})") from None
        except Exception as exc:
            raise ParameterError("disturbance",
                                 f"disturbance(x, t, c) could not be evaluated: {exc}") from None
        return entries(d) if not isinstance(d, (list, tuple)) else list(d)

    def dynamics(self, t, x: Sequence, v, pp: Mapping[str, Sequence]) -> PlantDynamics:
        """The right-hand side of (1) driven by the command ``v`` through the dead-zone (2).

        Parameters
        ----------
        t : CasADi scalar or float
        x : sequence of n CasADi scalars or floats
        v : CasADi scalar or float
            The command; the plant receives ``u = DZ(v)``.
        pp : mapping
            The true values by name (``pp["theta"]`` a sequence of ``p``, ``pp["mr"][0]``, …),
            e.g. ``self.params.split(symbol)``.
        """
        sysk = self.system
        n, p = sysk.n, sysk.p
        u = evaluate(v, pp["mr"][0], pp["ml"][0], pp["br"][0], pp["bl"][0])  # (2)
        phi = sysk.regressors(list(x), t)
        theta = pp["theta"]
        d = self.disturbances(list(x), t, {nm: pp[nm][0] for nm in self.constants})
        xdot = []
        for i in range(n):  # (1)
            drive = x[i + 1] if i < n - 1 else u
            xdot.append(drive + sum(theta[m] * phi[i][m] for m in range(p)) + d[i])
        return PlantDynamics(xdot, u, d)

    def function(self) -> ca.Function:
        """``(t, x, v, pp) -> (xdot, u, d)`` as one CasADi Function (``pp`` from :attr:`params`)."""
        n = self.system.n
        lay = self.params
        t, x, v = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("v")
        P = ca.SX.sym("pp", lay.size)
        dyn = self.dynamics(t, [x[i] for i in range(n)], v, lay.split(P))
        return ca.Function("plant", [t, x, v, P],
                           [ca.vertcat(*dyn.xdot), ca.SX(dyn.u), ca.vertcat(*map(ca.SX, dyn.d))],
                           ["t", "x", "v", "pp"], ["xdot", "u", "d"])


#: names of the true values a disturbance constant may not take
_PLANT_VALUES = ("theta", "mr", "ml", "br", "bl", "t")
