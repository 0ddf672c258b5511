"""The reference ``y_d(t)`` and its derivatives, produced by algorithmic differentiation."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca
import numpy as np

from ..errors import InputTypeError, ParameterError

__all__ = ["Reference"]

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

    Examples
    --------
    >>> import casadi as ca
    >>> ref = Reference(lambda t: ca.atan(ca.sin(t)) * (1 - ca.exp(-0.01 * t**3)))
    >>> d = ref.derivatives(2)
    >>> d(0.0).shape
    (3, 1)
    """

    def __init__(self, expr: Callable[[ca.SX], ca.SX], text: str | None = None) -> None:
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
            bad = _nonsmooth_ops(out[-1], self._t)
            if bad:
                where = "y_d itself" if k == 1 else f"its derivative of order {k - 1}"
                raise ParameterError(
                    "reference",
                    f"reference {self.text!r} is not differentiable enough: a controller of "
                    f"order {order} needs {order} continuous derivatives of y_d, but "
                    f"{where} uses {', '.join(bad)}; use a smooth expression "
                    "(e.g. sqrt(x^2 + c) instead of abs(x))"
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
