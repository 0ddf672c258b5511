"""The known structure of a strict-feedback system with an input dead-zone (1).

The class, in the plant's own units::

    ẋ_i = f_i(x̄_i, t) + g_i(x̄_i, t) x_{i+1} + θᵀφ_i(x̄_i, t) + d_i,     i = 1 … n−1
    ẋ_n = f_n(x, t)   + g_n(x, t) u         + θᵀφ_n(x, t)   + d_n,     u = DZ(v)

with known dynamics ``f_i`` and couplings ``g_i`` (``g_n`` is the input gain). ``f = 0``,
``g = 1`` is the paper's class (1).

The description is split in two, so that the controller can never see the truth:

- :class:`StrictFeedbackSystem` (here) is what the controller may use: the order, the known
  dynamics ``f_i`` and couplings ``g_i`` (the nominal model), the regressors ``φ_i``, the prior
  box of ``θ`` and the structure of the dead-zone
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
Terms = Callable[[Sequence, object], Sequence]


@dataclass(frozen=True)
class StrictFeedbackSystem:
    """The known structure of ``ẋ_i = f_i + g_i x_{i+1} + θᵀφ_i + d_i`` (i < n) and
    ``ẋ_n = f_n + g_n u + θᵀφ_n + d_n``.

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
    f : callable, optional
        ``f(x, t)`` returns the known part ``[f_1, …, f_n]`` of each state's derivative;
        ``f_i`` may use ``x1 … xi`` (every state for ``f_n``). Default: all zero.
    g : callable, optional
        ``g(x, t)`` returns the couplings ``[g_1, …, g_n]``: ``g_i`` multiplies ``x_{i+1}``
        and may use ``x1 … xi``; ``g_n`` multiplies the actuator output ``u`` (the input
        gain). Each must keep one sign, away from zero, where the plant operates. Default:
        all one.
    region : sequence of (float, float), optional
        The operating region, a box ``(lo_i, hi_i)`` per state (``None`` for a state left
        free). The couplings are checked on points of it, and the gain condition (53) takes
        the largest ``|g_i|`` found there.

    Examples
    --------
    >>> import casadi as ca
    >>> sys1 = StrictFeedbackSystem(
    ...     n=1, phi=lambda x, t: [[(1 - ca.exp(-x[0])) / (1 + ca.exp(-x[0]))]],
    ...     theta_min=[0.0], theta_max=[5.0], deadzone=DeadZoneModel.symmetric(1.0))
    >>> sys1.n, sys1.p
    (1, 1)

    A motor whose current drives the acceleration through ``K_t/J = 5`` and whose voltage
    drives the current through ``1/L = 100``, written as it is:

    >>> motor = StrictFeedbackSystem(
    ...     n=3, phi=lambda x, t: [[0], [-ca.sin(x[0])], [0]],
    ...     theta_min=[0.0], theta_max=[100.0], deadzone=DeadZoneModel.known_slopes(1.0, 1.0),
    ...     f=lambda x, t: [0, -2 * x[1], -100 * x[2] - 5 * x[1]], g=lambda x, t: [1, 5, 100])
    >>> [float(gi) for gi in motor.couplings([0.0, 0.0, 0.0], 0.0)]
    [1.0, 5.0, 100.0]
    """

    n: int
    phi: Regressors
    theta_min: Sequence[float] | np.ndarray
    theta_max: Sequence[float] | np.ndarray
    deadzone: DeadZoneModel
    state_names: tuple[str, ...] | None = None
    theta_names: tuple[str, ...] | None = None
    f: Terms | None = None
    g: Terms | None = None
    region: Sequence[tuple[float, float] | None] | None = None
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
        for name in ("f", "g"):
            fn = getattr(self, name)
            if fn is not None and not callable(fn):
                raise TypeError(f"{name} must be a callable {name}(x, t) returning n entries")
        xs, ts = ca.SX.sym("x", self.n), ca.SX.sym("t")
        self._terms("f", xs, ts)
        self._terms("g", xs, ts)
        object.__setattr__(self, "region", self._region(self.region))
        bound = (self.check_couplings(self.sample_points()) if self.g is not None
                 else np.ones(self.n))
        object.__setattr__(self, "_coupling_bound", bound)

    # -- the nominal model -------------------------------------------------------------
    def _terms(self, name: str, x, t) -> list | None:
        """Evaluate ``f`` or ``g`` (``None`` when not given) and check length and structure."""
        fn = getattr(self, name)
        if fn is None:
            return None
        what = {"f": "f (the known dynamics)", "g": "g (the couplings)"}[name]
        try:
            out = fn([x[i] for i in range(self.n)], t)
            out = list(out) if isinstance(out, (list, tuple)) else entries(out)
        except ParameterError:
            raise
        except Exception as exc:
            raise ParameterError(name, f"{what}(x, t) could not be evaluated: {exc}") from None
        if len(out) != self.n:
            raise ParameterError(name, f"{what} must return n = {self.n} entries (one per "
                                       f"state), got {len(out)}")
        if isinstance(x, ca.SX):
            for i, e in enumerate(out[:-1]):
                later = [x[j] for j in range(i + 1, self.n)]
                if ca.depends_on(ca.SX(e), ca.vertcat(*later)):
                    sym = name + str(i + 1)
                    raise ParameterError(
                        name, f"{sym} depends on x{i + 2} or later; in strict-feedback form "
                        f"step {i + 1} sees x1 … x{i + 1} only (only {name}{self.n}, of the "
                        f"last step, may use every state)")
        return out

    def known(self, x, t) -> list | None:
        """``[f_1, …, f_n]`` at ``x``, ``t`` (``None`` when ``f`` was not given: all zero)."""
        return self._terms("f", x, t)

    def couplings(self, x, t) -> list:
        """``[g_1, …, g_n]`` at ``x``, ``t`` (all one when ``g`` was not given)."""
        out = self._terms("g", x, t)
        return [1.0] * self.n if out is None else out

    @property
    def coupling_bound(self) -> np.ndarray:
        """The largest ``|g_i|`` on the operating region's points (ones without ``g``); the
        gain condition (53) uses it."""
        return self._coupling_bound

    @property
    def nominal_form(self) -> bool:
        """``True`` for the paper's class: no ``f`` and no ``g`` given."""
        return self.f is None and self.g is None

    def _region(self, region) -> tuple | None:
        if region is None:
            return None
        try:
            rows = list(region)
        except TypeError:
            raise ParameterError("region", "region must be a sequence of n (lo, hi) pairs or "
                                           "None") from None
        if len(rows) != self.n:
            raise ParameterError("region", f"region must have n = {self.n} entries, got "
                                           f"{len(rows)}")
        out = []
        for i, r in enumerate(rows):
            if r is None:
                out.append(None)
                continue
            lo, hi = (V.real(f"region[{i}]", v) for v in r)
            if not lo <= hi:
                raise ParameterError("region", f"region[{i}] = ({lo:g}, {hi:g}) has lo > hi")
            out.append((lo, hi))
        return tuple(out)

    def sample_points(self, center: Sequence[float] | None = None, count: int = 64
                      ) -> np.ndarray:
        """Points of the operating region at which the couplings are checked, ``(m, n)``.

        ``center`` (e.g. the initial state), the box's corners along each axis and ``count``
        points drawn with a fixed seed; a state with no range stays at ``center``'s value
        (0 by default).
        """
        c = np.zeros(self.n) if center is None else np.asarray(center, dtype=float)
        pts = [c]
        box = [r for r in (self.region or [None] * self.n)]
        if any(b is not None for b in box):
            lo = np.array([b[0] if b else ci for b, ci in zip(box, c, strict=True)])
            hi = np.array([b[1] if b else ci for b, ci in zip(box, c, strict=True)])
            for i in range(self.n):
                for end in (lo, hi):
                    p = c.copy()
                    p[i] = end[i]
                    pts.append(p)
            pts.append(lo)
            pts.append(hi)
            pts.extend(np.random.default_rng(0).uniform(lo, hi, size=(count, self.n)))
        return np.unique(np.array(pts), axis=0)

    def check_couplings(self, points: np.ndarray, t: float = 0.0,
                        where: str = "on the operating region") -> np.ndarray:
        """Refuse a coupling that is zero or changes sign on ``points``; return the largest
        ``|g_i|`` found there (``(n,)``)."""
        vals = values_on(points, self.couplings, self.n, t)
        for i, row in enumerate(vals):
            bad = ~np.isfinite(row) | (np.abs(row) <= 1e-12 * max(1.0, np.nanmax(np.abs(row))))
            at = None
            if bad.any():
                at, how = int(np.flatnonzero(bad)[0]), f"is {row[np.flatnonzero(bad)[0]]:g}"
            elif (row > 0).any() and (row < 0).any():
                at, how = int(np.flatnonzero(np.sign(row) != np.sign(row[0]))[0]), \
                    "changes sign"
            if at is not None:
                x = ", ".join(f"{v:g}" for v in points[at])
                raise ParameterError(
                    "g", f"coupling g{i + 1} {how} at x = ({x}) {where}; each coupling must "
                    f"keep one sign, away from zero, where the plant operates")
        return np.max(np.abs(vals), axis=1)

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


def values_on(points, terms: Terms, n: int, t: float = 0.0) -> np.ndarray:
    """``terms(x, t)`` (``n`` entries, e.g. the couplings) at each row of ``points``
    (``(m, n)``), as an ``(n, m)`` array."""
    xs, ts = ca.SX.sym("x", n), ca.SX.sym("t")
    out = terms([xs[i] for i in range(n)], ts)
    F = ca.Function("terms", [xs, ts], [ca.vertcat(*map(ca.SX, out))])
    pts = np.atleast_2d(np.asarray(points, dtype=float))
    return np.asarray(F.map(len(pts))(pts.T, t))


def entries(r) -> list:
    """The scalar entries of a CasADi vector, a NumPy array or a number, as a list."""
    if isinstance(r, (ca.SX, ca.MX, ca.DM)):
        return [r[k] for k in range(r.numel())]
    if np.ndim(r) == 0:
        return [r]
    return list(r)
