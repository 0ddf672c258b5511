"""``rabc sensitivity FILE``: which uncertain parameter drives each metric (Sobol indices)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._io import check_writable_dir
from ..errors import InputError, ParameterError
from ._backend import add_backend_arguments, backend_of
from ._exit import EXIT_INTERRUPTED, exit_statuses
from .simulate import load_scenario, one_line_warnings

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "sensitivity", help="Sobol indices of metrics over a scenario's uncertain parameters",
        epilog=exit_statuses("the indices were written", None,
                             "every finished run is kept: the same command continues"),
        description="Global sensitivity of per-run metrics to the uncertain parameters of a "
                    "scenario file (its [campaign.parameters], or with --of tune the "
                    "controller fields of [tune.parameters] within their boxes): Sobol "
                    "first-order and total indices with confidence intervals (SALib), the "
                    "runs on the campaign backends and stored in DIR/sensitivity.sqlite "
                    "(resumable); writes sensitivity.md, .json and .png. Needs the tune "
                    "extra: pip install 'rabc[tune]'.")
    p.add_argument("file", metavar="FILE", help="scenario file (or a shipped one by name)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: rabc-out/<scenario name>-sensitivity)")
    p.add_argument("--metrics", metavar="M,M", default=None,
                   help="comma-separated metrics (default: iae,max_abs_error_50_80); "
                        "'acceptance' is a run's pass (1) or fail (0) of the file's "
                        "[acceptance] criteria")
    p.add_argument("--samples", metavar="N", type=int, default=512,
                   help="N of Saltelli's scheme, a power of 2 (N (d + 2) runs; default 512)")
    p.add_argument("--of", choices=("campaign", "tune"), default="campaign",
                   help="the parameters: [campaign.parameters] (default) or [tune.parameters]")
    add_backend_arguments(p)
    p.add_argument("--no-compile", action="store_true",
                   help="evaluate the loop with CasADi's interpreter instead of compiled C")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def run(args) -> int:
    try:
        from ..tuning import sensitivity
    except ImportError as exc:  # SALib
        raise InputError(f"rabc sensitivity needs the tune extra ({exc.name} is missing): "
                         "pip install 'rabc[tune]'") from None
    backend = backend_of(args)
    scenario = load_scenario(args.file)
    metrics = tuple(m.strip() for m in args.metrics.split(",")) if args.metrics else None
    out = check_writable_dir(args.out or Path("rabc-out") / f"{scenario.name}-sensitivity")
    try:
        with one_line_warnings("sensitivity"):
            res = sensitivity.run_sensitivity(
                scenario, out, metrics=metrics, samples=args.samples, of=args.of,
                backend=backend, compiled=False if args.no_compile else None,
                progress=not args.no_progress)
    except ParameterError as exc:  # an option, in the command line's spelling
        if exc.name in ("samples", "metrics", "of"):
            raise ParameterError(f"--{exc.name}", f"--{exc.name}: {exc}") from None
        raise
    except KeyboardInterrupt:
        print(f"rabc sensitivity: interrupted; every finished run is saved in "
              f"{out / sensitivity.STORE_NAME}; run the same command again to continue",
              file=sys.stderr)
        return EXIT_INTERRUPTED
    files = sensitivity.write_sensitivity_report(res, scenario)
    for m in res.metrics:
        ranked = ", ".join(f"{p} (total {res.indices[m][p]['ST']:.2f})" for p in res.ranking[m])
        print(f"{scenario.name}: {m}: {ranked}")
    print(f"wrote {', '.join(files)} to {out} ({res.runs} runs, {res.ran} simulated now, "
          f"in {res.wall_s:.0f} s)")
    return 0
