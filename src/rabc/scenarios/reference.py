"""The ``[reference]`` table: an expression of ``t``, or a set-point profile.

::

    [reference]
    expression = "0.5 * sin(t)"            # y_d(t), or instead:
    steps = [[0, 0.0], [10, 0.52]]        # a set-point: [t, value] pairs
    rate = 0.02                           # |ẏ_d| <= rate (units of y per s)
    accel = 0.005                         # |ÿ_d| <= accel (units of y per s²)
    wrap = "pi"                           # an angle-like output (rad): the shortest way

A set-point is :meth:`rabc.model.reference.Reference.setpoint`, smooth to the order the
controller needs. ``wrap = "pi"`` (or a number, the half period: ``180`` for degrees) makes
each move take the shortest way round and shifts the reference by the multiple of the period
that brings ``y_d(0)`` nearest the initial output ``x0[0]``; ``z_1 = y - y_d`` is then the
wrapped error ``atan2(sin e, cos e)`` while ``|e|`` stays below the half period.
"""

from __future__ import annotations

import math

from ..model.reference import Reference
from .locations import isnum

__all__ = ["REFERENCE_KEYS", "build", "parse"]

REFERENCE_KEYS = ("expression", "steps", "rate", "accel", "wrap")


def parse(C, data: dict) -> dict:
    """The checked table: ``expression`` (an Expression or ``None``), ``steps``, ``rate``,
    ``accel`` and ``wrap`` (the half period or ``None``)."""
    path = ("reference",)
    ref = C.table(data, path, REFERENCE_KEYS, ())
    if "reference" not in data:
        raise C.err((), "missing table [reference]")
    has = [k for k in ("expression", "steps") if k in ref]
    if len(has) != 1:
        raise C.err(path, "needs either expression (y_d as an expression of t) or steps (a "
                          "set-point profile)" + (", not both" if has else ""))
    out: dict = {"expression": None, "steps": None, "rate": None, "accel": None, "wrap": None}
    if "expression" in ref:
        for k in ("rate", "accel"):
            if k in ref:
                raise C.err(path + (k,), "shapes a set-point (steps); an expression is used as "
                                         "written")
        out["expression"] = C.expression(ref["expression"], path + ("expression",), ("t",),
                                         "the reference")
    else:
        raw = ref["steps"]
        if not isinstance(raw, list) or not raw:
            raise C.err(path + ("steps",), "must be an array of [t, value] pairs, e.g. "
                                           "[[0, 0.0], [10, 0.52]]")
        out["steps"] = [C.numbers(s, path + ("steps", i), 2, scalar_ok=False)
                        for i, s in enumerate(raw)]
        if "rate" not in ref and "accel" not in ref:
            raise C.err(path, "a set-point (steps) needs rate or accel (or both): the limits "
                              "that shape each move")
        for k in ("rate", "accel"):
            if k in ref:
                out[k] = C.number(ref[k], path + (k,), lo=0, lo_open=True)
    if "wrap" in ref:
        w = ref["wrap"]
        if isinstance(w, str):
            C.string(w, path + ("wrap",), ("pi",))
            out["wrap"] = math.pi
        elif isnum(w):
            out["wrap"] = C.number(w, path + ("wrap",), lo=0, lo_open=True)
        else:
            raise C.err(path + ("wrap",), 'must be "pi" or a number (the half period, 180 for '
                                          "degrees)")
    return out


def build(sc) -> Reference:
    """The scenario's reference ``y_d(t)``."""
    r = sc.reference_spec
    try:
        if r["steps"] is not None:
            return Reference.setpoint(r["steps"], rate=r["rate"], accel=r["accel"],
                                      order=sc.order, wrap=r["wrap"], y0=sc.x0[0])
        e, shift = r["expression"], 0.0
        if r["wrap"] is not None:  # the multiple of the period nearest the initial output
            period = 2 * r["wrap"]
            shift = period * round((sc.x0[0] - float(e({"t": 0.0}))) / period)
        text = e.text if shift == 0 else f"{e.text} + {shift:g}"
        ref = Reference(lambda t: e({"t": t}) + shift, text=text)
        ref.wrap = r["wrap"]
        return ref
    except ValueError as exc:
        name = getattr(exc, "name", "")
        key = "expression" if r["steps"] is None else (
            name if name in ("rate", "accel", "wrap") else "steps")
        raise sc.error(("reference", key), str(exc)) from None
