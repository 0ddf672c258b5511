"""``rabc export-fmu``: the controller step of a scenario as an FMI 2.0 co-simulation FMU."""

from __future__ import annotations

import argparse
import sys

from ..deploy.fmu import export_fmu
from ..errors import ParameterError
from ._exit import EXIT_CHECK_FAILED, exit_statuses
from .export_c import add_export_options, cli_errors, export_kwargs, ts_line

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "export-fmu", help="write the controller as an FMI 2.0 co-simulation FMU",
        epilog=exit_statuses("the FMU was written",
                             "the compiler did not build the FMU's library (nothing was written)"),
        description="Write <prefix>.fmu: an FMI 2.0 co-simulation FMU of one sample of the "
                    "controller (inputs: the measured states; outputs: v, u_d and the "
                    "estimates; parameters: the sample time and the controller's gains), "
                    "with the library for this platform and the sources, and a README with "
                    "its variables and measured resources. Needs a C compiler.")
    add_export_options(p)
    return p


def run(args) -> int:
    law, kw = export_kwargs(args)
    print(ts_line(kw), flush=True)
    if not args.no_report:
        print("compiling the step to measure its resources (--no-report skips this)",
              flush=True)
    try:
        path = export_fmu(law, args.out, **kw)
    except ParameterError as exc:
        raise cli_errors(exc, args.out) from None
    except RuntimeError as exc:  # the compiler refused the FMU's sources: nothing was written
        print(f"rabc export-fmu: error: {exc}", file=sys.stderr)
        return EXIT_CHECK_FAILED
    print(f"wrote {path} and {path.parent / 'README.md'}")
    return 0
