"""``rabc campaign FILE``: run (or resume) the Monte-Carlo campaign of a scenario file."""

from __future__ import annotations

import argparse
import sqlite3
import sys
from pathlib import Path

from .._io import check_writable_dir
from ..campaign import STORE_NAME, Store, campaign_def, campaign_options, run_campaign
from ..campaign.worker import runner
from ..scenarios.runner import check_acceptance_metrics
from ._backend import add_backend_arguments, backend_of
from ._exit import EXIT_CHECK_FAILED, EXIT_INTERRUPTED, exit_statuses
from ._limits import add_t_final_argument, add_timeout_argument, with_t_final
from .simulate import load_scenario, one_line_warnings

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "campaign", help="run the Monte-Carlo campaign of a scenario file",
        epilog=exit_statuses(
            "at least one run reached t_final (failed runs are results of the study, "
            "counted in summary.md)",
            "no run reached t_final; summary.md was still written",
            "every finished run is kept: the same command resumes"),
        description="Draw the runs of the [campaign] table of a scenario file, simulate them "
                    "on a local process pool (default) or a Dask cluster, record each run in "
                    "DIR/campaign.sqlite as it finishes, and write DIR/summary.md and figures. "
                    "Running the same command again resumes: finished runs are kept.")
    p.add_argument("file", metavar="FILE",
                   help="scenario file with a [campaign] table (or a shipped one by name)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: rabc-out/<scenario name>)")
    add_backend_arguments(p)
    p.add_argument("--retry-failed", action="store_true",
                   help="run again the runs recorded as failed or error")
    p.add_argument("--no-compile", action="store_true",
                   help="evaluate the loop with CasADi's interpreter instead of compiled C "
                        "(by default it is compiled once, when a C compiler is found, and "
                        "cached; the results are the same)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_t_final_argument(p)
    add_timeout_argument(p)
    return p


def run(args) -> int:
    backend = backend_of(args)
    scenario = with_t_final(load_scenario(args.file), args.t_final).with_timeout(args.timeout)
    compiled = False if args.no_compile else None
    options = campaign_options(scenario, compiled)  # checks [campaign] before building
    with one_line_warnings("campaign"):
        # built (and its code compiled) once here: a scenario that cannot be built fails
        # now, and local workers started by fork begin with this runner
        check_acceptance_metrics(scenario, runner(scenario, options).prepare().loop)
    out = check_writable_dir(args.out or Path("rabc-out") / scenario.name)  # made by the run
    try:
        with one_line_warnings("campaign"):
            summary = run_campaign(scenario, out, backend=backend,
                                   retry_failed=args.retry_failed,
                                   progress=not args.no_progress, compiled=compiled)
    except KeyboardInterrupt:
        saved, total = _saved(out), campaign_def(scenario).total
        print(f"rabc campaign: interrupted; {saved} of {total} runs are saved in "
              f"{out / STORE_NAME}; run the same command again to resume", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"{scenario.name}: {summary.line()}")
    print(f"wrote {', '.join(summary.files)} to {out}")
    if summary.counts["ok"] == 0 and summary.total:
        print(f"rabc campaign: no run of {summary.total} reached t_final (exit status "
              f"{EXIT_CHECK_FAILED}; see {out / 'summary.md'})", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return 0


def _saved(out: Path) -> int:
    try:
        store = Store(out, readonly=True)
    except (OSError, ValueError, sqlite3.Error):
        return 0
    try:
        return len(store.statuses())
    finally:
        store.close()
