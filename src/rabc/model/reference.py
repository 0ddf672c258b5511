"""The reference ``y_d(t)`` and its derivatives, produced by algorithmic differentiation.

A reference is an expression of ``t`` (:class:`Reference`), or a set-point profile of moves
limited in rate and acceleration (:meth:`Reference.setpoint`).

A set-point move from ``y_a`` to ``y_b`` starting at ``t_k`` is a ramp at the rate ``r`` with
smooth corners: its rate is ``r [S((t - t_k)/T_a) - S((t - t_k - T_c)/T_a)]``, with ``S`` the
smooth step of order ``m`` (the regularised incomplete beta function ``I_x(m+1, m+1)``, the
polynomial of degree ``2m + 1`` whose first ``m`` derivatives vanish at 0 and 1; Perlin's
"smootherstep" is ``m = 2``), ``T_c = |y_b - y_a|/r`` and ``T_a`` the time of each corner. This
is the trapezoidal-velocity profile of motion planning (Biagiotti and Melchiorri, *Trajectory
Planning for Automatic Machines and Robots*, Springer 2008, ch. 3) with its corners smoothed to
``C^m``, so ``y_d`` is ``C^{m+1}``. The peak rate is ``r`` (``T_c >= T_a``) and the peak
acceleration ``r max|S'|/T_a``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputTypeError, ParameterError

__all__ = ["Move", "Reference"]

# operations whose derivative is not the classical one (or does not exist) somewhere
_NONSMOOTH = {
    ca.OP_FABS: "abs",
    ca.OP_SIGN: "sign",
    ca.OP_FMIN: "min",
    ca.OP_FMAX: "max",
    ca.OP_FLOOR: "floor",
    ca.OP_CEIL: "ceil",
    ca.OP_FMOD: "fmod",
    ca.OP_REMAINDER: "remainder",
    ca.OP_COPYSIGN: "copysign",
    ca.OP_IF_ELSE_ZERO: "if_else",
    ca.OP_LT: "a comparison",
    ca.OP_LE: "a comparison",
    ca.OP_EQ: "a comparison",
    ca.OP_NE: "a comparison",
}


def _nonsmooth_ops(expr: ca.SX, t: ca.SX) -> list[str]:
    f = ca.Function("probe", [t], [expr])
    found = {_NONSMOOTH[f.instruction_id(k)] for k in range(f.n_instructions())
             if f.instruction_id(k) in _NONSMOOTH}
    return sorted(found)


class Reference:
    """A reference trajectory ``y_d(t)`` given as an expression in ``t``.

    Parameters
    ----------
    expr : callable
        ``expr(t)`` returns ``y_d`` built from CasADi operations on the symbol ``t``
        (``casadi.sin``, ``casadi.exp``, …; arithmetic operators work as usual).
    text : str, optional
        A human-readable form, used in reports.
    continuous : int, optional
        The order up to which ``expr`` is known to be continuously differentiable although it
        is written piecewise (``if_else``, comparisons), as :meth:`setpoint` builds it; the
        derivatives up to this order are then taken as written. Default 0: every operation
        is checked (:meth:`expressions`).

    Examples
    --------
    >>> import casadi as ca
    >>> ref = Reference(lambda t: ca.atan(ca.sin(t)) * (1 - ca.exp(-0.01 * t**3)))
    >>> d = ref.derivatives(2)
    >>> d(0.0).shape
    (3, 1)
    """

    def __init__(self, expr: Callable[[ca.SX], ca.SX], text: str | None = None, *,
                 continuous: int = 0) -> None:
        if not callable(expr):
            raise InputTypeError(f"reference must be a callable of t, got {expr!r}")
        t = ca.SX.sym("t")
        try:
            y = expr(t)
        except Exception as exc:  # user code: report in the user's terms
            raise ParameterError("reference", f"reference could not be built from its "
                                              f"expression: {exc}") from None
        y = ca.SX(y)
        if y.numel() != 1:
            raise ParameterError("reference", f"reference must be a scalar expression of t, got "
                                              f"shape {y.shape}")
        self._t = t
        self._y = y
        self.text = text or str(y)
        self.continuous = int(continuous)
        #: the moves of a set-point reference (:meth:`setpoint`; empty otherwise)
        self.moves: tuple[Move, ...] = ()
        #: the half period of an angle-like output (``math.pi``), or ``None``
        self.wrap: float | None = None
        self._cache: dict[int, ca.Function] = {}

    def expressions(self, order: int, t: ca.SX | None = None) -> list[ca.SX]:
        """``[y_d, y_d', …, y_d^(order)]`` as SX expressions of ``t``.

        Raises ``ValueError`` when ``y_d`` is not ``order`` times continuously differentiable
        as written: an ``abs``, ``min``, ``max``, comparison, … in ``y_d^(k)`` for ``k < order``.
        """
        if int(order) != order or order < 0:
            raise ParameterError("order", f"order must be a non-negative integer, got {order!r}")
        out = [self._y]
        for k in range(1, int(order) + 1):
            bad = _nonsmooth_ops(out[-1], self._t) if k > self.continuous else []
            if bad:
                where = "y_d itself" if k == 1 else f"its derivative of order {k - 1}"
                raise ParameterError(
                    "reference",
                    f"reference {self.text!r} is not differentiable enough: a controller of "
                    f"order {order} needs {order} continuous derivatives of y_d, but "
                    + (f"{where} uses {', '.join(bad)} (it is C^{self.continuous} as "
                       "built); give the set-point the controller's order"
                       if self.continuous else
                       f"{where} uses {', '.join(bad)}; use a smooth expression "
                       "(e.g. sqrt(x^2 + c) instead of abs(x))")
                )
            out.append(ca.jacobian(out[-1], self._t))
        if t is not None:
            out = [ca.substitute(e, self._t, t) for e in out]
        return out

    def derivatives(self, order: int) -> ca.Function:
        """A CasADi Function ``t -> [y_d, …, y_d^(order)]`` (a column of ``order + 1``)."""
        if order not in self._cache:
            self._cache[order] = ca.Function(
                "yd", [self._t], [ca.vertcat(*self.expressions(order))], ["t"], ["yd"]
            )
        return self._cache[order]

    def __call__(self, t) -> np.ndarray:
        """``y_d(t)`` on an array of times."""
        f = self.derivatives(0)
        tt = np.atleast_1d(np.asarray(t, dtype=float))
        return np.asarray(f.map(tt.size)(tt.reshape(1, -1))).ravel()

    def __repr__(self) -> str:
        return f"Reference({self.text!r})"

    @classmethod
    def setpoint(cls, steps: Sequence[Sequence[float]], *, rate: float | None = None,
                 accel: float | None = None, order: int = 3, wrap: float | None = None,
                 y0: float | None = None) -> Reference:
        """A set-point profile: moves between constant values, limited in rate and
        acceleration, ``C^{order+1}`` (a controller of order ``n`` differentiates it ``n``
        times).

        Parameters
        ----------
        steps : sequence of (t, value)
            A pair at ``t = 0`` sets the initial value (0 without one); each pair at ``t > 0``
            starts a move to ``value`` at ``t``. Times increase; a move must have ended when
            the next starts.
        rate, accel : float, optional
            Limits ``|ẏ_d| <= rate`` and ``|ÿ_d| <= accel`` (at least one). Each move runs at
            the highest rate both allow; with ``rate`` alone its corners take the whole move.
        order : int
            The controller's order ``n``: the smooth steps are of order ``m = n``, so ``y_d``
            has ``n + 1`` continuous derivatives.
        wrap : float, optional
            The half period of an angle-like output (``math.pi`` for radians): each move takes
            the shortest way round, and the whole profile is shifted by the multiple of
            ``2 wrap`` that brings ``y_d(0)`` nearest ``y0``, so that ``z_1 = y - y_d`` starts
            as the wrapped difference ``atan2(sin e, cos e)``.
        y0 : float, optional
            The initial output, for ``wrap``.

        Examples
        --------
        >>> ref = Reference.setpoint([[0, 0.0], [10, 0.52]], rate=0.02, accel=0.01, order=2)
        >>> m = ref.moves[0]
        >>> round(m.start, 3), round(m.end, 3), m.peak_rate
        (10.0, 39.75, 0.02)
        >>> float(ref(5.0)[0]), round(float(ref(60.0)[0]), 12)
        (0.0, 0.52)
        """
        if rate is None and accel is None:
            raise ParameterError("reference", "a set-point needs rate or accel (or both): the "
                                              "limits that shape each move")
        for nm, v in (("rate", rate), ("accel", accel), ("wrap", wrap)):
            if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))
                                  or not math.isfinite(v) or v <= 0):
                raise ParameterError(nm, f"{nm} must be a finite number > 0, got {v!r}")
        if int(order) != order or order < 1:
            raise ParameterError("order", f"order must be an integer >= 1, got {order!r}")
        try:
            pts = [(float(t), float(v)) for t, v in steps]
        except (TypeError, ValueError):
            raise ParameterError("steps", f"steps must be [t, value] pairs of numbers, got "
                                          f"{steps!r}") from None
        if not pts:
            raise ParameterError("steps", "a set-point needs at least one [t, value] pair")
        if any(not (math.isfinite(t) and math.isfinite(v)) for t, v in pts):
            raise ParameterError("steps", "every [t, value] pair must be finite numbers")
        if pts[0][0] < 0 or any(b[0] <= a[0] for a, b in itertools.pairwise(pts)):
            raise ParameterError("steps", "the times must be >= 0 and increase from pair to "
                                          "pair")
        m = int(order)
        shape = _SmoothStep(m)
        y = pts[0][1] if pts[0][0] == 0 else 0.0
        if wrap is not None and y0 is not None:
            y += 2 * wrap * round((float(y0) - y) / (2 * wrap))
        start_value, moves = y, []
        for t_k, v in (pts[1:] if pts[0][0] == 0 else pts):
            d = v - y
            if wrap is not None:  # the shortest way round, in (-wrap, wrap]
                d -= 2 * wrap * math.ceil((d - wrap) / (2 * wrap))
            if d == 0:
                continue
            if moves and t_k < moves[-1].end - 1e-9 * max(1.0, t_k):
                raise ParameterError(
                    "steps", f"the move at t = {t_k:g} s starts before the previous one ends "
                             f"(at t = {moves[-1].end:.6g} s with these limits): space the "
                             "steps out or raise rate or accel")
            moves.append(shape.move(t_k, y, y + d, rate, accel))
            y += d

        def expr(t):
            out = start_value + 0 * t
            for mv in moves:
                out = out + mv.sign * mv.peak_rate * mv.T_a * (
                    shape.ramp((t - mv.start) / mv.T_a)
                    - shape.ramp((t - mv.start - mv.T_c) / mv.T_a))
            return out

        lim = ", ".join(f"{k} <= {v:g}" for k, v in (("rate", rate), ("accel", accel))
                        if v is not None)
        wrapped = ", wrapped" if wrap is not None else ""
        text = (f"set-point {start_value:g}"
                + "".join(f", to {mv.to:g} from t = {mv.start:g} s to {mv.end:.4g} s"
                          for mv in moves) + f" ({lim}{wrapped})")
        ref = cls(expr, text=text, continuous=m + 1)
        ref.moves = tuple(moves)
        ref.wrap = None if wrap is None else float(wrap)
        return ref


@dataclass(frozen=True)
class Move:
    """One move of a set-point: from ``frm`` to ``to`` from ``start`` on; a ramp of ``T_c`` s at
    ``peak_rate`` with corners of ``T_a`` s and acceleration up to ``peak_accel``, ending at
    ``end = start + T_c + T_a``."""

    start: float
    frm: float
    to: float
    peak_rate: float
    T_c: float
    T_a: float
    peak_accel: float

    @property
    def sign(self) -> float:
        return 1.0 if self.to >= self.frm else -1.0

    @property
    def end(self) -> float:
        return self.start + self.T_c + self.T_a


class _SmoothStep:
    """``S(x) = I_x(m+1, m+1)`` on ``[0, 1]`` (0 before, 1 after) and its integral
    ``Q(x) = ∫_0^x S`` (``x - 1/2`` after 1), as polynomials in ``u = x - 1/2`` (well
    conditioned on the interval)."""

    def __init__(self, m: int) -> None:
        P = np.polynomial.Polynomial
        bump = P([0.25, 0.0, -1.0]) ** m            # (x(1-x))^m = (1/4 - u²)^m
        bump = bump / bump.integ(lbnd=-0.5)(0.5)    # S' = x^m (1-x)^m / B(m+1, m+1)
        self.Q = bump.integ(lbnd=-0.5).integ(lbnd=-0.5)
        self.max_dS = float(bump(0.0))              # max S', at x = 1/2

    def ramp(self, x):
        """``Q(x)``: 0 for ``x <= 0``, ``x - 1/2`` for ``x >= 1`` (a CasADi expression)."""
        c = self.Q.coef
        u = x - 0.5
        inner = c[-1]
        for a in c[-2::-1]:  # Horner
            inner = inner * u + a
        return ca.if_else(x <= 0, 0, ca.if_else(x >= 1, x - 0.5, inner))

    def move(self, start, frm, to, rate, accel) -> Move:
        """The move from ``frm`` to ``to`` at ``start`` within the limits: the rate ``r``
        reaches its limit when the distance allows (``T_c >= T_a``), the corners take
        ``T_a = r max S'/accel``."""
        dist = abs(to - frm)
        if accel is None:  # rate only: the corners take the whole move
            r = rate
            T_c = T_a = dist / r
        else:
            r = math.sqrt(dist * accel / self.max_dS)  # the most T_c >= T_a allows
            if rate is not None:
                r = min(rate, r)
            T_c, T_a = dist / r, r * self.max_dS / accel
        return Move(start, frm, to, r, T_c, T_a, r * self.max_dS / T_a)
