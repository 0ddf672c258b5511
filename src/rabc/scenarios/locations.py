"""Where a scenario's keys are, and the checks that refuse a value with ``file:line:col``.

Every refusal is a :class:`ScenarioError`: one line naming the file, the line and column of the
key, the key's dotted path, and what is allowed. :class:`Locator` turns a key path into a
location using the files a scenario was merged from; :class:`Checker` holds the value checks
bound to one scenario's locator.
"""

from __future__ import annotations

import difflib
import json
import keyword
import math
import re
import reprlib
from collections.abc import Sequence
from dataclasses import dataclass

from ..errors import ParameterError
from . import expr as _expr
from .positions import Positions

__all__ = [
    "NAME",
    "Checker",
    "Locator",
    "ScenarioError",
    "Source",
    "format_path",
    "get",
    "isnum",
    "kind",
    "one_line",
    "parse_path",
    "show",
]

NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")


class ScenarioError(ParameterError):
    """A scenario file was refused: one line, ``file:line:column: key: reason``.

    :attr:`name` is the dotted path of the key (``"controller.k[1]"``).
    """

    def __init__(self, message: str, path: str = "") -> None:
        super().__init__(path, message)

def format_path(path: Sequence) -> str:
    """``("plant", "phi", 1)`` -> ``"plant.phi[1]"``.

    >>> format_path(("campaign", "parameters", "plant.deadzone.br"))
    'campaign.parameters."plant.deadzone.br"'
    """
    out = ""
    for p in path:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            part = p if NAME.match(p) else json.dumps(p)
            out += ("." if out else "") + part
    return out


def parse_path(text: str) -> tuple:
    """``"controller.k[1]"`` -> ``("controller", "k", 1)``; a ``ParameterError`` when malformed.

    >>> parse_path("plant.theta.sigma.true")
    ('plant', 'theta', 'sigma', 'true')
    """
    if not isinstance(text, str) or not text:
        raise ParameterError("path", "a field path must be a non-empty string like "
                                     f"'plant.deadzone.br', got {text!r}")
    out: list = []
    for part in text.split("."):
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)", part)
        if not m:
            raise ParameterError("path", f"malformed field path {text!r}: each part is a "
                                         "name, optionally followed by [index], e.g. "
                                         "'controller.k[1]'")
        out.append(m.group(1))
        out += [int(k) for k in re.findall(r"\[(\d+)\]", m.group(2))]
    return tuple(out)


@dataclass(frozen=True)
class Source:
    """One file a scenario was read from: its name in messages, its text and positions."""

    name: str  # as shown in messages
    text: str
    positions: Positions


class Locator:
    """Turns a key path into ``file:line:col`` using the files a scenario was merged from."""

    def __init__(self, sources: Sequence[Source]) -> None:
        self.sources = list(sources)  # the top file first, then its bases

    def at(self, path: Sequence) -> str:
        path = tuple(path)
        for src in self.sources:
            pos = src.positions.value(path) or src.positions.key(path)
            if pos:
                return f"{src.name}:{pos[0]}:{pos[1]}"
        for k in range(len(path) - 1, 0, -1):  # the nearest enclosing key that exists
            for src in self.sources:
                pos = src.positions.key(path[:k]) or src.positions.value(path[:k])
                if pos:
                    return f"{src.name}:{pos[0]}:{pos[1]}"
        name = self.sources[0].name if self.sources else "<scenario>"
        return f"{name}:1:1"

    def error(self, path: Sequence, reason: str) -> ScenarioError:
        label = format_path(path)
        return ScenarioError(f"{self.at(path)}: {label + ': ' if label else ''}{one_line(reason)}",
                             label)

    def expression_error(self, path: Sequence, exc: _expr.ExpressionError,
                         text: str) -> ScenarioError:
        """Point at the character of the expression the parser refused, when it can."""
        path = tuple(path)
        for src in self.sources:
            idx = src.positions.value_index(path)
            if idx is None:
                continue
            start = _content_start(src.text, idx)
            if start is not None and src.text.startswith(text, start):
                lines = text.split("\n")
                off = sum(len(ln) + 1 for ln in lines[:exc.line - 1]) + exc.col - 1
                ln, col = src.positions.linecol(start + min(off, len(text)))
                return ScenarioError(f"{src.name}:{ln}:{col}: {format_path(path)}: "
                                     f"{one_line(exc.reason)}", format_path(path))
            ln, col = src.positions.linecol(idx)
            return ScenarioError(f"{src.name}:{ln}:{col}: {format_path(path)}: "
                                 f"{one_line(exc.reason)} (at {exc.line}:{exc.col} of the "
                                 "expression)", format_path(path))
        return self.error(path, exc.reason)


def _content_start(text: str, idx: int) -> int | None:
    """Index of the first character of the string literal's content at ``idx``."""
    for q in ('"""', "'''"):
        if text.startswith(q, idx):
            j = idx + 3
            if text.startswith("\r\n", j):
                return j + 2
            return j + 1 if text.startswith("\n", j) else j
    if text[idx:idx + 1] in ('"', "'"):
        return idx + 1
    return None


def one_line(text: str) -> str:
    return " ".join(str(text).split())


def kind(v: object) -> str:
    if isinstance(v, bool):
        return "a boolean"
    if isinstance(v, int):
        return "an integer"
    if isinstance(v, float):
        return "a number"
    if isinstance(v, str):
        return "a string"
    if isinstance(v, list):
        return "an array"
    if isinstance(v, dict):
        return "a table"
    return f"a {type(v).__name__}"


def isnum(v: object) -> bool:
    """A TOML number (a boolean is not one)."""
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class Checker:
    """Validation helpers bound to one scenario's locations."""

    def __init__(self, where: Locator) -> None:
        self.where = where

    def err(self, path, reason) -> ScenarioError:
        return self.where.error(path, reason)

    def table(self, data: dict, path: tuple, allowed: Sequence[str],
              required: Sequence[str] = ()) -> dict:
        value = get(data, path)
        if value is None:
            if required or not path:
                raise self.err(path[:-1], f"missing table [{format_path(path)}]")
            return {}
        if not isinstance(value, dict):
            raise self.err(path, f"must be a table, got {kind(value)}")
        self.keys(value, path, allowed)
        for k in required:
            if k not in value:
                raise self.err(path, f"missing key {k!r} in [{format_path(path)}]")
        return value

    def keys(self, table: dict, path: tuple, allowed: Sequence[str]) -> None:
        for k in table:
            if k not in allowed:
                best = difflib.get_close_matches(k, list(allowed), n=1, cutoff=0.5)
                hint = (f"did you mean {best[0]!r}?" if best
                        else f"valid keys: {', '.join(allowed)}")
                where = f"in [{format_path(path)}]" if path else "at the top level"
                raise self.err(path + (k,), f"unknown key {k!r} {where}; {hint}")

    def number(self, v, path, *, lo: float | None = None, lo_open: bool = False,
               hi: float | None = None, integer: bool = False) -> float:
        if integer:
            if not isinstance(v, int) or isinstance(v, bool):
                raise self.err(path, f"must be an integer, got {kind(v)} {show(v)}")
        elif not isnum(v):
            raise self.err(path, f"must be a number, got {kind(v)} {show(v)}")
        f = float(v) if not integer else int(v)
        if not math.isfinite(f):
            raise self.err(path, f"must be finite, got {v}")
        if lo is not None and (f <= lo if lo_open else f < lo):
            raise self.err(path, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and f > hi:
            raise self.err(path, f"must be <= {hi:g}, got {v:g}")
        return f

    def numbers(self, v, path, length: int | None = None, scalar_ok: bool = True, *,
                lo: float | None = None, lo_open: bool = False) -> list:
        if isnum(v) and scalar_ok:
            self.number(v, path, lo=lo, lo_open=lo_open)
            return [float(v)] * (length or 1)
        if not isinstance(v, list):
            raise self.err(path, f"must be {'a number or ' if scalar_ok else ''}an array of "
                                 f"numbers, got {kind(v)}")
        if length is not None and len(v) != length:
            raise self.err(path, f"must have {length} entries, got {len(v)}")
        return [self.number(x, path + (i,), lo=lo, lo_open=lo_open) for i, x in enumerate(v)]

    def boolean(self, v, path) -> bool:
        if not isinstance(v, bool):
            raise self.err(path, f"must be true or false, got {kind(v)} {show(v)}")
        return v

    def string(self, v, path, choices: Sequence[str] | None = None) -> str:
        if not isinstance(v, str):
            raise self.err(path, f"must be a string, got {kind(v)} {show(v)}")
        if choices is not None and v not in choices:
            best = difflib.get_close_matches(v, list(choices), n=1, cutoff=0.5)
            hint = f"; did you mean {best[0]!r}?" if best else ""
            raise self.err(path, f"must be one of {', '.join(map(repr, choices))}, got {v!r}"
                                 + hint)
        return v

    def name(self, v, path, what: str) -> str:
        self.string(v, path)
        if not NAME.match(v) or "__" in v:
            raise self.err(path, f"{what} {v!r} must be a plain name (letters, digits, '_'; "
                                 "no '__')")
        if v in _expr.FUNCTIONS or v in _expr.CONSTANTS or v == "t":
            raise self.err(path, f"{what} {v!r} clashes with a built-in name of expressions")
        if keyword.iskeyword(v):
            raise self.err(path, f"{what} {v!r} is a reserved word of expressions (as are "
                                 "lambda, if, and, or, not, in, is, None, True, False, …); "
                                 "choose another name")
        return v

    def expression(self, v, path, names: Sequence[str], what: str) -> _expr.Expression:
        if isnum(v):
            v = repr(float(v))
        if not isinstance(v, str):
            raise self.err(path, f"must be an expression (a string) or a number, got {kind(v)}")
        try:
            return _parse_cached(v, tuple(names), what)
        except _expr.ExpressionError as exc:
            raise self.where.expression_error(path, exc, v) from None


_SHORT = reprlib.Repr()  # (keyword arguments from Python 3.12 only)
_SHORT.maxlevel, _SHORT.maxdict, _SHORT.maxlist, _SHORT.maxstring = 3, 3, 3, 40


def show(v: object) -> str:
    """A value as shown in messages (cut at 40 characters, tables and arrays at 3 levels)."""
    s = _SHORT.repr(v) if isinstance(v, (dict, list)) else repr(v)
    return s if len(s) <= 40 else s[:39] + "…"


_PARSED: dict[tuple, _expr.Expression] = {}


def _parse_cached(text: str, names: tuple, what: str) -> _expr.Expression:
    key = (text, names, what)
    e = _PARSED.get(key)
    if e is None:
        e = _expr.parse(text, names, what=what)
        if len(_PARSED) > 4096:
            _PARSED.clear()
        _PARSED[key] = e
    return e


def get(data: dict, path: Sequence):
    """The value at a key path of nested TOML data, or ``None``."""
    cur = data
    for p in path:
        if isinstance(p, int):
            if not isinstance(cur, list) or p >= len(cur):
                return None
        elif not isinstance(cur, dict) or p not in cur:
            return None
        cur = cur[p]
    return cur
