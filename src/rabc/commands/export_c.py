"""``rabc export-c``: write the controller step of a scenario as C99 source."""

from __future__ import annotations

import argparse

from .. import _validate as V
from ..deploy.codegen import REALS, export_c
from ..design.discrete import METHODS, Discretisation
from ..errors import InputError, ParameterError
from ..scenarios import load
from ..study import EXAMPLES
from ._exit import exit_statuses

__all__ = [
    "add_export_options",
    "add_parser",
    "cli_errors",
    "export_kwargs",
    "load_loop",
    "run",
]

PAPER = {"example1": 1, "example2": 2}


def load_loop(source: str, controller: str | None = None):
    """The closed loop of a scenario file or shipped scenario (``example1``, ``example2``).

    Returns ``(loop, label)``. ``controller`` picks another of the paper's controllers of a
    shipped example; a scenario file names its own in ``[controller]``.
    """
    if controller is not None:
        if source not in PAPER:
            raise InputError("--controller picks one of the paper's controllers of example1 "
                             "or example2; a scenario file names its own in [controller]")
        return EXAMPLES[PAPER[source]].loop(controller), source
    sc = load(source)
    return sc.loop(), sc.name


def add_export_options(p: argparse.ArgumentParser) -> None:
    """The options ``export-c`` and ``export-fmu`` share."""
    p.add_argument("file", metavar="FILE", help="a scenario file, or example1 / example2")
    p.add_argument("--out", required=True, metavar="DIR", help="export folder")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that exists and is not empty")
    p.add_argument("--controller", default=None,
                   help="which controller of the scenario (default: its RABC controller)")
    d = Discretisation()
    p.add_argument("--sample-time", type=float, default=d.Ts, metavar="TS",
                   help=f"sample period of the export (default {d.Ts:g} s)")
    p.add_argument("--method", choices=METHODS, default=d.method,
                   help=f"discretisation of the adaptation laws (default {d.method})")
    p.add_argument("--real", choices=REALS, default="double",
                   help="arithmetic of the code: double (default) or float (single precision "
                        "throughout)")
    p.add_argument("--reference-input", action="store_true",
                   help="take [y_d, y_d', ..., y_d^(n)] as an input instead of computing the "
                        "scenario's reference from t")
    p.add_argument("--no-guard", action="store_true",
                   help="do not clip the raw estimates to their projection sets")
    p.add_argument("--no-report", action="store_true",
                   help="do not compile and measure the export for its README's resource "
                        "report")
    p.add_argument("--prefix", default="rabc", help="C name prefix (default rabc)")


def export_kwargs(args) -> tuple[object, dict]:
    """``(law, keyword arguments)`` of an export from the parsed options."""
    V.positive("--sample-time", args.sample_time)
    loop, label = load_loop(args.file, args.controller)
    d = Discretisation(Ts=args.sample_time, method=args.method, guard=not args.no_guard)
    kw = dict(reference=None if args.reference_input else loop.reference, discretisation=d,
              real=args.real, prefix=args.prefix, force=args.force, title=label,
              report=not args.no_report)
    if loop.law.init is not None:  # the controller's start from the scenario's x(0)
        kw["xi0"] = loop.initial_state()[loop.plant.system.n:]
    return loop.law, kw


def cli_errors(exc: ParameterError, out: str) -> ParameterError:
    """A library error in the command line's spelling."""
    if exc.name == "force":
        return ParameterError("--out", f"--out {out}: the folder exists and is not empty; "
                                       "choose another --out, or give --force to overwrite "
                                       "rabc's files in it (other files are left alone)")
    if exc.name == "prefix":
        return ParameterError("--prefix", f"--prefix: {exc}")
    return exc


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "export-c", help="write the controller step as C99 source",
        epilog=exit_statuses("the export was written"),
        description="Write C99 source and a header for one sample of the controller "
                    "(inputs t, x and the controller state; outputs v and the next state), "
                    "with an example 1 kHz loop, a replay check, a step benchmark, a Makefile "
                    "and a README with the export's measured resources.")
    add_export_options(p)
    return p


def run(args) -> int:
    law, kw = export_kwargs(args)
    if not args.no_report:
        print("compiling the export to measure its resources (--no-report skips this)",
              flush=True)
    try:
        files = export_c(law, args.out, **kw)
    except ParameterError as exc:
        raise cli_errors(exc, args.out) from None
    print(f"wrote {len(files)} files to {args.out} ({', '.join(f.name for f in files)}); "
          f"build with: make -C {args.out}")
    return 0
