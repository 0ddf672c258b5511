"""The plant's expressions and the reference built once, and evaluated at ``t = 0, x = x0``.

What can be decided when the file is read is refused then, naming the expression: a power that
cannot be finite over a run (``x1**10**10``, see :data:`~rabc.scenarios.expr.MAX_EXPONENT`),
and a value that is not finite where the run starts (``log(x1)`` with ``x1(0) = 0``,
``1/t``). What depends on the trajectory is reported when the run fails.
"""

from __future__ import annotations

import math

import casadi as ca

from .expr import ExpressionError

__all__ = ["check_initial_values"]


def check_initial_values(scenario) -> None:
    """Refuse the first expression of ``scenario`` that is not finite at ``t = 0, x = x0``."""
    env = {**dict(zip(scenario.states, scenario.x0, strict=True)), "t": 0.0, **scenario.constants}
    where = ", ".join(f"{s} = {v:g}" for s, v in zip(scenario.states, scenario.x0, strict=True))
    items = [(("plant", "theta", th.name, "phi", i), e)
             for th in scenario.theta for i, e in enumerate(th.phi)]
    items += [(("plant", "disturbance", i), e) for i, e in enumerate(scenario.disturbance)]
    for key in ("known", "coupling"):
        items += [(("plant", key, i), e) for i, e in enumerate(getattr(scenario, key) or ())]
    if scenario.reference_expr is not None:  # a set-point is finite by construction
        items.append((("reference", "expression"), scenario.reference_expr))
    symbolic = {**{s: ca.SX.sym(s) for s in scenario.states}, "t": ca.SX.sym("t"),
                **scenario.constants}
    for path, expr in items:
        try:
            expr(symbolic)
        except ExpressionError as exc:
            raise scenario.checker.where.expression_error(path, exc, expr.text) from None
        try:
            value = float(expr(env))
            why = "" if math.isfinite(value) else f"its value is {value}"
        except (ExpressionError, OverflowError, ZeroDivisionError, ValueError) as exc:
            why = getattr(exc, "reason", str(exc)).removeprefix("cannot evaluate: ")
        if why:
            raise scenario.checker.err(path, f"is not finite where the run starts (t = 0, "
                                             f"{where}): {why}")
