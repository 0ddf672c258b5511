"""Scenario files: a plant, a reference, a controller and a simulation, in TOML, no Python.

A scenario is read by :mod:`tomllib`, checked key by key, and turned into the same objects a
Python user would build: :class:`~rabc.system.StrictFeedbackSystem`, :class:`~rabc.system.Plant`,
:class:`~rabc.reference.Reference`, a controller specification and one
:class:`~rabc.closedloop.ClosedLoop`. Expressions (regressors, disturbances, reference) go
through the safe parser :mod:`rabc.expr`. Every error is one line naming ``file:line:column``,
the key and what is allowed.

The format (see ``docs/tutorial-scenario.md``)::

    name = "example2"
    [plant]
    order = 2
    states = ["x1", "x2"]          # optional, default x1 ... xn
    x0 = [0.0, 0.0]                # optional, default zeros
    disturbance = ["0", "d_amp * sin(t)"]      # d_i: states, t and constants
    constants = { d_amp = 0.5 }    # inputs of the built loop: campaigns vary them
    [plant.theta.sigma]            # one table per unknown parameter, in order
    true = 3.0
    min = 0.0
    max = 10.0
    phi = ["0", "-x2"]             # its regressor entry in step 1 ... n
    [plant.deadzone]
    mr = 1.0
    ml = 1.0
    br = 5.0
    bl = -3.0
    model = "known_slopes"         # symmetric | known_slopes | all_unknown
    [reference]
    expression = "atan(sin(t)) * (1 - exp(-0.01*t^3))"
    [controller]
    type = "rabc"                  # any registered controller type
    k = [200.0, 20.0]              # ... the fields of its specification
    delta = { a3 = 5000.0, a1 = 1.0, a2 = 1.0 }
    [simulation]
    t_final = 80.0

Examples
--------
>>> sc = load("example2")
>>> sc.name, sc.order, sc.theta_names
('example2', 2, ('sigma',))
>>> res = sc.loop().simulate(2.0)
>>> res.success
True
"""

from __future__ import annotations

import copy
import dataclasses
import difflib
import functools
import hashlib
import json
import math
import multiprocessing.util
import os
import re
import shutil
import tempfile
import threading
import tomllib
import typing
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from . import expr as _expr
from ._tomlpos import Positions

__all__ = [
    "Scenario",
    "ScenarioError",
    "ScenarioRunner",
    "load",
    "loads",
    "packaged",
    "packaged_names",
    "parse_path",
    "format_path",
]

TOP_KEYS = ("name", "description", "base", "plant", "reference", "controller", "simulation",
            "campaign")
PLANT_KEYS = ("order", "states", "x0", "disturbance", "constants", "theta", "deadzone")
THETA_KEYS = ("true", "min", "max", "phi")
DEADZONE_KEYS = ("mr", "ml", "br", "bl", "model", "m_min", "m_max", "b_max")
DEADZONE_MODELS = ("symmetric", "known_slopes", "all_unknown")
SIMULATION_DEFAULTS = {"dt": 0.01, "rtol": 1e-8, "atol": 1e-10, "max_steps": 2_000_000,
                       "state_bound": 1e8, "chunks": 16}
SIMULATION_KEYS = ("t_final", *SIMULATION_DEFAULTS)
#: plant inputs of a built loop that a constant may not be named after
_RESERVED = {"t", "theta", "mr", "ml", "br", "bl"}
_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_FILE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}\Z")


def _safe_name(file: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(file).stem).lstrip(".")
    return stem[:100] or "scenario"


class ScenarioError(ValueError):
    """A scenario file was refused: one line, ``file:line:column: key: reason``."""


# -- paths ----------------------------------------------------------------------------------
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
            part = p if _NAME.match(p) else json.dumps(p)
            out += ("." if out else "") + part
    return out


def parse_path(text: str) -> tuple:
    """``"controller.k[1]"`` -> ``("controller", "k", 1)``; ``ValueError`` when malformed.

    >>> parse_path("plant.theta.sigma.true")
    ('plant', 'theta', 'sigma', 'true')
    """
    if not isinstance(text, str) or not text:
        raise ValueError(f"a field path must be a non-empty string like 'plant.deadzone.br', "
                         f"got {text!r}")
    out: list = []
    for part in text.split("."):
        m = re.fullmatch(r"([A-Za-z_][A-Za-z0-9_]*)((?:\[\d+\])*)", part)
        if not m:
            raise ValueError(f"malformed field path {text!r}: each part is a name, optionally "
                             "followed by [index], e.g. 'controller.k[1]'")
        out.append(m.group(1))
        out += [int(k) for k in re.findall(r"\[(\d+)\]", m.group(2))]
    return tuple(out)


# -- sources and locations ------------------------------------------------------------------
@dataclass(frozen=True)
class _Source:
    name: str  # as shown in messages
    text: str
    positions: Positions


class _Where:
    """Turns a key path into ``file:line:col`` using the files a scenario was merged from."""

    def __init__(self, sources: Sequence[_Source]) -> None:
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
        return ScenarioError(f"{self.at(path)}: {label + ': ' if label else ''}{_one_line(reason)}")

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
                                     f"{_one_line(exc.reason)}")
            ln, col = src.positions.linecol(idx)
            return ScenarioError(f"{src.name}:{ln}:{col}: {format_path(path)}: "
                                 f"{_one_line(exc.reason)} (at {exc.line}:{exc.col} of the "
                                 "expression)")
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


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


# -- loading ---------------------------------------------------------------------------------
def packaged_names() -> list[str]:
    """The scenario files shipped with rabc (without ``.toml``).

    >>> "example1" in packaged_names()
    True
    """
    folder = resources.files("rabc") / "scenarios"
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def packaged(name: str) -> Path:
    """The path of a shipped scenario file, e.g. ``packaged("example2")``."""
    stem = name[:-5] if name.endswith(".toml") else name
    p = resources.files("rabc") / "scenarios" / f"{stem}.toml"
    if not p.is_file():
        raise ValueError(f"no shipped scenario {name!r}; shipped: {', '.join(packaged_names())}")
    return Path(str(p))


def _resolve_file(spec: str | Path, relative_to: Path | None = None) -> Path:
    p = Path(spec)
    if relative_to is not None and not p.is_absolute():
        q = relative_to / p
        if q.is_file():
            return q
    if p.is_file():
        return p
    if p.suffix in ("", ".toml") and p.parent == Path("."):
        try:
            return packaged(p.name)
        except ValueError:
            pass
    raise ValueError(f"scenario file {str(spec)!r} not found (shipped scenarios: "
                     f"{', '.join(packaged_names())})")


def _read(path: Path, shown: str) -> tuple[dict, _Source]:
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ScenarioError(f"{shown}: cannot read: {exc.strerror}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{shown}: not UTF-8 text (byte {exc.start})") from None
    return _parse_toml(text, shown)


def _parse_toml(text: str, shown: str) -> tuple[dict, _Source]:
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        where = f"{shown}:{m.group(1)}:{m.group(2)}" if m else f"{shown}:1:1"
        msg = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", msg)
        raise ScenarioError(f"{where}: invalid TOML: {_one_line(msg)}") from None
    except RecursionError:
        raise ScenarioError(f"{shown}:1:1: invalid TOML: nested too deeply") from None
    return data, _Source(shown, text, Positions(text))


def _merge(base: dict, over: dict) -> dict:
    out = dict(base)
    for k, v in over.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def load(path: str | Path) -> Scenario:
    """Read a scenario file (or a shipped one by name: ``"example1"``, ``"example2"``, …)."""
    p = _resolve_file(path)
    shown = str(path) if Path(path).is_file() else p.name
    data, src = _read(p, shown)
    return _from_data(data, [src], p.parent)


def loads(text: str, name: str = "<scenario>", base_dir: str | Path | None = None) -> Scenario:
    """Read a scenario from TOML text; ``name`` is used in messages."""
    data, src = _parse_toml(text, name)
    return _from_data(data, [src], Path(base_dir) if base_dir else Path.cwd())


def _from_data(data: dict, sources: list[_Source], folder: Path) -> Scenario:
    seen = set()
    while "base" in data:  # `base = "other.toml"`: this file's keys override the other's
        where = _Where(sources)
        spec = data["base"]
        if not isinstance(spec, str):
            raise where.error(("base",), f"must be a file name (a string), got {_kind(spec)}")
        try:
            p = _resolve_file(spec, folder)
        except ValueError as exc:
            raise where.error(("base",), str(exc)) from None
        key = p.resolve()
        if key in seen or len(seen) > 8:
            raise where.error(("base",), f"{spec!r} includes itself")
        seen.add(key)
        bdata, bsrc = _read(p, p.name)
        data = {k: v for k, v in data.items() if k != "base"}
        data = _merge(bdata, data)
        sources = sources + [bsrc]
        folder = p.parent
    return Scenario(data, _Where(sources))


# -- value checks ----------------------------------------------------------------------------
def _kind(v: object) -> str:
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


def _isnum(v: object) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


class _Checker:
    """Validation helpers bound to one scenario's locations."""

    def __init__(self, where: _Where) -> None:
        self.where = where

    def err(self, path, reason) -> ScenarioError:
        return self.where.error(path, reason)

    def table(self, data: dict, path: tuple, allowed: Sequence[str],
              required: Sequence[str] = ()) -> dict:
        value = _get(data, path)
        if value is None:
            if required or not path:
                raise self.err(path[:-1], f"missing table [{format_path(path)}]")
            return {}
        if not isinstance(value, dict):
            raise self.err(path, f"must be a table, got {_kind(value)}")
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
                raise self.err(path, f"must be an integer, got {_kind(v)} {_show(v)}")
        elif not _isnum(v):
            raise self.err(path, f"must be a number, got {_kind(v)} {_show(v)}")
        f = float(v) if not integer else int(v)
        if not math.isfinite(f):
            raise self.err(path, f"must be finite, got {v}")
        if lo is not None and (f <= lo if lo_open else f < lo):
            raise self.err(path, f"must be {'>' if lo_open else '>='} {lo:g}, got {v:g}")
        if hi is not None and f > hi:
            raise self.err(path, f"must be <= {hi:g}, got {v:g}")
        return f

    def numbers(self, v, path, length: int | None = None, scalar_ok: bool = True) -> list:
        if _isnum(v) and scalar_ok:
            self.number(v, path)
            return [float(v)] * (length or 1)
        if not isinstance(v, list):
            raise self.err(path, f"must be {'a number or ' if scalar_ok else ''}an array of "
                                 f"numbers, got {_kind(v)}")
        if length is not None and len(v) != length:
            raise self.err(path, f"must have {length} entries, got {len(v)}")
        return [self.number(x, path + (i,)) for i, x in enumerate(v)]

    def string(self, v, path, choices: Sequence[str] | None = None) -> str:
        if not isinstance(v, str):
            raise self.err(path, f"must be a string, got {_kind(v)} {_show(v)}")
        if choices is not None and v not in choices:
            best = difflib.get_close_matches(v, list(choices), n=1, cutoff=0.5)
            hint = f"; did you mean {best[0]!r}?" if best else ""
            raise self.err(path, f"must be one of {', '.join(map(repr, choices))}, got {v!r}"
                                 + hint)
        return v

    def name(self, v, path, what: str) -> str:
        self.string(v, path)
        if not _NAME.match(v) or "__" in v:
            raise self.err(path, f"{what} {v!r} must be a plain name (letters, digits, '_'; "
                                 "no '__')")
        if v in _expr.FUNCTIONS or v in _expr.CONSTANTS or v == "t":
            raise self.err(path, f"{what} {v!r} clashes with a built-in name of expressions")
        return v

    def expression(self, v, path, names: Sequence[str], what: str) -> _expr.Expression:
        if _isnum(v):
            v = repr(float(v))
        if not isinstance(v, str):
            raise self.err(path, f"must be an expression (a string) or a number, got {_kind(v)}")
        try:
            return _parse_cached(v, tuple(names), what)
        except _expr.ExpressionError as exc:
            raise self.where.expression_error(path, exc, v) from None


def _show(v: object) -> str:
    s = repr(v)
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


def _get(data: dict, path: Sequence):
    cur = data
    for p in path:
        if isinstance(p, int):
            if not isinstance(cur, list) or p >= len(cur):
                return None
        elif not isinstance(cur, dict) or p not in cur:
            return None
        cur = cur[p]
    return cur


# -- the controller section ------------------------------------------------------------------
def _spec_class(factory):
    """The dataclass a controller factory returns (the factory itself when it is one)."""
    if isinstance(factory, type) and dataclasses.is_dataclass(factory):
        return factory
    try:
        ret = typing.get_type_hints(factory).get("return")
    except Exception:  # unresolvable annotations: no key checking beyond the factory's own
        return None
    return ret if isinstance(ret, type) and dataclasses.is_dataclass(ret) else None


def _accepts(hint) -> set[str]:
    """What TOML shapes a field annotation accepts: number, vector, bool, str, delta, deltas."""
    from .delta import Delta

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
def _spec_info(factory) -> tuple[dict, tuple | None, tuple]:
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


@dataclass(frozen=True)
class _Theta:
    name: str
    true: float
    min: float
    max: float
    phi: tuple[_expr.Expression, ...]


class Scenario:
    """A checked scenario: build its system, plant, reference, controller and loop.

    Use :func:`load` (a file or a shipped name) or :func:`loads` (TOML text). A scenario is
    immutable; :meth:`with_values` returns a copy with some numeric fields changed (checked
    again), which is how campaigns draw their runs.

    Attributes
    ----------
    name : str
    order : int
        ``n``.
    states : tuple of str
    theta_names : tuple of str
    controller_type : str
    t_final : float
    simulation : dict
        ``dt``, ``rtol``, ``atol``, ``max_steps``, ``state_bound``, ``chunks``.
    data : dict
        The merged TOML data (read only).
    """

    def __init__(self, data: dict, where: _Where, *, nominal: bool = True) -> None:
        self.data = data
        self._where = where
        self._check = _Checker(where)
        self._nominal = nominal
        self._parse()

    def __reduce__(self):  # pickled as its data and source texts (for worker processes)
        texts = [(s.name, s.text) for s in self._where.sources]
        return (_rebuild, (self.data, texts, self._nominal))

    # -- parsing ---------------------------------------------------------------------------
    def _parse(self) -> None:
        C, d = self._check, self.data
        C.keys(d, (), TOP_KEYS)
        self.name = C.string(d.get("name", _safe_name(self._where.sources[0].name)), ("name",))
        if not _FILE_NAME.match(self.name):
            raise C.err(("name",), f"must be 1 to 100 letters, digits, '-', '_' or '.', not "
                                   f"starting with '.' (it names the output folder), got "
                                   f"{_show(self.name)}")
        self.description = C.string(d.get("description", ""), ("description",))
        self._parse_plant()
        ref = C.table(d, ("reference",), ("expression",), ("expression",))
        self.reference_expr = C.expression(ref["expression"], ("reference", "expression"),
                                           ("t",), "the reference")
        self._parse_controller()
        sim = C.table(d, ("simulation",), SIMULATION_KEYS, ("t_final",))
        self.t_final = C.number(sim["t_final"], ("simulation", "t_final"), lo=0, lo_open=True)
        s = dict(SIMULATION_DEFAULTS)
        for k in ("dt", "rtol", "atol", "state_bound"):
            if k in sim:
                s[k] = C.number(sim[k], ("simulation", k), lo=0, lo_open=True)
        for k in ("max_steps", "chunks"):
            if k in sim:
                s[k] = C.number(sim[k], ("simulation", k), lo=1, integer=True)
        if s["dt"] > self.t_final:
            raise C.err(("simulation", "dt"), f"must be <= t_final = {self.t_final:g}, "
                                              f"got {s['dt']:g}")
        self.simulation = s
        camp = d.get("campaign")
        if camp is not None and not isinstance(camp, dict):
            raise C.err(("campaign",), f"must be a table, got {_kind(camp)}")
        self.campaign = camp

    def _parse_plant(self) -> None:
        C, d = self._check, self.data
        pl = C.table(d, ("plant",), PLANT_KEYS, ("order", "theta", "deadzone"))
        n = int(C.number(pl["order"], ("plant", "order"), lo=1, integer=True))
        if n > 12:
            raise C.err(("plant", "order"), f"must be <= 12, got {n}")
        self.order = n
        if "states" in pl:
            st = pl["states"]
            if not isinstance(st, list):
                raise C.err(("plant", "states"), f"must be an array of names, got {_kind(st)}")
            if len(st) != n:
                raise C.err(("plant", "states"), f"must have order = {n} names, got {len(st)}")
            states = [C.name(s, ("plant", "states", i), "state name") for i, s in enumerate(st)]
            dup = sorted({s for s in states if states.count(s) > 1})
            if dup:
                raise C.err(("plant", "states"), f"state name {dup[0]!r} appears twice")
        else:
            states = [f"x{i + 1}" for i in range(n)]
        self.states = tuple(states)
        self.x0 = (C.numbers(pl["x0"], ("plant", "x0"), n, scalar_ok=False) if "x0" in pl
                   else [0.0] * n)

        consts = pl.get("constants", {})
        if not isinstance(consts, dict):
            raise C.err(("plant", "constants"), f"must be a table of name = number, got "
                                                f"{_kind(consts)}")
        self.constants = {}
        for k, v in consts.items():
            path = ("plant", "constants", k)
            C.name(k, path, "constant")
            if k in self.states or k in _RESERVED:
                raise C.err(path, f"constant {k!r} clashes with a state or a plant input "
                                  f"({', '.join(sorted(_RESERVED))})")
            self.constants[k] = C.number(v, path)

        th = pl["theta"]
        if not isinstance(th, dict) or not th:
            raise C.err(("plant", "theta"), "must hold one table per unknown parameter, e.g. "
                                            "[plant.theta.a] with true, min, max and phi")
        thetas = []
        for nm, t in th.items():
            path = ("plant", "theta", nm)
            C.name(nm, path, "parameter name")
            if not isinstance(t, dict):
                raise C.err(path, f"must be a table with true, min, max and phi, got {_kind(t)}")
            C.keys(t, path, THETA_KEYS)
            for k in THETA_KEYS:
                if k not in t:
                    raise C.err(path, f"missing key {k!r} in [{format_path(path)}]")
            lo = C.number(t["min"], path + ("min",))
            hi = C.number(t["max"], path + ("max",))
            if lo > hi:
                raise C.err(path + ("min",), f"min = {lo:g} exceeds max = {hi:g}")
            true = C.number(t["true"], path + ("true",))
            phi = t["phi"]
            if _isnum(phi) or isinstance(phi, str):
                phi = [phi] if n == 1 else phi
            if not isinstance(phi, list) or len(phi) != n:
                got = f"{len(phi)} entries" if isinstance(phi, list) else _kind(phi)
                raise C.err(path + ("phi",), f"must be an array of order = {n} expressions "
                                             f"(its regressor entry in each step), got {got}")
            rows = []
            for i, e in enumerate(phi):
                # strict-feedback form: φ_i may use x_1 ... x_i and t only
                rows.append(C.expression(e, path + ("phi", i), (*states[:i + 1], "t"),
                                         f"regressor φ_{i + 1}"))
            thetas.append(_Theta(nm, true, lo, hi, tuple(rows)))
        self.theta = tuple(thetas)
        self.theta_names = tuple(t.name for t in thetas)

        dist = pl.get("disturbance", ["0"] * n)
        if not isinstance(dist, list) or len(dist) != n:
            got = f"{len(dist)} entries" if isinstance(dist, list) else _kind(dist)
            raise C.err(("plant", "disturbance"), f"must be an array of order = {n} "
                                                  f"expressions d_1 ... d_{n}, got {got}")
        names = (*states, "t", *self.constants)
        self.disturbance = tuple(C.expression(e, ("plant", "disturbance", i), names,
                                              f"disturbance d_{i + 1}")
                                 for i, e in enumerate(dist))
        self._parse_deadzone()

    def _parse_deadzone(self) -> None:
        C = self._check
        path = ("plant", "deadzone")
        dz = C.table(self.data, path, DEADZONE_KEYS, ("mr", "ml", "br", "bl", "model"))
        mr = C.number(dz["mr"], path + ("mr",), lo=0, lo_open=True)
        ml = C.number(dz["ml"], path + ("ml",), lo=0, lo_open=True)
        br = C.number(dz["br"], path + ("br",), lo=0)
        bl = C.number(dz["bl"], path + ("bl",), hi=0)
        model = C.string(dz["model"], path + ("model",), DEADZONE_MODELS)
        extra = [k for k in ("m_min", "m_max", "b_max") if k in dz]
        if model != "all_unknown" and extra:
            raise C.err(path + (extra[0],), f"{extra[0]} is used with model = 'all_unknown' "
                                             f"only (here model = {model!r})")
        self.deadzone = {"mr": mr, "ml": ml, "br": br, "bl": bl, "model": model}
        if model == "all_unknown":
            for k in ("m_min", "m_max", "b_max"):
                if k not in dz:
                    raise C.err(path, f"missing key {k!r}: model = 'all_unknown' needs m_min, "
                                      "m_max (the slope box) and b_max (the breakpoint bound)")
            self.deadzone["m_min"] = C.number(dz["m_min"], path + ("m_min",), lo=0,
                                              lo_open=True)
            self.deadzone["m_max"] = C.number(dz["m_max"], path + ("m_max",),
                                              lo=self.deadzone["m_min"])
            self.deadzone["b_max"] = C.number(dz["b_max"], path + ("b_max",), lo=0)
        # the controller's known entries come from the true values of the file
        if self._nominal and model == "symmetric" and (mr != ml or br != -bl):
            raise C.err(path + ("model",), "model = 'symmetric' needs mr = ml and "
                                           f"br = -bl (got mr = {mr:g}, ml = {ml:g}, "
                                           f"br = {br:g}, bl = {bl:g})")

    def _parse_controller(self) -> None:
        from .controllers import CONTROLLER_TYPES

        C, d = self._check, self.data
        path = ("controller",)
        ctl = d.get("controller")
        if ctl is None:
            raise C.err((), "missing table [controller]")
        if not isinstance(ctl, dict):
            raise C.err(path, f"must be a table, got {_kind(ctl)}")
        if "type" not in ctl:
            raise C.err(path, f"missing key 'type' in [controller] (one of "
                              f"{', '.join(CONTROLLER_TYPES)})")
        kind = C.string(ctl["type"], path + ("type",), tuple(CONTROLLER_TYPES))
        hints, valid, required = _spec_info(CONTROLLER_TYPES[kind])
        fields = {}
        if valid is not None:
            C.keys(ctl, path, ["type", *valid])
            for k in required:
                if k not in ctl:
                    raise C.err(path, f"missing key {k!r} in [controller] (required by "
                                      f"type {kind!r})")
        for k, v in ctl.items():
            if k == "type":
                continue
            fields[k] = self._field(v, path + (k,), _accepts(hints[k]) if k in hints else {"any"})
        self.controller_type = kind
        self.controller_fields = fields

    def _field(self, v, path, acc: set[str]):
        C = self._check
        anyok = "any" in acc
        if isinstance(v, bool):
            if "bool" in acc or anyok:
                return v
            raise C.err(path, f"must be {_expect(acc)}, got a boolean")
        if _isnum(v):
            if acc & {"number", "vector"} or anyok:
                return C.number(v, path)
            raise C.err(path, f"must be {_expect(acc)}, got {_kind(v)}")
        if isinstance(v, str):
            if "str" in acc or anyok:
                return v
            raise C.err(path, f"must be {_expect(acc)}, got a string {_show(v)}")
        if isinstance(v, dict):
            if acc & {"delta", "deltas"} or anyok:
                return self._delta(v, path)
            raise C.err(path, f"must be {_expect(acc)}, got a table")
        if isinstance(v, list):
            if v and all(isinstance(x, dict) for x in v) and ("deltas" in acc or anyok):
                return [self._delta(x, path + (i,)) for i, x in enumerate(v)]
            if "vector" in acc or anyok:
                return C.numbers(v, path, scalar_ok=False)
            raise C.err(path, f"must be {_expect(acc)}, got an array")
        raise C.err(path, f"must be {_expect(acc)}, got {_kind(v)}")

    def _delta(self, v: dict, path):
        from .delta import Delta

        C = self._check
        C.keys(v, path, ("a3", "a1", "a2"))
        vals = {k: C.number(v[k], path + (k,), lo=0, lo_open=True) for k in ("a3", "a1", "a2")
                if k in v}
        if "a3" not in vals:
            raise C.err(path, "missing key 'a3' of δ(t) = a3 / (a1 t² + a2)")
        return Delta(**vals)

    # -- building --------------------------------------------------------------------------
    def _build_error(self, exc: Exception, default: tuple) -> ScenarioError:
        """Place a ValueError raised while building at the key it names, if it names one."""
        msg = _one_line(str(exc))
        m = re.match(r"([A-Za-z_][A-Za-z0-9_]*)", msg)
        word = m.group(1) if m else ""
        if word in self.controller_fields:
            return self._where.error(("controller", word), msg)
        if word.startswith("delta") and "delta" in self.controller_fields:
            return self._where.error(("controller", "delta"), msg)
        if word in ("theta", "theta_min", "theta_max"):
            return self._where.error(("plant", "theta"), msg)
        return self._where.error(default, msg)

    def deadzone_model(self):
        """The controller's :class:`~rabc.deadzone.DeadZoneModel` (known entries from the file)."""
        from .deadzone import DeadZoneModel

        dz = self.deadzone
        if dz["model"] == "symmetric":
            return DeadZoneModel.symmetric(dz["mr"])
        if dz["model"] == "known_slopes":
            return DeadZoneModel.known_slopes(dz["mr"], dz["ml"])
        return DeadZoneModel.all_unknown(dz["m_min"], dz["m_max"], dz["b_max"])

    def system(self):
        """The known structure: a :class:`~rabc.system.StrictFeedbackSystem`."""
        from .system import StrictFeedbackSystem

        states, thetas = self.states, self.theta

        def phi(x, t):
            env = {s: x[i] for i, s in enumerate(states)}
            env["t"] = t
            return [[th.phi[i](env) for th in thetas] for i in range(len(states))]

        try:
            return StrictFeedbackSystem(
                n=self.order, phi=phi,
                theta_min=[t.min for t in thetas], theta_max=[t.max for t in thetas],
                deadzone=self.deadzone_model(), state_names=states,
                theta_names=self.theta_names)
        except _expr.ExpressionError as exc:
            raise self._where.error(("plant", "theta"), exc.reason) from None
        except ValueError as exc:
            raise self._build_error(exc, ("plant",)) from None

    def plant(self, system=None):
        """The true plant: a :class:`~rabc.system.Plant` (simulation only)."""
        from .deadzone import DeadZone
        from .system import Plant

        states, dist = self.states, self.disturbance

        def disturbance(x, t, c):
            env = {s: x[i] for i, s in enumerate(states)}
            env["t"] = t
            env.update(c)
            return [e(env) for e in dist]

        dz = self.deadzone
        try:
            return Plant(
                system=system or self.system(), theta=[t.true for t in self.theta],
                deadzone=DeadZone(dz["mr"], dz["ml"], dz["br"], dz["bl"]), x0=self.x0,
                disturbance=disturbance, constants=dict(self.constants))
        except _expr.ExpressionError as exc:
            raise self._where.error(("plant", "disturbance"), exc.reason) from None
        except ValueError as exc:
            raise self._build_error(exc, ("plant", "deadzone")) from None

    def reference(self):
        """The reference: a :class:`~rabc.reference.Reference`."""
        from .reference import Reference

        e = self.reference_expr
        try:
            return Reference(lambda t: e({"t": t}), text=e.text)
        except ValueError as exc:
            raise self._where.error(("reference", "expression"), str(exc)) from None

    def controller(self):
        """The controller specification (``controller_spec(type, **fields)``)."""
        from .controllers import controller_spec

        try:
            return controller_spec(self.controller_type, **self.controller_fields)
        except TypeError as exc:  # e.g. a field the type fixes itself
            raise self._where.error(("controller",), f"type {self.controller_type!r}: "
                                                     f"{exc}") from None
        except ValueError as exc:
            raise self._build_error(exc, ("controller",)) from None

    def law(self, system=None):
        """The synthesised :class:`~rabc.law.ControllerLaw` for this scenario's system."""
        try:
            return self.controller().synthesize(system or self.system())
        except ValueError as exc:
            raise self._build_error(exc, ("controller",)) from None

    def loop(self):
        """One :class:`~rabc.closedloop.ClosedLoop`: plant, controller and reference."""
        from .closedloop import ClosedLoop

        sys_ = self.system()
        law = self.law(sys_)
        try:
            return ClosedLoop(self.plant(sys_), law, self.reference())
        except ValueError as exc:
            if "clash" in str(exc):
                raise self._where.error(("plant", "constants"), str(exc)) from None
            raise self._build_error(exc, ("plant",)) from None

    def sim_options(self, **overrides) -> dict:
        """Keyword arguments of :meth:`ClosedLoop.simulate` from ``[simulation]``."""
        opts = {**self.simulation, "example": self.name}
        opts.update(overrides)
        return opts

    def simulate(self, loop=None, **overrides):
        """Build the loop (unless given) and run ``[simulation]``; returns a Result."""
        loop = loop or self.loop()
        return loop.simulate(self.t_final, **self.sim_options(**overrides))

    # -- numeric fields --------------------------------------------------------------------
    def numeric_fields(self) -> dict[str, float]:
        """Every numeric field a campaign may draw, by dotted path, with its value here.

        Fields of ``[simulation]`` and ``plant.order`` are not in it: they change the
        integrator or the structure.
        """
        out: dict[str, float] = {}

        def walk(v, path):
            if _isnum(v):
                out[format_path(path)] = float(v)
            elif isinstance(v, list):
                for i, x in enumerate(v):
                    walk(x, path + (i,))
            elif isinstance(v, dict):
                for k, x in v.items():
                    walk(x, path + (k,))

        for sec in ("plant", "controller"):
            walk(self.data.get(sec, {}), (sec,))
        out.pop("plant.order", None)
        return out

    def with_values(self, values: Mapping[str, float]) -> Scenario:
        """A copy with numeric fields set by dotted path (``"plant.deadzone.br"``), checked.

        Dead-zone entries the controller treats as known keep the values of this scenario in
        the controller's model: a drawn slope changes the plant only.
        """
        data = copy.deepcopy(self.data)
        fields = self.numeric_fields()
        for key, val in values.items():
            if key not in fields:
                raise ValueError(self._unknown_field(key, fields))
            path = parse_path(key)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.number)):
                raise ValueError(f"{key} must be set to a number, got {val!r}")
            _get(data, path[:-1])[path[-1]] = float(val)
        return Scenario(data, self._where, nominal=False)

    def _unknown_field(self, key: str, fields: Mapping[str, float]) -> str:
        try:
            path = parse_path(key)
        except ValueError as exc:
            return str(exc)
        if path[:1] == ("simulation",) or key == "plant.order":
            return (f"{key} cannot be drawn: it changes the integrator or the structure of "
                    "the loop; run separate campaigns instead")
        value = _get(self.data, path[:-1] + (path[-1],)) if not isinstance(path[-1], int) \
            else None
        if isinstance(path[-1], int) and _isnum(_get(self.data, path[:-1])):
            return (f"{format_path(path[:-1])} is a single number, not an array; draw it as "
                    f"{format_path(path[:-1])}")
        if isinstance(value, list):
            return f"{key} is an array; draw one entry, e.g. {key}[0]"
        best = difflib.get_close_matches(key, list(fields), n=1, cutoff=0.6)
        hint = f"; did you mean {best[0]!r}?" if best else ""
        return (f"{key} is not a numeric field set in the scenario (only fields the file sets "
                f"can be drawn){hint}")

    def fingerprint(self) -> str:
        """SHA-256 of the merged data (without ``name`` and ``description``): what makes
        results differ."""
        d = {k: v for k, v in self.data.items() if k not in ("name", "description")}
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()

    def where(self, path: Sequence) -> str:
        """``file:line:col`` of a key path."""
        return self._where.at(path)

    def error(self, path: Sequence, reason: str) -> ScenarioError:
        """A :class:`ScenarioError` located at ``path``."""
        return self._where.error(path, reason)

    def truth(self) -> dict[str, float]:
        """True values of the estimated signals, for plots (``theta_hat[j]``, ``eta[j]``)."""
        from .deadzone import DeadZone

        out = {f"theta_hat[{j}]": t.true for j, t in enumerate(self.theta)}
        dz = self.deadzone
        try:
            eta = self.deadzone_model().eta_of(DeadZone(dz["mr"], dz["ml"], dz["br"], dz["bl"]))
        except ValueError:
            return out
        out.update({f"eta[{j}]": float(v) for j, v in enumerate(eta)})
        out.update({f"eta_hat[{j}]": float(v) for j, v in enumerate(eta)})
        return out

    def __repr__(self) -> str:
        return (f"Scenario({self.name!r}: order {self.order}, θ = {list(self.theta_names)}, "
                f"controller {self.controller_type})")


def _rebuild(data: dict, texts: list, nominal: bool) -> Scenario:
    where = _Where([_Source(name, text, Positions(text)) for name, text in texts])
    return Scenario(data, where, nominal=nominal)


def _expect(acc: set[str]) -> str:
    words = {"number": "a number", "vector": "an array of numbers", "bool": "true or false",
             "str": "a string", "delta": "a table {a3, a1, a2}",
             "deltas": "an array of tables {a3, a1, a2}"}
    parts = [words[a] for a in ("number", "vector", "bool", "str", "delta", "deltas") if a in acc]
    return " or ".join(parts) if parts else "a value"


# -- one loop, many runs ---------------------------------------------------------------------
_TRUTH = re.compile(r"plant\.(x0\[\d+\]|theta\.[A-Za-z_][A-Za-z0-9_]*\.true|"
                    r"deadzone\.(mr|ml|br|bl)|constants\.[A-Za-z_][A-Za-z0-9_]*)\Z")


def is_truth_field(path: str) -> bool:
    """Whether a dotted path is a true plant value (the controller never sees it).

    >>> is_truth_field("plant.deadzone.br"), is_truth_field("controller.k[0]")
    (True, False)
    """
    return bool(_TRUTH.match(path))


_JIT_DIR: list[str] = []
_JIT_LOCK = threading.Lock()


def _jit_options() -> dict | None:
    """CasADi options that compile generated C with the system's compiler (``None``: none)."""
    cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
    if cc is None:
        return None
    if not _JIT_DIR:  # one private folder per process for the generated files
        d = tempfile.mkdtemp(prefix="rabc-jit-")
        # removed at exit, also in worker processes (which skip atexit but run these)
        multiprocessing.util.Finalize(None, shutil.rmtree, args=(d, True), exitpriority=0)
        _JIT_DIR.append(d)
    # the folder is removed at exit, so CasADi is told not to remove its files itself
    return {"jit": True, "compiler": "shell", "jit_name": "rabc_loop", "jit_cleanup": False,
            "jit_options": {"compiler": cc, "flags": ["-O2"], "directory": _JIT_DIR[0] + "/",
                            "cleanup": False, "verbose": False}}


class ScenarioRunner:
    """A scenario's closed loop, built once, run with other numeric values.

    Runs that change only true plant values (``plant.theta.*.true``, ``plant.deadzone.mr …``,
    ``plant.constants.*``, ``plant.x0``) are pure inputs of the built loop. Runs that change what
    the controller knows (its gains, rates, boxes, initial estimates, δ(t), the θ box) re-derive
    the controller's numeric inputs from its specification; the symbolic loop is never rebuilt.

    Parameters
    ----------
    scenario : Scenario
    dt : float, optional
        Output grid of every run (default ``[simulation] dt``).
    jit : bool
        Compile the integrator's functions to C when a C compiler is found (``self.jit`` says
        whether it was done).

    Examples
    --------
    >>> run = ScenarioRunner(load("example2"), dt=0.1)
    >>> r = run.run({"plant.deadzone.br": 4.0}, t_final=2.0)
    >>> r.success, r.params["br"]
    (True, [4.0])
    """

    def __init__(self, scenario: Scenario, *, dt: float | None = None,
                 jit: bool = False) -> None:
        self.scenario = scenario
        self.loop = scenario.loop()
        self.dt = scenario.simulation["dt"] if dt is None else float(dt)
        law = self.loop.law
        self._layout = (list(law.params.names), dict(law.params.sizes), law.n_states)
        self.jit = bool(jit) and self._compile()

    def _chunk_grids(self, t_final: float, dt: float) -> list[np.ndarray]:
        """The relative time grids of the chunks :func:`rabc.simulate.simulate` will use."""
        n_int = max(1, math.ceil(t_final / dt - 1e-9))
        per = max(1, math.ceil(n_int / self.scenario.simulation["chunks"]))
        step = t_final / n_int
        sizes = {min(per, n_int - k0) for k0 in range(0, n_int, per)}
        return [step * np.arange(m + 1) for m in sorted(sizes)]

    def _compile(self) -> bool:
        """Compile the loop's integrators to C (a C compiler is needed); ``False`` if it fails.

        The compiled code runs the same operations as CasADi's virtual machine, about a third
        faster for the paper's examples, whose results it reproduces bit for bit. Only runs
        with the scenario's horizon and this runner's grid use it.
        """
        opts = _jit_options()
        if opts is None:
            return False
        sim = self.scenario.simulation
        # Build the integrators of every chunk shape now: the compilation happens here.
        # CasADi writes an integrator's C source to the working folder, so the build runs in
        # the private folder (under a lock; the folder is restored right after).
        with _JIT_LOCK:
            try:
                here = os.getcwd()
                os.chdir(_JIT_DIR[0])
            except OSError:
                return False
            try:
                self.loop.integrator_options = opts
                for grid in self._chunk_grids(self.scenario.t_final, self.dt):
                    self.loop.integrator(grid, sim["rtol"], sim["atol"], sim["max_steps"])
            except RuntimeError:
                return False
            finally:
                self.loop.integrator_options = {}
                os.chdir(here)
        self._jit_opts = opts
        return True

    def inputs(self, values: Mapping[str, float] | None = None) -> dict:
        """``params``, ``x0`` and ``xi0`` of :meth:`ClosedLoop.simulate` for ``values``."""
        sc = self.scenario.with_values(values) if values else self.scenario
        dz = sc.deadzone
        params: dict[str, object] = {"theta": [t.true for t in sc.theta], "mr": dz["mr"],
                                     "ml": dz["ml"], "br": dz["br"], "bl": dz["bl"],
                                     **sc.constants}
        xi0 = None
        if values and not all(is_truth_field(k) for k in values):
            law = sc.law()
            layout = (list(law.params.names), dict(law.params.sizes), law.n_states)
            if layout != self._layout:
                raise ValueError("these values change the controller's structure (its "
                                 "parameters or states); they cannot share one built loop")
            params.update({k: v.tolist() for k, v in law.params.defaults.items()})
            xi0 = law.xi0
        return {"params": params, "x0": sc.x0, "xi0": xi0}

    def run(self, values: Mapping[str, float] | None = None, *, t_final: float | None = None,
            **overrides):
        """Simulate with ``values`` (dotted path -> number); returns a Result."""
        inp = self.inputs(values)
        opts = self.scenario.sim_options(dt=self.dt, **overrides)
        t_final = self.scenario.t_final if t_final is None else t_final
        compiled = self.jit and t_final == self.scenario.t_final and not (
            set(overrides) & {"dt", "rtol", "atol", "max_steps", "chunks"})
        # the compiled integrators where they were built, CasADi's virtual machine otherwise
        self.loop.integrator_options = self._jit_opts if compiled else {}
        return self.loop.simulate(t_final, **opts, **inp)
