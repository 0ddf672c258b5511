"""Expressions of a strict-feedback plant, step by step: step i sees ``x1 … xi`` only.

The regressors ``φ_i`` (``[plant.theta.*] phi``), the known dynamics ``f_i``
(``[plant] known``) and the couplings ``g_i`` (``[plant] coupling``) are read here, so that a
later state is refused with the rule it breaks, not as an unknown name.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

from . import expr as _expr
from .locations import Checker, isnum, kind

__all__ = ["model_terms", "stepwise"]


def stepwise(C: Checker, e, path: tuple, i: int, states: Sequence[str], extra: tuple,
             what: str, *, last_sees_all: bool = True) -> _expr.Expression:
    """An expression of step ``i`` (0-based): it may use ``x1 … x_{i+1}`` (every state at the
    last step when ``last_sees_all``) and the names in ``extra``."""
    states, n = tuple(states), len(states)
    expr = C.expression(e, path, (*states, *extra), what)
    seen = states if (last_sees_all and i == n - 1) else states[:i + 1]
    later = [s for s in states if s in expr.names and s not in seen]
    if later:
        upto = (", ".join(seen[:1] + (("…",) if len(seen) > 2 else ()) + seen[-1:])
                if len(seen) > 1 else seen[0])
        raise C.err(path, f"{what} uses {later[0]}, a later state: in strict-feedback form "
                          f"step {i + 1} sees {upto} and t only"
                          + ("" if not last_sees_all else
                             f" (the last step, {n}, sees every state)"))
    return expr


def model_terms(C: Checker, pl: dict, key: str, symbol: str, what: str,
                states: Sequence[str], constants: Mapping[str, float]) -> tuple | None:
    """``[plant] known`` or ``coupling``: one expression per state in the states, ``t`` and the
    constants (``None`` when the key is absent)."""
    n = len(states)
    if key not in pl:
        return None
    raw = pl[key]
    if isnum(raw) or isinstance(raw, str):
        raw = [raw] if n == 1 else raw
    if not isinstance(raw, list) or len(raw) != n:
        got = f"{len(raw)} entries" if isinstance(raw, list) else kind(raw)
        many = what if what.endswith("s") else what + "s"
        raise C.err(("plant", key), f"must be an array of order = {n} expressions "
                                    f"({symbol}1 … {symbol}{n}, the {many}), got {got}")
    return tuple(stepwise(C, e, ("plant", key, i), i, states, ("t", *constants),
                          f"{what} {symbol}{i + 1}") for i, e in enumerate(raw))
