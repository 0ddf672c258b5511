"""``rabc simulate FILE``: run one scenario and write metrics, signals and figures.

The steps are separate functions so that other ways of running a loop (sampled-data, noise,
saturation, …) can reuse the loading and the outputs: :func:`load_scenario`,
:func:`build_loop`, :func:`simulate_scenario` and :func:`write_outputs`.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from contextlib import contextmanager
from pathlib import Path

from .. import plots
from .._io import atomic_write, ensure_writable_dir
from ..scenarios import load
from ..simulation.metrics import write_metrics_csv
from ..simulation.sampled import simulate_sampled
from ._sampled import add_sampled_arguments, sampled_options

__all__ = ["add_parser", "run", "load_scenario", "build_loop", "simulate_scenario",
           "write_outputs", "one_line_warnings"]

_GREEK = {"alpha", "beta", "gamma", "delta", "epsilon", "zeta", "eta", "theta", "iota",
          "kappa", "lambda", "mu", "nu", "xi", "pi", "rho", "sigma", "tau", "phi", "chi",
          "psi", "omega"}


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "simulate", help="run a scenario file",
        description="Run a scenario file (or a shipped one: example1, example2) and write "
                    "metrics.csv, the signals (CSV, and Parquet when pyarrow is installed) "
                    "and the standard figures into a folder.")
    p.add_argument("file", metavar="FILE", help="scenario file, or the name of a shipped one")
    p.add_argument("--out", metavar="DIR", default=None,
                   help="output folder (default: rabc-out/<scenario name>)")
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


def simulate_scenario(scenario, loop, args=None):
    """Run ``[simulation]`` of ``scenario`` on ``loop`` and certify it; returns a Result.

    With ``--sample-time`` the run is sampled-data: the controller runs every ``Ts`` with a
    zero-order hold on the command (no certificate applies to a sampled run).
    """
    opts = sampled_options(args) if args is not None else None
    if opts is not None:
        return simulate_sampled(loop, scenario.t_final, options=opts)
    return scenario.simulate(loop)


def _label(name: str) -> str:
    return rf"$\hat\{name}$" if name in _GREEK else rf"$\hat{{{name}}}$"


def write_outputs(result, scenario, out: Path) -> list[str]:
    """Write ``metrics.csv``, ``signals.csv`` (and ``.parquet``) and the figures into ``out``."""
    written = []
    write_metrics_csv(out / "metrics.csv",
                      [{"scenario": scenario.name, "controller": result.controller,
                        **result.metrics(scenario.windows)}])
    written.append("metrics.csv")
    result.to_csv(out / "signals.csv")
    written.append("signals.csv")
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        pa = None
    if pa is not None:
        table = pa.table({"time": result.time, **result.signals})
        atomic_write(out / "signals.parquet", lambda tmp: pq.write_table(table, tmp))
        written.append("signals.parquet")

    ctl = result.controller.upper()
    figs = {
        "reference.png": plots.fig_reference(result),
        "tracking_error.png": plots.fig_tracking_error(
            result, title=f"{scenario.name}: tracking error of {ctl}"),
        "control.png": plots.fig_control(result, title=f"{scenario.name}: control input of {ctl}"),
    }
    if any(k.startswith(("theta_hat[", "eta_hat[", "Theta_hat[")) for k in result.signals):
        labels = {f"theta_hat[{j}]": _label(nm) for j, nm in enumerate(scenario.theta_names)}
        figs["estimates.png"] = plots.fig_estimates(
            result, labels=labels, truth=scenario.truth(),
            title=f"{scenario.name}: parameter estimates of {ctl}")
    for name, fig in figs.items():
        plots.save(fig, out / name)
        written.append(name)
    return written


def run(args) -> int:
    t0 = time.perf_counter()
    scenario = load_scenario(args.file)
    out = ensure_writable_dir(args.out or Path("rabc-out") / scenario.name)
    loop = build_loop(scenario)
    result = simulate_scenario(scenario, loop, args)
    written = write_outputs(result, scenario, out)
    if getattr(args, "sample_time", None) is not None:  # beside the continuous run
        continuous = scenario.simulate(loop)
        plots.save(plots.fig_sampled_vs_continuous(result, continuous),
                   out / "sampled_vs_continuous.png")
        written.append("sampled_vs_continuous.png")
        print(f"continuous run: max|e| = {continuous.max_abs_error():.3e}")
    status = "ok" if result.success else f"FAILED: {result.message}"
    print(f"{scenario.name} {result.controller}: max|e| = {result.max_abs_error():.3e}, "
          f"{result.stats.nsteps} steps, {status}")
    print(f"wrote {', '.join(written)} to {out} in {time.perf_counter() - t0:.1f} s")
    if not result.success:
        print(f"rabc simulate: error: the run stopped early: {result.message}", file=sys.stderr)
        return 1
    return 0
