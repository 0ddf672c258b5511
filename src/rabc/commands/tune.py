"""``rabc tune FILE``: tune the controller of a scenario over its plant draws (CMA-ES)."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .._io import ensure_writable_dir
from ..errors import InputError
from ..scenarios.runner import check_acceptance_metrics
from ._backend import add_backend_arguments, backend_of
from ._exit import EXIT_CHECK_FAILED, EXIT_INTERRUPTED, exit_statuses
from ._limits import add_timeout_argument
from .simulate import load_scenario, one_line_warnings

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "tune", help="tune the controller of a scenario file over its plant draws",
        epilog=exit_statuses(
            "the tuned controller meets every constraint on the held-out draws and is no "
            "worse than the baseline there",
            "no candidate met every constraint, or the tuned controller misses one or is "
            "worse on the held-out draws; every output was still written",
            "every finished run is kept: the same command continues"),
        description="Tune the controller fields of the [tune] table of a scenario file with "
                    "CMA-ES over the plant draws of its [campaign.parameters], under its "
                    "constraints; validate on held-out draws; write the tuned scenario file, "
                    "tune.json, tune.md and figures. Every run is stored in DIR/tune.sqlite: "
                    "the same command continues an interrupted tune. Needs the tune extra: "
                    "pip install 'rabc[tune]'.")
    p.add_argument("file", metavar="FILE", help="scenario file with [campaign] and [tune] "
                                                "tables (or a shipped one by name)")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: rabc-out/<scenario name>-tune)")
    p.add_argument("--generations", metavar="N", type=int, default=None,
                   help="the optimiser's budget, instead of [tune] generations")
    add_backend_arguments(p)
    p.add_argument("--no-compile", action="store_true",
                   help="evaluate the loop with CasADi's interpreter instead of compiled C")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    add_timeout_argument(p)
    return p


def _tuning():
    try:
        import cma  # noqa: F401
        import tomlkit  # noqa: F401
    except ImportError as exc:
        raise InputError(f"rabc tune needs the tune extra ({exc.name} is missing): "
                         "pip install 'rabc[tune]'") from None
    from .. import tuning

    return tuning


def run(args) -> int:
    backend = backend_of(args)
    if args.generations is not None and args.generations < 1:
        raise InputError(f"--generations must be >= 1, got {args.generations}")
    tuning = _tuning()
    scenario = load_scenario(args.file).with_timeout(args.timeout)
    tuning.tune_def(scenario)  # every key checked before anything runs or is written
    check_acceptance_metrics(scenario)
    out = ensure_writable_dir(args.out or Path("rabc-out") / f"{scenario.name}-tune")
    try:
        with one_line_warnings("tune"):
            result = tuning.run_tune(scenario, out, backend=backend,
                                     compiled=False if args.no_compile else None,
                                     progress=not args.no_progress,
                                     generations=args.generations)
    except KeyboardInterrupt:
        print(f"rabc tune: interrupted; every finished run is saved in {out / 'tune.sqlite'}; "
              "run the same command again to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    files = tuning.write_tune_report(result, scenario, args.file)
    for k, why in result.skipped.items():
        print(f"rabc tune: {k} {why}", file=sys.stderr)
    print(_line(result))
    for w in tuning.at_bounds(result.definition, result.best.values) if result.best else ():
        print(f"rabc tune: warning: {w}", file=sys.stderr)
    print(f"wrote {', '.join(files)} to {out}")
    if not result.ok:
        if result.best is None:
            why = "no candidate met every constraint"
        elif not result.holdout["tuned"].feasible:
            why = "the tuned controller misses a constraint on the held-out draws"
        else:
            why = ("the tuned controller is worse than the baseline on the held-out draws: "
                   "the training draws do not represent the plants (raise [tune] train)")
        print(f"rabc tune: {why} (exit status {EXIT_CHECK_FAILED}; see {out / 'tune.md'})",
              file=sys.stderr)
        return EXIT_CHECK_FAILED
    return 0


def _line(result) -> str:
    td = result.definition
    name = td.describe_objective()
    if result.best is None:
        return f"{name}: no candidate met every constraint in {len(result.history)} generations"
    hb, ht = result.holdout["baseline"], result.holdout["tuned"]
    met = sum(e.ok for e in ht.constraints)
    return (f"{name}: {ht.objective:.4g} tuned against {hb.objective:.4g} baseline on "
            f"{td.holdout} held-out draws ({ht.objective / hb.objective:.2f}×); "
            f"constraints met on them: {met} of {len(ht.constraints)}")
