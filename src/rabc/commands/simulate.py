"""``rabc simulate FILE``: run one scenario and write metrics, signals and figures.

Every option is checked before anything is computed or written, so a refusal leaves no
folder behind. The summary line says what holds (:func:`rabc.analysis.verdict.verdict`): the
integration, the gain condition (53) and the certificate, and the file's ``[acceptance]``
criteria (:mod:`rabc.analysis.acceptance`); the exit status is 0 only when none of them fails
(see :mod:`rabc.commands._exit`).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

from .. import plots
from .._io import atomic_folder, atomic_write, check_writable_dir
from ..analysis.outcome import Outcome
from ..analysis.verdict import verdict
from ..campaign import campaign_def
from ..design.law import design_label
from ..design.rates import rate_check
from ..scenarios import load
from ..scenarios.measurement import run_settings
from ..scenarios.runner import check_acceptance_metrics
from ..scenarios.sizes import least_columns
from ..simulation.metrics import write_metrics_csv
from ..simulation.options import SampledOptions
from ..simulation.sampled import simulate_sampled
from ..simulation.sizes import check_points
from ..tuning.definition import tune_def
from ._exit import EXIT_CHECK_FAILED, exit_statuses
from ._limits import (
    add_t_final_argument,
    add_timeout_argument,
    check_build_time,
    command_deadline,
    terminal_progress,
    with_t_final,
)
from ._sampled import add_sampled_arguments, sampled_options

__all__ = [
    "add_parser",
    "build_loop",
    "default_out",
    "load_scenario",
    "one_line_warnings",
    "run",
    "write_outputs",
]

#: With a timeout, signals.csv holds at most this many values (about 2 s of writing; the
#: full series is in signals.parquet, where pyarrow is installed).
BOUNDED_CSV_CELLS = 1_000_000

_GREEK = {"alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota",
          "kappa", "lambda", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "phi", "chi",
          "psi", "omega"}


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "simulate", help="run a scenario file",
        epilog=exit_statuses(
            "the run reached t_final and every check that applies held (the gain condition "
            "(53), the certificate, the file's [acceptance] criteria)",
            "the run stopped early or a check did not hold; every output was still written"),
        description="Run a scenario file (or a shipped one: example1, example2) and write "
                    "metrics.csv, the signals (CSV, and Parquet when pyarrow is installed) "
                    "and the standard figures into a folder.")
    p.add_argument("file", metavar="FILE", help="scenario file, or the name of a shipped one")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: rabc-out/<scenario name>)")
    add_t_final_argument(p)
    add_timeout_argument(p)
    add_sampled_arguments(p)
    return p


@contextmanager
def one_line_warnings(command: str):
    """Show warnings raised inside the block as one ``rabc CMD: warning: ...`` line each."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        yield
    seen = set()
    for w in caught:
        msg = " ".join(str(w.message).split())
        if msg not in seen:
            seen.add(msg)
            print(f"rabc {command}: warning: {msg}", file=sys.stderr)


def load_scenario(file: str):
    """Read and check a scenario file; a :class:`~rabc.scenarios.ScenarioError` otherwise."""
    return load(file)


def build_loop(scenario, command: str = "simulate"):
    """The scenario's closed loop (warnings, e.g. the gain condition, as one line each)."""
    with one_line_warnings(command):
        return scenario.loop()


def check_other_tables(scenario) -> None:
    """The ``[campaign]`` and ``[tune]`` tables a simulation does not run are checked too, so
    that a file is either valid as a whole or refused."""
    if scenario.campaign is not None:
        campaign_def(scenario)
    if scenario.tune is not None:
        tune_def(scenario)


def _label(name: str) -> str:
    return rf"$\hat\{name}$" if name in _GREEK else rf"$\hat{{{name}}}$"


def write_outputs(outcome, scenario, out: Path, continuous=None,
                  bounded: bool = False) -> list[str]:
    """Write ``metrics.csv``, ``signals.csv`` (and ``.parquet``) and the figures into ``out``
    (and a sampled run's figure beside its ``continuous`` result). ``bounded`` (a command
    with a timeout): ``signals.csv`` holds at most :data:`BOUNDED_CSV_CELLS` values, one
    output point in so many, and a line says so."""
    written = []
    result = outcome.result
    write_metrics_csv(out / "metrics.csv", [outcome.metrics(scenario.windows)],
                      [{"scenario": scenario.name, "controller": result.controller}])
    written.append("metrics.csv")
    headers = result.plant_headers(scenario.states)  # the plant's own state names
    cells = result.time.size * (len(result.signals) + 1)
    every = math.ceil(cells / BOUNDED_CSV_CELLS) if bounded else 1
    result.to_csv(out / "signals.csv", headers=headers, every=every)
    written.append("signals.csv")
    if every > 1:
        print(f"signals.csv: one output point in {every} ({math.ceil(result.time.size / every)} "
              f"of {result.time.size}; with a timeout, writing is bounded to "
              f"{BOUNDED_CSV_CELLS:,} values)".replace(",", " "))
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pa = None
    if pa is not None:
        table = pa.table({"time": result.time,
                          **{headers.get(k, k): v for k, v in result.signals.items()}})
        atomic_write(out / "signals.parquet", lambda tmp: pq.write_table(table, tmp))
        written.append("signals.parquet")

    ctl = design_label(result.controller)
    figs = {
        "reference.png": plots.fig_reference(result),
        "tracking_error.png": plots.fig_tracking_error(
            result, title=f"{scenario.name}: tracking error of {ctl}"),
        "control.png": plots.fig_control(result, title=f"{scenario.name}: control input of {ctl}"),
    }
    if any(k.startswith(("theta_hat[", "eta_hat[", "Theta_hat[")) for k in result.signals):
        aliases = {f"theta_hat[{j}]": _label(nm) for j, nm in enumerate(scenario.theta_names)}
        figs["estimates.png"] = plots.fig_estimates(
            result, aliases=aliases, truth=scenario.truth(),
            title=f"{scenario.name}: parameter estimates of {ctl}")
    if continuous is not None:
        figs["sampled_vs_continuous.png"] = plots.fig_sampled_vs_continuous(result, continuous)
    for name, fig in figs.items():
        plots.save(fig, out / name)
        written.append(name)
    return written


def default_out(scenario, sampled: SampledOptions | None) -> Path:
    """``rabc-out/<name>``, and ``rabc-out/<name>-sampled-Ts<TS>`` for a sampled-data run, so
    that the two never write over each other; a word the name already has is not repeated
    (``ship-sampled`` at 0.1 s: ``rabc-out/ship-sampled-Ts0.1``)."""
    if sampled is None:
        return Path("rabc-out") / scenario.name
    words = [w.lower() for w in re.split(r"[-_]", scenario.name)]
    extra = [w for w in ("sampled", f"Ts{sampled.Ts:g}") if w.lower() not in words]
    return Path("rabc-out") / "-".join([scenario.name, *extra])


def run(args) -> int:
    t0 = time.perf_counter()
    scenario = with_t_final(load_scenario(args.file), args.t_final).with_timeout(args.timeout)
    check_other_tables(scenario)
    # every option is checked before anything is written; the command line's sampled-data
    # options replace the file's
    sampled = sampled_options(args) or scenario.sampled
    if args.sample_time is not None:  # the file's own sample time was checked when read
        check_points(scenario.t_final, sampled.Ts, columns=least_columns(scenario.order),
                     name="--sample-time", sampled=True, subject=f"--sample-time {sampled.Ts:g}")
    out = check_writable_dir(args.out or default_out(scenario, sampled))
    if args.timeout is not None:
        sampled = sampled and sampled.replace(timeout=args.timeout)
    timeout = scenario.options.timeout  # --timeout, or the file's: it covers every phase
    check_build_time(scenario, timeout, "--timeout" if args.timeout else "simulation.timeout")
    with command_deadline("simulate", timeout) as limit:
        limit.doing = f"building the controller of the order-{scenario.order} plant"
        loop = build_loop(scenario)
        check_acceptance_metrics(scenario, loop)
        if sampled is not None:
            for ln in rate_check(loop.law, sampled.Ts, scenario.t_final):
                print(f"rate: {ln}")
        limit.doing = "compiling and running the loop"
        with terminal_progress("simulate"):
            if sampled is None:
                outcome = scenario.simulate(loop)
            else:
                meas, est = run_settings(scenario)
                outcome = Outcome(simulate_sampled(loop, scenario.t_final, options=sampled,
                                                   measurement=meas, estimator=est))
            # a sampled run is drawn beside the continuous one
            continuous = None if sampled is None else \
                scenario.simulate(loop, continuous=True).result
        limit.stop_watchdog()
        result = outcome.result
        written = atomic_folder(out, lambda staging: write_outputs(
            outcome, scenario, staging, continuous, bounded=timeout is not None))
    if continuous is not None:
        print(f"continuous run: max|e| = {continuous.max_abs_error():.3e}")
    v = verdict(outcome, loop.law)
    accepted = scenario.acceptance.evaluate(result) if scenario.acceptance else None
    print(f"{scenario.name} {result.controller_label}: max|e| = {result.max_abs_error():.3e}; "
          f"{v.line()}" + (f"; {accepted.line()}" if accepted is not None else ""))
    print(f"wrote {', '.join(written)} to {out} in {time.perf_counter() - t0:.1f} s")
    failed = list(v.failed)
    if accepted is not None and not accepted.passed:
        failed += [f"[acceptance] {r}" for r in accepted.failures()]
    if failed:
        print(f"rabc simulate: {' and '.join(failed)}: not as required (exit status "
              f"{EXIT_CHECK_FAILED}; every output was written)", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return 0
