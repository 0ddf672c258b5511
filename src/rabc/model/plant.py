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
from .system import StrictFeedbackSystem, entries, values_on
from .values import Expr

__all__ = ["Plant", "PlantDynamics"]

Disturbances = Callable[..., Sequence]


class PlantDynamics(NamedTuple):
    """The plant's right-hand side at one point, as symbols or numbers."""

    xdot: list
    """``ẋ_1 … ẋ_n`` of (1)."""
    u: object
    """The dead-zone output ``u = DZ(v)`` (2), the plant's real input."""
    d: list
    """``d_1 … d_n``: what the controller's nominal model does not explain of each ``ẋ_i``,
    the disturbance plus any mismatch of the true ``f_i``, ``g_i`` against the nominal ones."""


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
        Named numeric values used by ``disturbance``, ``f`` and ``g`` (amplitudes, masses,
        resistances, …); they are inputs of a built loop, so runs can change them.
    f, g : callable, optional
        The true known dynamics and couplings, ``f(x, t, c)`` and ``g(x, t, c)`` (or of
        ``(x, t)``), when they may differ from the nominal ``system.f``, ``system.g`` the
        controller is synthesised from (e.g. a resistance drawn in a campaign). Default: the
        nominal ones. The mismatch acts on the loop as a disturbance.
    phi : callable, optional
        The true regressors ``phi(x, t, c)`` (``n`` rows of ``p`` entries), when they may differ
        from the nominal ``system.phi`` (a regressor written with a constant that a campaign
        draws). Default: the nominal ones. The mismatch ``θᵀ(φ - φ_nominal)`` acts on the loop
        as a disturbance.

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
    f: Disturbances | None = None
    g: Disturbances | None = None
    phi: Disturbances | None = None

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
        c_sym = {k: ca.SX.sym(k) for k in consts}
        for name in ("f", "g", "phi"):
            fn = getattr(self, name)
            if fn is not None and not callable(fn):
                raise TypeError(f"{name} must be a callable {name}(x, t, c)")
            rows = self._true(name, x, ca.SX.sym("t"), c_sym)  # it evaluates, with n entries
            if name == "phi" and rows is not None and any(
                    len(r) != self.system.p for r in map(_row, rows)):
                raise ParameterError("phi", f"phi must return n = {self.system.n} rows of "
                                            f"p = {self.system.p} entries")
        if self.g is not None or self.system.g is not None:
            self._check_couplings(consts)

    def _check_couplings(self, consts: Mapping[str, float]) -> None:
        """From ``x0`` over the operating region the nominal couplings keep one sign, away
        from zero, and the true ones (with the plant's constants) have the same sign."""
        sysk = self.system
        pts = sysk.sample_points(self.x0)
        sysk.check_couplings(pts, where="on the operating region (the nominal model)")
        if self.g is None:
            return
        g_true = values_on(pts, lambda x, t: self._true("g", x, t, consts), sysk.n)
        g_nom = values_on(pts, sysk.couplings, sysk.n)
        bad = np.argwhere((np.sign(g_true) != np.sign(g_nom)) | ~np.isfinite(g_true))
        if bad.size:
            i, j = bad[0]
            raise ParameterError(
                "g", f"the true coupling g{i + 1} = {g_true[i, j]:g} at x = "
                f"({', '.join(f'{v:g}' for v in pts[j])}) has not the sign of the nominal one "
                f"({g_nom[i, j]:g}); the controller relies on that sign")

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

    def disturbances(self, x, t, c: Mapping[str, Expr]) -> list[Expr]:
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

    def _true(self, name: str, x, t, c: Mapping[str, object]) -> list | None:
        """The true ``f`` or ``g`` at ``x``, ``t`` with constants ``c`` (``None``: nominal)."""
        fn = getattr(self, name)
        if fn is None:
            return None
        n = self.system.n
        xs = [x[i] for i in range(n)]
        try:
            nargs = len(inspect.signature(fn).parameters)
            out = fn(xs, t, c) if nargs >= 3 else fn(xs, t)
            out = list(out) if isinstance(out, (list, tuple)) else entries(out)
        except KeyError as exc:
            raise ParameterError(name, f"{name} uses the constant {exc.args[0]!r}, which is not "
                                       f"in constants (known: {sorted(c)})") from None
        except Exception as exc:
            raise ParameterError(name, f"{name}(x, t, c) could not be evaluated: {exc}") from None
        if len(out) != n:
            raise ParameterError(name, f"{name} must return n = {n} entries, got {len(out)}")
        return out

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
        c = {nm: pp[nm][0] for nm in self.constants}
        phi_true = self._true("phi", x, t, c)
        phi_true = None if phi_true is None else [_row(r) for r in phi_true]
        d = self.disturbances(list(x), t, c)
        f_nom = sysk.known(list(x), t)
        g_nom = None if sysk.g is None else sysk.couplings(list(x), t)
        f_true, g_true = self._true("f", x, t, c), self._true("g", x, t, c)
        xdot, d_eff = [], []
        for i in range(n):  # (1), with the known dynamics and couplings
            drive = x[i + 1] if i < n - 1 else u
            fi = f_true[i] if f_true is not None else (f_nom[i] if f_nom is not None else None)
            gi = g_true[i] if g_true is not None else (g_nom[i] if g_nom is not None else None)
            rhs = drive if gi is None else gi * drive
            rhs = rhs if fi is None else fi + rhs
            phi_i = phi_true[i] if phi_true is not None else phi[i]
            xdot.append(rhs + sum(theta[m] * phi_i[m] for m in range(p)) + d[i])
            di = d[i]  # what the nominal model leaves unexplained
            if phi_true is not None:
                di = di + sum(theta[m] * (phi_i[m] - phi[i][m]) for m in range(p))
            if f_true is not None:
                di = di + (f_true[i] - (f_nom[i] if f_nom is not None else 0))
            if g_true is not None:
                di = di + (g_true[i] - (g_nom[i] if g_nom is not None else 1)) * drive
            d_eff.append(di)
        return PlantDynamics(xdot, u, d_eff)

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


def _row(r) -> list:
    """One regressor row as a list of its ``p`` entries."""
    return list(r) if isinstance(r, (list, tuple)) else entries(r)


#: names of the true values a disturbance constant may not take
_PLANT_VALUES = ("theta", "mr", "ml", "br", "bl", "t")
