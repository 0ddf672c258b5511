"""How a ``[controller]`` table maps onto a controller type's specification.

A controller type is a factory (usually a dataclass such as :class:`~rabc.design.rabc.RABC`);
the table's keys are the fields of the specification it returns, and each field's annotation
says which TOML shapes it accepts (a number, an array, a ``δ(t)`` table, …).
"""

from __future__ import annotations

import dataclasses
import functools
import typing
from collections.abc import Sequence

import numpy as np

from ..model.delta import Delta

__all__ = ["accepts", "expect", "spec_info"]


def _spec_class(factory):
    """The dataclass a controller factory returns (the factory itself when it is one)."""
    if isinstance(factory, type) and dataclasses.is_dataclass(factory):
        return factory
    try:
        ret = typing.get_type_hints(factory).get("return")
    except Exception:  # unresolvable annotations: no key checking beyond the factory's own
        return None
    return ret if isinstance(ret, type) and dataclasses.is_dataclass(ret) else None


def accepts(hint) -> set[str]:
    """What TOML shapes a field annotation accepts: number, vector, bool, str, delta, deltas."""
    out: set[str] = set()
    args = typing.get_args(hint) if typing.get_origin(hint) in (typing.Union, _UnionType) \
        else (hint,)
    for a in args:
        origin = typing.get_origin(a)
        if a is bool:
            out.add("bool")
        elif a in (int, float):
            out.add("number")
        elif a is str:
            out.add("str")
        elif a is Delta:
            out.add("delta")
        elif a is np.ndarray or a is list:
            out.add("vector")
        elif origin in (Sequence, list, tuple):
            inner = typing.get_args(a)
            if inner and inner[0] is Delta:
                out.add("deltas")
            else:
                out.add("vector")
        elif a is type(None):
            continue
        else:
            out.add("any")
    return out


_UnionType = type(int | str)


@functools.lru_cache(maxsize=64)
def spec_info(factory) -> tuple[dict, tuple | None, tuple]:
    """Field annotations, valid keys and required keys of a controller type's specification."""
    cls = _spec_class(factory)
    if cls is None:
        return {}, None, ()
    try:
        hints = typing.get_type_hints(cls)
    except Exception:
        hints = {}
    fields = [f for f in dataclasses.fields(cls) if f.init]
    required = tuple(f.name for f in fields if f.default is dataclasses.MISSING
                     and f.default_factory is dataclasses.MISSING)
    return hints, tuple(f.name for f in fields), required


def expect(acc: set[str]) -> str:
    words = {"number": "a number", "vector": "an array of numbers", "bool": "true or false",
             "str": "a string", "delta": "a table {a3, a1, a2}",
             "deltas": "an array of tables {a3, a1, a2}"}
    parts = [words[a] for a in ("number", "vector", "bool", "str", "delta", "deltas") if a in acc]
    return " or ".join(parts) if parts else "a value"

