"""``rabc export-c``: write the controller step of a scenario as C99 source."""

from __future__ import annotations

import argparse

from .. import _validate as V
from ..deploy.codegen import export_c
from ..errors import ParameterError
from ..scenarios import load
from ..study import EXAMPLES

__all__ = ["add_parser", "run", "load_loop"]

PAPER = {"example1": 1, "example2": 2}


def load_loop(source: str, controller: str | None = None):
    """The closed loop of a scenario file or shipped scenario (``example1``, ``example2``).

    Returns ``(loop, label)``. ``controller`` picks another of the paper's controllers of a
    shipped example; a scenario file names its own in ``[controller]``.
    """
    if controller is not None:
        if source not in PAPER:
            raise ValueError("--controller picks one of the paper's controllers of example1 "
                             "or example2; a scenario file names its own in [controller]")
        return EXAMPLES[PAPER[source]].loop(controller), source
    sc = load(source)
    return sc.loop(), sc.name


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "export-c", help="write the controller step as C99 source",
        description="Write C99 source and a header for one sample of the controller "
                    "(inputs t, x and the controller state; outputs v and the next state), "
                    "with an example 1 kHz loop, a replay check, a Makefile and a README.")
    p.add_argument("file", metavar="FILE", help="a scenario file, or example1 / example2")
    p.add_argument("--out", required=True, metavar="DIR", help="export folder")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that exists and is not empty")
    p.add_argument("--controller", default=None,
                   help="which controller of the scenario (default: its RABC controller)")
    p.add_argument("--sample-time", type=float, default=1e-3, metavar="TS",
                   help="sample period of the export (default 1e-3 s)")
    p.add_argument("--method", choices=("euler", "rk4"), default="euler",
                   help="discretisation of the adaptation laws (default euler)")
    p.add_argument("--reference-input", action="store_true",
                   help="take [y_d, y_d', ..., y_d^(n)] as an input instead of computing the "
                        "scenario's reference from t")
    p.add_argument("--no-guard", action="store_true",
                   help="do not clip the raw estimates to their projection sets")
    p.add_argument("--prefix", default="rabc", help="C name prefix (default rabc)")
    return p


def run(args) -> int:
    V.positive("--sample-time", args.sample_time)
    loop, label = load_loop(args.file, args.controller)
    try:
        files = export_c(loop.law, args.out,
                         reference=None if args.reference_input else loop.reference,
                         Ts=args.sample_time, method=args.method, guard=not args.no_guard,
                         prefix=args.prefix, force=args.force, title=label)
    except ParameterError as exc:  # in the command line's spelling
        if exc.name == "force":
            raise ValueError(f"--out {args.out}: the folder exists and is not empty; choose "
                             "another --out, or give --force to overwrite rabc's files in "
                             "it (other files are left alone)") from None
        if exc.name == "prefix":
            raise ValueError(f"--prefix: {exc}") from None
        raise
    print(f"wrote {len(files)} files to {args.out} ({', '.join(f.name for f in files)}); "
          f"build with: make -C {args.out}")
    return 0
