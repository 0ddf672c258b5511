"""Reading scenario files: the shipped ones by name, ``base`` files merged, TOML parsed.

The shipped scenarios (Examples 1 and 2 of the paper, a campaign, a tuning study) are package
data in this folder; :func:`load` finds them by name (``"example2"``) as well as by path.
"""

from __future__ import annotations

import errno
import os
import re
import stat
import tomllib
from importlib import resources
from pathlib import Path

from ..errors import ParameterError
from .locations import Locator, ScenarioError, Source, kind, one_line
from .positions import Positions
from .schema import Scenario

__all__ = ["MAX_BYTES", "load", "loads", "packaged", "packaged_names", "relocated_base"]

#: The largest scenario file read (256 KiB: scenarios are a few kilobytes; the limit keeps a
#: wrong or hostile file from costing time and memory before it is refused).
MAX_BYTES = 256 << 10
#: Deepest nesting of tables and arrays a scenario file may use.
MAX_NESTING = 32
#: Most ``base`` files a scenario's chain may read (the file itself not counted).
MAX_BASES = 9


def _too_large(shown: str, size: int) -> ScenarioError:
    return ScenarioError(f"{shown}: the file is {size:,} bytes; a scenario file may have at "
                         f"most {MAX_BYTES:,} bytes")


def packaged_names() -> list[str]:
    """The scenario files shipped with rabc (without ``.toml``).

    >>> "example1" in packaged_names()
    True
    """
    folder = resources.files("rabc.scenarios")
    return sorted(p.name[:-5] for p in folder.iterdir() if p.name.endswith(".toml"))


def packaged(name: str) -> Path:
    """The path of a shipped scenario file, e.g. ``packaged("example2")``."""
    stem = name[:-5] if name.endswith(".toml") else name
    p = resources.files("rabc.scenarios") / f"{stem}.toml"
    if not p.is_file():
        raise ParameterError("scenario", f"no shipped scenario {name!r}; shipped: "
                                         f"{', '.join(packaged_names())}")
    return Path(str(p))


def _resolve_file(spec: str | Path, relative_to: Path | None = None) -> Path:
    p = Path(spec)
    if relative_to is not None and not p.is_absolute():
        q = relative_to / p
        if q.is_file():
            return q
    if p.is_file():
        return p
    what = _not_a_file(p) or (_not_a_file(relative_to / p) if relative_to is not None
                              and not p.is_absolute() else None)
    if what is not None:
        raise ParameterError("scenario", f"scenario file {str(spec)!r} is {what}, not a "
                                         "regular file")
    if p.suffix in ("", ".toml") and p.parent == Path("."):
        try:
            return packaged(p.name)
        except ValueError:
            pass
    raise ParameterError("scenario", f"scenario file {str(spec)!r} not found (shipped "
                                     f"scenarios: {', '.join(packaged_names())})")


def _not_a_file(p: Path) -> str | None:
    """What ``p`` is when it exists and is not a regular file (``None`` otherwise)."""
    try:
        mode = p.stat().st_mode
    except OSError as exc:
        if exc.errno == errno.ELOOP:
            return "a loop of symbolic links"
        if exc.errno in (errno.EACCES, errno.ENOTDIR, errno.ENAMETOOLONG):
            return {errno.EACCES: "not accessible (permission denied)",
                    errno.ENOTDIR: "under something that is not a folder",
                    errno.ENAMETOOLONG: "a name too long for the system"}[exc.errno]
        return None
    for test, what in ((stat.S_ISDIR, "a directory"), (stat.S_ISCHR, "a device"),
                       (stat.S_ISBLK, "a device"), (stat.S_ISFIFO, "a FIFO (named pipe)"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return what
    return None if stat.S_ISREG(mode) else "not a regular file"


def relocated_base(source: str | Path, spec: str, to: str | Path) -> str:
    """The ``base = ...`` of a copy, in folder ``to``, of the scenario file ``source`` whose
    ``base`` is ``spec``: ``spec`` itself where it names the same file from anywhere (a shipped
    name, an absolute path), otherwise the path of that file relative to ``to``.

    >>> relocated_base("tune-example2", "campaign-example2.toml", "rabc-out")
    'campaign-example2.toml'
    """
    target = _resolve_file(spec, _resolve_file(source).parent).resolve()
    p = Path(spec)
    if p.is_absolute() or (Path(to) / p).resolve() == target:
        return spec
    try:
        if packaged(spec).resolve() == target:
            return spec
    except ValueError:
        pass
    return Path(os.path.relpath(target, Path(to).resolve())).as_posix()


def _read(path: Path, shown: str) -> tuple[dict, Source]:
    try:
        size = path.stat().st_size
        if size > MAX_BYTES:
            raise _too_large(shown, size)
        with open(path, "rb") as fh:
            raw = fh.read(MAX_BYTES + 1)  # a file that grows, or reports no size
    except OSError as exc:
        raise ScenarioError(f"{shown}: cannot read: {exc.strerror}") from None
    if len(raw) > MAX_BYTES:
        raise _too_large(shown, len(raw))
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{shown}: not UTF-8 text (byte {exc.start})") from None
    return _parse_toml(text, shown)


def _parse_toml(text: str, shown: str) -> tuple[dict, Source]:
    _check_dotted(text, shown)
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        msg = str(exc)
        m = re.search(r"\(at line (\d+), column (\d+)\)", msg)
        where = f"{shown}:{m.group(1)}:{m.group(2)}" if m else f"{shown}:1:1"
        msg = re.sub(r"\s*\(at (line \d+, column \d+|end of document)\)", "", msg)
        raise ScenarioError(f"{where}: invalid TOML: {one_line(msg)}") from None
    except RecursionError:
        raise ScenarioError(f"{shown}:1:1: invalid TOML: nested too deeply") from None
    src = Source(shown, text, Positions(text))
    deep = _too_deep(data)
    if deep is not None:  # refused here, before any recursive pass over the data
        raise Locator([src]).error(deep, f"tables or arrays nested more than {MAX_NESTING} "
                                         "levels deep (a scenario needs a few)")
    return data, src


def _check_dotted(text: str, shown: str) -> None:
    """Refuse a table header or dotted key of more than :data:`MAX_NESTING` parts before
    tomllib reads it (tomllib takes quadratic time in the parts)."""
    for ln, line in enumerate(text.split("\n"), 1):
        head = line.lstrip()
        end = head.find("]") if head.startswith("[") else head.find("=")
        head = head[:end]
        if end > 0 and "," not in head and head.count(".") >= MAX_NESTING:
            raise ScenarioError(f"{shown}:{ln}:1: a table header or key of more than "
                                f"{MAX_NESTING} dotted parts (a scenario needs a few)")


def _too_deep(data: dict) -> tuple | None:
    """The path of the first value nested more than :data:`MAX_NESTING` levels, or ``None``
    (iterative: any depth)."""
    stack = [((), data)]
    while stack:
        path, v = stack.pop()
        if len(path) > MAX_NESTING:
            return path
        if isinstance(v, dict):
            stack.extend((path + (k,), x) for k, x in v.items())
        elif isinstance(v, list):
            stack.extend((path + (i,), x) for i, x in enumerate(v))
    return None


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
    if len(text) > MAX_BYTES or len(text.encode("utf-8")) > MAX_BYTES:
        raise _too_large(name, len(text.encode("utf-8")))
    data, src = _parse_toml(text, name)
    return _from_data(data, [src], Path(base_dir) if base_dir else Path.cwd())


def _from_data(data: dict, sources: list[Source], folder: Path) -> Scenario:
    seen = set()
    while "base" in data:  # `base = "other.toml"`: this file's keys override the other's
        where = Locator(sources)
        spec = data["base"]
        if not isinstance(spec, str):
            raise where.error(("base",), f"must be a file name (a string), got {kind(spec)}")
        try:
            p = _resolve_file(spec, folder)
        except ValueError as exc:
            raise where.error(("base",), str(exc)) from None
        key = p.resolve()
        if key in seen:
            raise where.error(("base",), f"{spec!r} includes itself")
        if len(seen) >= MAX_BASES:
            raise where.error(("base",), f"chain of base files too long: {spec!r} would be "
                                         f"base number {len(seen) + 1}; the cap is {MAX_BASES}")
        seen.add(key)
        bdata, bsrc = _read(p, p.name)
        data = {k: v for k, v in data.items() if k != "base"}
        data = _merge(bdata, data)
        sources = sources + [bsrc]
        folder = p.parent
    return Scenario(data, Locator(sources))


def from_merged(data: dict, name: str) -> Scenario:
    """A scenario from merged data (its ``base`` files already read in: as a campaign store
    keeps it); ``name`` is where its messages say it comes from."""
    return Scenario(data, Locator([Source(name, "", Positions(""))]))
