"""``rabc export-c``: write the controller step of a scenario as C99 source."""

from __future__ import annotations

import argparse

from .. import _validate as V
from ..deploy.checks import FORCE, check_horizon
from ..deploy.codegen import REALS, check_folder, export_c
from ..deploy.context import check_prefix
from ..deploy.observer import deploy_estimator
from ..design.discrete import METHODS, Discretisation
from ..errors import InputError, ParameterError
from ..estimation import build_estimator
from ..scenarios import load
from ..scenarios.measurement import _every_state as every_state
from ..scenarios.measurement import run_settings
from ..study import EXAMPLES
from ._exit import exit_statuses

__all__ = [
    "add_export_options",
    "add_parser",
    "cli_errors",
    "export_discretisation",
    "export_kwargs",
    "load_loop",
    "run",
    "ts_line",
]

PAPER = {"example1": 1, "example2": 2}


def load_loop(source: str, controller: str | None = None):
    """The closed loop of a scenario file or shipped scenario (``example1``, ``example2``).

    Returns ``(loop, label, sampled)``: ``sampled`` is the scenario's
    :class:`~rabc.SampledOptions` (its ``sample_time`` and ``method`` of ``[simulation]``), or
    ``None`` when it sets no sample time. ``controller`` picks another of the paper's
    controllers of a shipped example; a scenario file names its own in ``[controller]``.
    """
    if controller is not None:
        if source not in PAPER:
            raise InputError("--controller picks one of the paper's controllers of example1 "
                             "or example2; a scenario file names its own in [controller]")
        return EXAMPLES[PAPER[source]].loop(controller), source, None
    sc = load(source)
    return sc.loop(), sc.name, sc.sampled


def scenario_estimator(source: str, controller: str | None, law, Ts: float):
    """The estimator of a scenario file's ``[estimator]`` table in the deployed form, built at
    the export's sample time ``Ts`` (``None`` when the scenario has none)."""
    if controller is not None:
        return None
    sc = load(source)
    if sc.estimator is None or not sc.estimator.active:
        return None
    if sc.sampled.delay:
        raise ParameterError("delay", "the scenario's [simulation] delay and its estimator "
                                      "cannot be exported together: the exported estimator "
                                      "takes the command of the last sample as the one "
                                      "applied at once (remove delay = true to export "
                                      "it)")
    meas, opts = run_settings(sc)
    meas = meas or every_state(sc)
    est = build_estimator(law.system, meas, Ts, opts)
    return deploy_estimator(est, law, saturation=sc.sampled.saturation)


def export_discretisation(args, sampled) -> tuple[Discretisation, str]:
    """The export's :class:`Discretisation` and where its ``Ts`` came from, in words.

    ``--sample-time`` and ``--method`` override the scenario's ``sample_time`` and ``method``
    (``sampled``, or ``None`` for a scenario without a sample time); the defaults are
    :class:`Discretisation`'s.

    Examples
    --------
    >>> import argparse
    >>> from rabc import SampledOptions
    >>> a = argparse.Namespace(sample_time=None, method=None, no_guard=False)
    >>> export_discretisation(a, SampledOptions(Ts=0.1, method="rk4"))
    (Discretisation(Ts=0.1, method='rk4', guard=True), "the scenario file's sample_time")
    >>> a.sample_time = 0.02
    >>> export_discretisation(a, SampledOptions(Ts=0.1))[1]
    'the --sample-time option'
    >>> a.sample_time = None
    >>> export_discretisation(a, None)[1]
    "rabc's default: the scenario sets no sample_time"
    """
    if args.sample_time is not None:
        Ts, source = V.positive("--sample-time", args.sample_time), "the --sample-time option"
    elif sampled is not None:
        Ts, source = sampled.Ts, "the scenario file's sample_time"
    else:
        Ts, source = Discretisation.Ts, "rabc's default: the scenario sets no sample_time"
    method = args.method or (sampled.method if sampled is not None else Discretisation.method)
    return Discretisation(Ts=Ts, method=method, guard=not args.no_guard), source


def add_export_options(p: argparse.ArgumentParser) -> None:
    """The options ``export-c`` and ``export-fmu`` share."""
    p.add_argument("file", metavar="FILE", help="a scenario file, or example1 / example2")
    p.add_argument("--out", required=True, metavar="DIR", help="export folder")
    p.add_argument("--force", action="store_true",
                   help="write into a folder that exists and is not empty (export-c: also "
                        "write an export whose sampled loop diverges, with a warning)")
    p.add_argument("--controller", default=None,
                   help="which controller of the scenario (default: its RABC controller)")
    d = Discretisation()
    p.add_argument("--sample-time", type=float, default=None, metavar="TS",
                   help="sample period of the export (default: the scenario's sample_time, "
                        f"or {d.Ts:g} s when it sets none)")
    p.add_argument("--method", choices=METHODS, default=None,
                   help="discretisation of the adaptation laws (default: the scenario's "
                        f"method, or {d.method})")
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


def export_kwargs(args, with_loop: bool = False) -> tuple[object, dict]:
    """``(law, keyword arguments)`` of an export from the parsed options (with the closed loop
    as ``loop`` when ``with_loop``: ``export_c`` checks the export against it)."""
    if args.sample_time is not None:  # a bad option before the scenario is read
        V.positive("--sample-time", args.sample_time)
    try:  # and every argument of the export before anything is synthesised or compiled
        check_prefix(args.prefix)
        check_folder(args.out, args.force)
    except ParameterError as exc:
        raise cli_errors(exc, args.out) from None
    if getattr(args, "reference_period", None) is not None:
        V.positive("--reference-period", args.reference_period)
    loop, label, sampled = load_loop(args.file, args.controller)
    d, ts_source = export_discretisation(args, sampled)
    kw = dict(reference=None if args.reference_input else loop.reference, discretisation=d,
              ts_source=ts_source, real=args.real, prefix=args.prefix, force=args.force,
              title=label, report=not args.no_report)
    if loop.law.init is not None:  # the controller's start from the scenario's x(0)
        kw["xi0"] = loop.initial_state()[loop.plant.system.n:]
    est = scenario_estimator(args.file, args.controller, loop.law, d.Ts)
    if est is not None:
        kw["estimator"] = est
    if with_loop:
        kw["loop"] = loop
    return loop.law, kw


def ts_line(kw: dict) -> str:
    """The line that tells the user the export's sample period and where it came from."""
    d = kw["discretisation"]
    return f"sample time Ts = {d.Ts:g} s, from {kw['ts_source']}; method {d.method}"


def cli_errors(exc: ParameterError, out: str) -> ParameterError:
    """A library error in the command line's spelling."""
    if exc.name == "force":
        return ParameterError("--out", f"--out {out}: the folder exists and is not empty; "
                                       "choose another --out, or give --force to overwrite "
                                       "rabc's files in it (other files are left alone)")
    if exc.name == "prefix":
        return ParameterError("--prefix", f"--prefix: {exc}")
    if exc.name == "reference_period":
        return ParameterError("--reference-period", str(exc).replace(
            "reference_period needs the reference compiled into the step (not the reference "
            "as an input)", "--reference-period cannot be used with --reference-input")
            .replace("reference_period", "--reference-period"))
    return exc


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "export-c", help="write the controller step as C99 source",
        epilog=exit_statuses("the export was written"),
        description="Write C99 source and a header for one sample of the controller "
                    "(inputs t, x and the controller state; outputs v and the next state; "
                    "with the scenario's [estimator], the measured outputs in place of x and "
                    "the estimator inside), "
                    "and a reset that restarts it at a time origin, with an example loop at "
                    "the sample rate, a replay check, a step benchmark, a Makefile and a "
                    "README with the export's measured resources. The sample time is the "
                    "scenario's sample_time unless --sample-time is given.")
    add_export_options(p)
    p.add_argument("--reference-period", type=float, default=None, metavar="P",
                   help="a period of the scenario's reference (e.g. 6.283185307179586 for "
                        "sin(t)): the step evaluates the reference at fmod(t, P), so that its "
                        "sin/cos arguments stay within one period however long the board runs")
    return p


def run(args) -> int:
    law, kw = export_kwargs(args, with_loop=True)
    if args.reference_period is not None:
        kw["reference_period"] = args.reference_period
    print(ts_line(kw), flush=True)
    print(f"running the sampled loop over {check_horizon(kw['discretisation'].Ts):g} s to "
          "check the export", flush=True)
    if not args.no_report:
        print("compiling the export to measure its resources (--no-report skips this)",
              flush=True)
    try:
        files = export_c(law, args.out, **kw)
    except ParameterError as exc:
        raise cli_errors(exc, args.out) from None
    except InputError as exc:  # a diverging sampled loop: in the command line's spelling
        raise InputError(str(exc).replace(FORCE, "--force")) from None
    print(f"wrote {len(files)} files to {args.out} ({', '.join(f.name for f in files)}); "
          f"build with: make -C {args.out}")
    return 0
