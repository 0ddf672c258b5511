"""Integration without CasADi's callback layer: CVODES driven from compiled code.

CasADi's CVODES interface calls the closed loop's right-hand side and Jacobian through its
function-call layer, which costs more than the arithmetic (about three quarters of an
integration of Example 1 or 2, most of it a CPU-clock read around every call). The native path
compiles a small C driver (``templates/cvodes_driver.c``, package data) into the loop's cached
library, beside the CasADi-generated right-hand side ``rabc_ode``, its sparse Jacobian
``rabc_ode_jac`` (CasADi's AD) and the logged signals; the driver integrates a whole horizon
with the system's SUNDIALS CVODES and writes the states on the output grid straight into a
NumPy array (through :mod:`ctypes`).

It uses the CasADi path's settings (:data:`~rabc.simulation.options.CVODES_SETTINGS`): BDF,
Newton iterations on the exact Jacobian, re-evaluated at every linear-solver setup, the same
tolerances, step budget per output interval, minimum step and stop time, and a non-finite
right-hand side treated as a recoverable failure. The one difference is the linear solver:
CasADi's sparse QR is CasADi's own; the driver forms the Newton matrix ``I - γJ`` itself and
solves it with SUNDIALS' dense LU, which every SUNDIALS build has (KLU is optional). rabc's
loops have few states (4 in Example 1, 7 in Example 2, 11 in the third-order benchmark plant):
the dense LU is about 5 % of a native integration of Example 1 (``perf``), too little for a
sparse solver to win back.
The two paths agree to the integration tolerance and take about the same steps
(``tests/test_native.py``).

SUNDIALS comes from the system, found at run time: Debian/Ubuntu ``libsundials-dev``, conda's
``sundials``, Homebrew's ``sundials``, or any prefix named by ``$RABC_SUNDIALS_DIR`` (which is
then the only place searched). Supported: SUNDIALS 6.x and 7.x (tested with 6.4.1). Without
it, with another version, or when the driver does not build, continuous runs use CasADi's
CVODES (the same numbers to the tolerance, slower), and a one-line
:class:`NativeIntegratorWarning` says so.
"""

from __future__ import annotations

import ctypes
import os
import re
import sys
import sysconfig
import warnings
from dataclasses import dataclass
from functools import cache, lru_cache
from importlib import resources
from pathlib import Path

import casadi as ca
import numpy as np

from . import compiled as _compiled

__all__ = [
    "SUPPORTED",
    "WALL_CLOCK_FLAG",
    "NativeIntegrator",
    "NativeIntegratorWarning",
    "Sundials",
    "build",
    "load",
    "sundials",
]

#: SUNDIALS major versions the driver supports.
SUPPORTED = (6, 7)
#: The flag a run stopped by its wall-clock limit reports.
WALL_CLOCK_FLAG = "RABC_WALL_CLOCK"

_HOW = ("install it (Debian/Ubuntu: apt-get install libsundials-dev; conda install sundials; "
        "brew install sundials) or set $RABC_SUNDIALS_DIR to its prefix")
_LIBS = ("sundials_cvodes", "sundials_nvecserial", "sundials_sunmatrixdense",
         "sundials_sunlinsoldense")
#: Fields of the driver's ``stats[]`` (the names CasADi's ``Function.stats()`` uses).
_STATS = ("nsteps", "nfevals", "nlinsetups", "netfails", "nniters", "nncfails", "njevals",
          "tcur", "hcur")


class NativeIntegratorWarning(RuntimeWarning):
    """The native CVODES path is not available; CasADi's CVODES is used (same results to the
    tolerance, slower)."""


#: the notices already given in this process
_NOTICED: set[str] = set()


def _notice(message: str, *, again: bool = False) -> None:
    """One :class:`NativeIntegratorWarning`, once per process (``again``: every time), raised
    at the caller's line outside rabc so that Python shows the user's own line."""
    if message in _NOTICED and not again:
        return
    _NOTICED.add(message)
    warnings.warn(message, NativeIntegratorWarning, stacklevel=_outside_rabc())


def _outside_rabc() -> int:
    """The ``stacklevel`` of the first frame outside the rabc package (as ``warnings.warn``
    counts them from ``_notice``)."""
    root = Path(__file__).resolve().parents[1]
    frame, level = sys._getframe(2), 2  # the caller of _notice
    while frame is not None and root in Path(frame.f_code.co_filename).resolve().parents:
        frame, level = frame.f_back, level + 1
    return level


@dataclass(frozen=True)
class Sundials:
    """A SUNDIALS installation: its version, header folder and library folder."""

    version: str
    include: Path
    libdir: Path

    @property
    def major(self) -> int:
        return int(self.version.split(".")[0])

    def extra(self) -> _compiled.Extra:
        """The driver as an :class:`~rabc.simulation.compiled.Extra` of a loop's library."""
        code = resources.files("rabc.simulation").joinpath("templates/cvodes_driver.c")
        libs = list(_LIBS)
        cflags = [f"-I{self.include}"]
        if self.major >= 7:
            libs.append("sundials_core")
        rpath = [] if sys.platform == "win32" else [f"-Wl,-rpath,{self.libdir}"]
        return _compiled.Extra("cvodes_driver.c", code.read_text(), tuple(cflags),
                               (f"-L{self.libdir}", *rpath, *(f"-l{lib}" for lib in libs)))


def _prefixes() -> list[Path]:
    env = os.environ.get("RABC_SUNDIALS_DIR")
    if env:
        return [Path(env).expanduser()]
    out = [os.environ.get("CONDA_PREFIX"), sys.prefix, "/opt/homebrew", "/usr/local", "/usr"]
    return [Path(p) for p in dict.fromkeys(out) if p]


def _lib_dirs(prefix: Path) -> list[Path]:
    arch = sysconfig.get_config_var("MULTIARCH") or ""
    names = ["lib", "lib64"] + ([f"lib/{arch}"] if arch else [])
    return [prefix / nm for nm in names]


def _has_lib(folder: Path, name: str) -> bool:
    return any((folder / f"{pre}{name}{suf}").exists()
               for pre in ("lib", "") for suf in (".so", ".dylib", ".lib", ".dll.a"))


def _version(config: Path) -> str | None:
    m = re.search(r'#define\s+SUNDIALS_VERSION\s+"([0-9.]+)', config.read_text(errors="ignore"))
    return m.group(1) if m else None


@cache
def _find(prefixes: tuple[Path, ...]) -> Sundials | str:
    found = []
    for prefix in prefixes:
        inc = prefix / "include"
        config = inc / "sundials" / "sundials_config.h"
        if not (inc / "cvodes" / "cvodes.h").is_file() or not config.is_file():
            continue
        version = _version(config)
        libdir = next((d for d in _lib_dirs(prefix)
                       if all(_has_lib(d, lib) for lib in _LIBS)), None)
        if version is None or libdir is None:
            continue
        found.append(f"{version} in {prefix}")
        if int(version.split(".")[0]) in SUPPORTED:
            return Sundials(version, inc, libdir)
    if found:
        return (f"SUNDIALS {', '.join(found)} is not supported (CVODES "
                f"{' or '.join(f'{v}.x' for v in SUPPORTED)} is)")
    return "SUNDIALS CVODES was not found"


def sundials() -> Sundials | str:
    """The SUNDIALS found here, or why none is usable (a sentence)."""
    return _find(tuple(_prefixes()))


def functions(symbols) -> list[ca.Function]:
    """``rabc_ode(t, s, p)`` and its Jacobian ``rabc_ode_jac(t, s, p)`` (sparse, by AD)."""
    t, s, p, ode = symbols.t, symbols.s, symbols.p, symbols.ode
    return [ca.Function("rabc_ode", [t, s, p], [ode]),
            ca.Function("rabc_ode_jac", [t, s, p], [ca.jacobian(ode, s)])]


def build(fns: list[ca.Function], symbols, *, label: str,
          required: bool = False) -> _compiled.Library | None:
    """The loop's library: ``fns``, plus the native driver where SUNDIALS is usable.

    When the driver does not build, the library is built without it (with a notice).
    """
    sun = sundials()
    if isinstance(sun, Sundials) and _compiled.enabled() and _compiled.compiler() is not None:
        try:
            return _compiled.build(fns + functions(symbols), label=label, required=True,
                                   extra=sun.extra())
        except (RuntimeError, OSError) as exc:  # a failing build, or a driver source missing
            lib = _compiled.build(fns, label=label, required=required)
            if lib is not None:  # the driver was the problem
                _notice(f"the native CVODES driver (SUNDIALS {sun.version}) did not "
                        f"build ({str(exc).strip().splitlines()[0][:200]}); continuous runs "
                        "use CasADi's CVODES (same results, slower)")
            return lib
    return _compiled.build(fns, label=label, required=required)


def load(lib: _compiled.Library | None, integrator: str = "auto") -> NativeIntegrator | None:
    """The native integrator in ``lib``, or ``None`` (with a notice) where there is none.

    ``integrator`` is :attr:`SimOptions.integrator <rabc.simulation.options.SimOptions>`:
    ``"casadi"`` asks for none.
    """
    if integrator == "casadi" or lib is None:
        return None
    if "rabc_ode_jac" not in lib.names:
        why = sundials()
        if isinstance(why, str):
            _notice(f"{why}: continuous runs use CasADi's CVODES instead (same results, "
                    f"slower); for the faster native path, {_HOW}", again=integrator == "native")
        return None
    return _integrator(str(lib.path))


@lru_cache(maxsize=64)
def _integrator(path: str) -> NativeIntegrator | None:
    try:
        return NativeIntegrator(path)
    except OSError as exc:
        _notice(f"the native CVODES driver did not load ({exc}); continuous runs use "
                "CasADi's CVODES (same results, slower)")
        return None


class NativeIntegrator:
    """The driver of one compiled loop library: :meth:`__call__` runs one CVODES session.

    Raises ``OSError`` when the library runs with another SUNDIALS than it was compiled for
    (another CVODES of the same name already loaded in the process).

    Examples
    --------
    >>> import numpy as np
    >>> from rabc.study import example1
    >>> loop = example1.loop("rabc")
    >>> drv = loop.native()  # None (with a notice) where SUNDIALS is not found
    >>> if drv is not None:
    ...     tout = np.linspace(0.1, 1.0, 10)
    ...     out = np.empty((loop.n_states, tout.size), order="F")
    ...     stats, flag = drv(0.0, tout, loop.initial_state(), loop.pack(), 1e-8, 1e-10, 10_000,
    ...                       out)
    ...     assert flag is None and stats["done"] == 10 and stats["nsteps"] > 0
    """

    def __init__(self, path: str) -> None:
        self._dll = ctypes.CDLL(path)
        buf = ctypes.create_string_buffer(64)
        self._dll.rabc_cvodes_version(buf, 64)
        self.version = buf.value.decode()
        want = sundials()
        if isinstance(want, Sundials) and self.version != want.version:
            raise OSError(f"it runs with SUNDIALS {self.version or '?'}, not {want.version}")
        f = self._dll.rabc_cvodes_run
        dp, ip = ctypes.POINTER(ctypes.c_double), ctypes.POINTER(ctypes.c_longlong)
        f.argtypes = [ctypes.c_double, dp, ctypes.c_longlong, dp, dp, ctypes.c_double,
                      ctypes.c_double, ctypes.c_longlong, ctypes.c_double, ctypes.c_double, dp,
                      ip, dp, ctypes.c_char_p, ctypes.c_int]
        f.restype = ctypes.c_int
        self._run = f

    def __call__(self, t0: float, tout: np.ndarray, s0: np.ndarray, P: np.ndarray,
                 rtol: float, atol: float, max_steps: int, out: np.ndarray, *,
                 min_step: float = 0.0, wall_limit: float = 0.0) -> tuple[dict, str | None]:
        """Integrate from ``(t0, s0)``, writing the states at ``tout`` into ``out``.

        ``out`` is a Fortran-ordered ``(n_s, tout.size)`` float array; columns after a failure
        are left as they were. ``max_steps`` is CVODES's budget per output interval;
        ``wall_limit`` (s, ``0``: none) stops the run between output intervals, with the flag
        :data:`WALL_CLOCK_FLAG`. Returns the statistics (CasADi's names: ``nsteps``,
        ``nfevals``, ``nlinsetups``, ``netfails``, ``nniters``, ``nncfails``, ``njevals``,
        ``tcur``, ``hcur``) and ``None`` or CVODES's name of the failure (``CV_...``).
        """
        tout = np.ascontiguousarray(tout, dtype=float)
        s0 = np.ascontiguousarray(s0, dtype=float)
        P = np.ascontiguousarray(P, dtype=float)
        if not (out.flags.f_contiguous and out.dtype == np.float64
                and out.shape == (s0.size, tout.size)):
            raise ValueError("out must be a Fortran-ordered float array of shape "
                             f"({s0.size}, {tout.size})")
        stats = np.zeros(len(_STATS))
        done = ctypes.c_longlong(0)
        name = ctypes.create_string_buffer(64)
        dp = ctypes.POINTER(ctypes.c_double)
        flag = self._run(float(t0), tout.ctypes.data_as(dp), tout.size, s0.ctypes.data_as(dp),
                         P.ctypes.data_as(dp), float(rtol), float(atol), int(max_steps),
                         float(min_step), float(wall_limit), out.ctypes.data_as(dp),
                         ctypes.byref(done), stats.ctypes.data_as(dp), name, 64)
        st = {k: (float(v) if k in ("tcur", "hcur") else int(v))
              for k, v in zip(_STATS, stats, strict=True)}
        st["done"] = int(done.value)
        return st, (None if flag >= 0 else name.value.decode() or f"CVODE flag {flag}")
