"""The one compiled-code path: CasADi generates C, the system compiler builds it once.

:func:`build` takes CasADi Functions (a closed loop's right-hand side, the Jacobian CVODES
uses, its signals; a certificate's functions), has CasADi write them as one C file, and looks
the file up in an on-disk cache keyed by the SHA-256 of the code, the compiler, its flags and
the CasADi version. On a miss it compiles the file into the cache, in a private build folder
renamed into place when done, so that concurrent processes never see a half-written library
and need no lock. The functions are then loaded with :func:`casadi.external`.

A closed loop hands CVODES an external oracle whose library also holds ``daeF`` and ``jacF``,
the functions CVODES would otherwise derive and interpret: CasADi's integrators take a
library's functions by those names, so the integration runs compiled code with the same
operations, and the same numbers, as the interpreter. The library does not depend on the time
grid, so one compilation serves every horizon and every output step.

The cache is the user's cache folder (``platformdirs.user_cache_dir("rabc")``, or the folder
named by ``$RABC_CACHE_DIR``); ``$RABC_COMPILE=0`` turns compilation off; ``$CC`` chooses the
compiler (default: the first of ``cc``, ``gcc``, ``clang`` on the ``PATH``). :func:`compiler`
is the one probe of rabc: the C export and the FMU (:mod:`rabc.deploy`) use it too. Without a
working compiler every loop is evaluated by CasADi's interpreter, and a one-line
:class:`CompiledCodeWarning` says so once per process.
"""

from __future__ import annotations

import hashlib
import os
import platform
import shutil
import subprocess
import tempfile
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import casadi as ca

from .budget import time_left

__all__ = [
    "FLAGS",
    "MAX_SOURCE_BYTES",
    "CompiledCodeWarning",
    "Extra",
    "Library",
    "build",
    "cache_dir",
    "compiler",
    "enabled",
]

#: Compiler flags: optimised, position-independent, and no floating-point contraction, so that
#: compiled code gives the interpreter's results bit for bit on every platform.
FLAGS = ("-O2", "-fPIC", "-shared", "-ffp-contract=off")
#: Generated code larger than this is not compiled: such loops are interpreted, with a notice.
#: The code of a closed loop grows about fourfold per order; measured on a chain plant with
#: gcc -O2: 0.2 MB and 1.6 s at n = 3, 0.8 MB and 10 s at n = 4, 4.2 MB and 81 s at n = 5.
MAX_SOURCE_BYTES = 1_500_000
#: Build folders older than this (seconds) are left over from a killed process: removed.
_STALE_BUILD_S = 3600.0

class CompiledCodeWarning(RuntimeWarning):
    """Compiled code is not available; CasADi's interpreter is used instead (same results)."""


def _notice(message: str) -> None:
    # Python's default warning filter shows each distinct notice once per process
    warnings.warn(message, CompiledCodeWarning, stacklevel=4)


def cache_dir() -> Path:
    """The folder of compiled libraries (``$RABC_CACHE_DIR``, or the user's cache folder)."""
    env = os.environ.get("RABC_CACHE_DIR")
    if env:
        return Path(env).expanduser()
    import platformdirs

    return Path(platformdirs.user_cache_dir("rabc")) / "compiled"


def enabled() -> bool:
    """Whether compilation is allowed here (``$RABC_COMPILE`` is not ``0``)."""
    return os.environ.get("RABC_COMPILE", "1").strip().lower() not in ("0", "false", "no", "off")


@cache
def _compiler(cc_env: str | None, path: str) -> tuple[str, str] | None:
    candidates = [cc_env] if cc_env else ["cc", "gcc", "clang"]
    for name in candidates:
        exe = shutil.which(name, path=path) if name else None
        if exe is None:
            continue
        try:
            out = subprocess.run([exe, "--version"], capture_output=True, text=True, timeout=30)
        except (OSError, subprocess.SubprocessError):
            continue
        if out.returncode == 0:
            first = (out.stdout or out.stderr).strip().splitlines()
            return exe, f"{os.path.realpath(exe)} {first[0] if first else ''}"
    return None


def compiler() -> tuple[str, str] | None:
    """``(executable, identity)`` of the C compiler, or ``None`` when none works."""
    return _compiler(os.environ.get("CC") or None, os.environ.get("PATH", os.defpath))


@dataclass(frozen=True)
class Extra:
    """A hand-written C file compiled into a library beside the generated code.

    ``cflags`` come before the sources (include folders, macros), ``libs`` after them (the
    libraries it links, their folders).
    """

    name: str
    code: str
    cflags: tuple[str, ...] = ()
    libs: tuple[str, ...] = ()


@dataclass(frozen=True)
class Library:
    """A compiled library of CasADi Functions, loaded from the cache."""

    path: Path
    names: tuple[str, ...]
    importer: ca.Importer

    def function(self, name: str) -> ca.Function:
        """The compiled Function ``name`` (one of :attr:`names`)."""
        if name not in self.names:
            raise KeyError(f"{self.path.name} has no function {name!r}; it has "
                           f"{', '.join(self.names)}")
        return ca.external(name, self.importer)


def generate(functions: Sequence[ca.Function]) -> str:
    """The C code of ``functions``, as one translation unit (CasADi's code generator)."""
    gen = ca.CodeGenerator("rabc_lib.c", {"with_header": False, "verbose": False})
    for f in functions:
        gen.add(f)
    return gen.dump()


def build(functions: Sequence[ca.Function], *, label: str = "loop",
          required: bool = False, extra: Extra | None = None) -> Library | None:
    """Compile ``functions`` into one library (or find it in the cache) and load it.

    Parameters
    ----------
    functions : sequence of casadi.Function
        Functions with distinct names; each is loaded by its name.
    label : str
        A word for the file name and the notices (``"loop"``, ``"certificate"``).
    required : bool
        Raise instead of returning ``None`` when the code cannot be compiled.
    extra : Extra, optional
        A C file compiled and linked into the same library (part of the cache key).

    Returns
    -------
    Library or None
        ``None`` (with a one-line :class:`CompiledCodeWarning`, shown once per process and reason
        by Python's default warning filter)
        when compilation is turned off, no compiler works, the code is too large or the
        compiler fails.
    """
    def refuse(message: str) -> None:
        if required:
            raise RuntimeError(message)
        _notice(message)

    names = tuple(f.name() for f in functions)
    if len(set(names)) != len(names):
        raise ValueError(f"functions must have distinct names, got {names}")
    if not enabled():
        refuse("rabc: compiled code is turned off ($RABC_COMPILE=0); closed loops "
                           "are evaluated by CasADi's interpreter (same results, slower)")
        return None
    cc = compiler()
    if cc is None:
        refuse("rabc: no C compiler found (set $CC or install gcc or clang); closed "
                           "loops are evaluated by CasADi's interpreter (same results, slower)")
        return None
    code = generate(functions)
    if len(code) > MAX_SOURCE_BYTES:
        refuse(f"rabc: the generated code of this {label} is "
                                f"{len(code) / 1e6:.1f} MB, too large to compile quickly; it "
                                "is evaluated by CasADi's interpreter (same results, slower)")
        return None
    parts = [code, cc[1], " ".join(FLAGS), ca.__version__, platform.machine()]
    if extra is not None:
        parts += [extra.code, " ".join(extra.cflags), " ".join(extra.libs)]
    key = hashlib.sha256("\0".join(parts).encode()).hexdigest()
    folder = cache_dir()
    path = folder / f"rabc-{label}-{key[:24]}{_suffix()}"
    if not path.is_file():
        try:
            _compile(code, cc[0], folder, path, extra)
        except (OSError, RuntimeError) as exc:
            refuse(f"rabc: compiling the {label} failed ({_first_line(exc)}); "
                                    "it is evaluated by CasADi's interpreter (same results, "
                                    "slower)")
            return None
    return Library(path, names, ca.Importer(str(path), "dll"))


def _suffix() -> str:
    return {"Darwin": ".dylib", "Windows": ".dll"}.get(platform.system(), ".so")


def _compile(code: str, cc: str, folder: Path, path: Path, extra: Extra | None = None) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    _remove_stale_builds(folder)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
    try:
        src = tmp / "lib.c"
        src.write_text(code)
        sources, cflags, libs = [str(src)], [], []
        if extra is not None:
            (tmp / extra.name).write_text(extra.code)
            sources.append(str(tmp / extra.name))
            cflags, libs = list(extra.cflags), list(extra.libs)
        out = tmp / f"lib{_suffix()}"
        left = time_left()  # a command's timeout covers the compiler too
        try:
            proc = subprocess.run([cc, *FLAGS, *cflags, *sources, "-o", str(out), *libs,
                                   "-lm"], capture_output=True, text=True,
                                  timeout=None if left is None else max(left, 0.1))
        except subprocess.TimeoutExpired:
            raise RuntimeError(f"{cc} did not finish within the time left of the timeout "
                               f"({left:.3g} s)") from None
        if proc.returncode != 0:
            raise RuntimeError((proc.stderr or proc.stdout).strip() or
                               f"{cc} exited with status {proc.returncode}")
        os.replace(out, path)  # atomic: others see the whole library or none
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _remove_stale_builds(folder: Path) -> None:
    now = time.time()
    for d in folder.glob(".build-*"):
        try:
            if now - d.stat().st_mtime > _STALE_BUILD_S:
                shutil.rmtree(d, ignore_errors=True)
        except OSError:
            pass


def _first_line(exc: BaseException) -> str:
    lines = [ln for ln in str(exc).strip().splitlines() if ln.strip()]
    return (lines[0] if lines else type(exc).__name__)[:200]
