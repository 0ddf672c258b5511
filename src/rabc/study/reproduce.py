"""The paper's comparative study (§IV): runs, metrics, figures and the report.

Example 1 compares RABC, RAC, ABC and AVSC; Example 2 compares RABC, RAC and RABC1. Every run
uses the paper's parameters; :func:`reproduce` writes ``fig1.png`` … ``fig9.png``,
``metrics.csv`` (one row per example × controller) and ``report.md`` into a folder.

The figures of each example are drawn by one function (:func:`figures_example1`,
:func:`figures_example2`, listed in :data:`FIGURES`); each returns file name → Figure, so
that further figures can be added next to them.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping, MutableMapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from .. import plots
from .._io import ensure_writable_dir
from ..analysis.outcome import Outcome, certified
from ..design.law import design_label
from ..errors import InputError
from ..simulation.closedloop import ClosedLoop
from ..simulation.metrics import write_metrics_csv
from ..simulation.options import SimOptions
from ..simulation.result import Result
from . import EXAMPLES
from .common import WINDOWS
from .report import Claim, figure_facts, paper_claims, write_report

if TYPE_CHECKING:  # (Matplotlib is imported when a figure is drawn)
    from matplotlib.figure import Figure

__all__ = [
    "FIGURES",
    "RHO1_FACTORS",
    "Study",
    "figures_example1",
    "figures_example2",
    "reproduce",
    "run_avsc_rho_sweep",
    "run_example",
    "write_metrics",
]

#: Multiples of the paper's ρ1 at which AVSC is re-run to test "the steady-state error is
#: dominated by ρ1" (the paper's ρ1 itself is the main run).
RHO1_FACTORS = (0.5, 2.0)


def run_example(example: int, controllers: Iterable[str] | None = None,
                progress: Callable[[str], None] | None = None, *,
                options: SimOptions | None = None, t_final: float | None = None,
                certificate: bool = True,
                loops: MutableMapping[str, ClosedLoop] | None = None) -> Mapping[str, Outcome]:
    """Simulate Example ``example`` (1 or 2) with each of its controllers, and certify them.

    The settings are the example's scenario file's (``[simulation]``) unless ``options`` is
    given. Returns controller name → :class:`~rabc.analysis.outcome.Outcome` (the Result
    and its certificate, or why none applies), in the paper's order. The loops are put in
    ``loops`` when one is given.

    Examples
    --------
    >>> res = run_example(1, ["rac"], t_final=1.0)
    >>> list(res), res["rac"].success, res["rac"].certificate.applies
    (['rac'], True, False)
    """
    if example not in EXAMPLES:
        raise InputError(f"example must be 1 or 2, got {example!r}")
    mod = EXAMPLES[example]
    available = mod.controllers()
    names = list(controllers or [c for c in mod.CONTROLLERS if c in available])
    opts = options if options is not None else mod.scenario().options
    t_final = mod.T_FINAL if t_final is None else t_final
    out = {}
    for name in names:
        if progress:
            progress(f"Example {example}: {design_label(name)}")
        loop = mod.loop(name)
        if loops is not None:
            loops[name] = loop
        out[name] = certified(loop, loop.simulate(t_final, options=opts), certificate)
    return out


def run_avsc_rho_sweep(factors: Iterable[float] = RHO1_FACTORS,
                       options: SimOptions | None = None) -> Mapping[float, Result]:
    """AVSC of Example 1 re-run with ``ρ1`` scaled by each factor: ρ1 → :class:`Result`.

    One built loop serves every run (``ρ1`` is an input of it); nothing else changes.
    """
    example1 = EXAMPLES[1]
    loop = example1.loop("avsc")
    rho0 = float(loop.law.params.defaults["rho1"][0])
    opts = options if options is not None else example1.scenario().options
    out = {}
    for fac in factors:
        rho = rho0 * float(fac)
        out[rho] = loop.simulate(example1.T_FINAL, params={"rho1": rho}, options=opts)
    return out


def figures_example1(runs: Mapping[str, Outcome]) -> Mapping[str, Figure]:
    """Figs. 1–5 of Example 1 from its runs (``rabc``, ``rac``, ``abc``, ``avsc``)."""
    res = {c: o.result for c, o in runs.items()}
    r = res["rabc"]
    order = [res[c] for c in ("rabc", "rac", "abc", "avsc") if c in res]
    return {
        "fig1.png": plots.fig_reference(r, title="Fig. 1 — the desired trajectory"),
        "fig2.png": plots.fig_error_panels(
            order, title="Fig. 2 — Example 1: tracking errors of the four controllers"),
        "fig3.png": plots.fig_tracking_error(
            order, window=(70.0, 80.0), log_panel=True,
            title="Fig. 3 — Example 1: tracking errors during the last 10 s"),
        "fig4.png": plots.fig_estimates(
            r, names=["eta_hat[0]", "theta_hat[0]", "Theta_hat[0]"],
            aliases={"theta_hat[0]": r"$\hat a$", "eta_hat[0]": r"$\hat b_r$"},
            truth={"theta_hat[0]": 1.0, "eta_hat[0]": 1.0},
            title="Fig. 4 — Example 1: parameter estimation of RABC"),
        "fig5.png": plots.fig_control(r, title="Fig. 5 — Example 1: control input of RABC"),
        **_certificate_figure(runs["rabc"], "certificate_example1.png"),
    }


def figures_example2(runs: Mapping[str, Outcome]) -> Mapping[str, Figure]:
    """Figs. 6–9 of Example 2 from its runs (``rabc``, ``rac``, ``rabc1``)."""
    res = {c: o.result for c, o in runs.items()}
    r = res["rabc"]
    figs = {}
    if "rac" in res:
        figs["fig6.png"] = plots.fig_error_zoom(
            res["rac"], zoom=(50.0, 80.0), title="Fig. 6 — Example 2: tracking error of RAC")
    if "rabc1" in res:
        figs["fig7.png"] = plots.fig_error_zoom(
            [r, res["rabc1"]], zoom=(50.0, 80.0),
            title="Fig. 7 — Example 2: RABC (with inverse) and RABC1 (without)")
    figs["fig8.png"] = plots.fig_estimates(
        r, names=["eta_hat[0]", "eta_hat[1]", "theta_hat[0]", "Theta_hat[0]", "Theta_hat[1]"],
        aliases={"theta_hat[0]": r"$\hat\sigma$", "eta_hat[0]": r"$\widehat{m_r b_r}$",
                 "eta_hat[1]": r"$\widehat{m_l b_l}$"},
        truth={"theta_hat[0]": 3.0, "eta_hat[0]": 5.0, "eta_hat[1]": -3.0},
        title="Fig. 8 — Example 2: parameter estimation of RABC")
    figs["fig9.png"] = plots.fig_control(r, title="Fig. 9 — Example 2: control input of RABC")
    figs.update(_certificate_figure(runs["rabc"], "certificate_example2.png"))
    return figs


def _certificate_figure(run: Outcome, name: str) -> dict[str, Figure]:
    """V(t) against the bounds of Theorem 1, for a run that has a certificate."""
    cert = run.certificate
    if cert is None or not cert.applies:
        return {}
    return {name: plots.fig_certificate(run.result, cert)}


def write_metrics(path: Path, runs: Mapping[int, Mapping[str, Outcome]]) -> None:
    """``metrics.csv``: one row per example and controller, the labels, then the metrics
    with the paper's time windows."""
    pairs = [({"example": f"example{ex}", "controller": name}, o.metrics(WINDOWS))
             for ex, res in runs.items() for name, o in res.items()]
    write_metrics_csv(path, [m for _, m in pairs], [lab for lab, _ in pairs])


def certify_cases(out: str | Path, progress: Callable[[str], None] | None = None
                  ) -> Mapping[str, tuple[ClosedLoop, Outcome]]:
    """Run the certification cases (:mod:`rabc.study.certification`), certify each run and
    write ``certification.csv`` into ``out``: one row per design, its metrics (the
    certificate's columns among them).

    They are not part of the paper's study: ``metrics.csv`` and ``report.md`` do not change.
    """
    from . import certification

    out = ensure_writable_dir(out)
    runs = {}
    for name in certification.CONTROLLERS:
        if progress:
            progress(f"certification case: {name}")
        loop = certification.loop_for(name)
        runs[name] = (loop, certified(loop, loop.simulate(certification.T_FINAL)))
    write_metrics_csv(out / "certification.csv", [o.metrics() for _, o in runs.values()],
                      [{"case": "certification", "controller": nm} for nm in runs])
    return runs


#: example → function drawing its figures from its runs
FIGURES: dict[int, Callable[[Mapping[str, Outcome]], Mapping[str, Figure]]] = {
    1: figures_example1,
    2: figures_example2,
}


@dataclass
class Study:
    """What :func:`reproduce` ran and wrote.

    Attributes
    ----------
    runs : mapping
        example → controller name → :class:`~rabc.analysis.outcome.Outcome` (the rows of
        ``metrics.csv``).
    avsc_sweep : dict
        ρ1 → AVSC :class:`Result` of Example 1 at the other values of ρ1.
    figures : dict
        example → file names written.
    wall_s : float
        Wall time of the runs and figures.
    out : Path
        The output folder.
    loops : dict
        example → controller name → the :class:`ClosedLoop` of each run.
    """

    runs: Mapping[int, Mapping[str, Outcome]]
    avsc_sweep: Mapping[float, Result] = field(default_factory=dict)
    figures: Mapping[int, list[str]] = field(default_factory=dict)
    wall_s: float = 0.0
    out: Path | None = None
    loops: Mapping[int, Mapping[str, ClosedLoop]] = field(default_factory=dict)

    def claims(self) -> list[Claim]:
        """The paper's claims checked against these runs
        (:func:`rabc.study.report.paper_claims`)."""
        return paper_claims(self.runs, self.avsc_sweep)

    def checks(self) -> list[Claim]:
        """Every check of the report: the claims, then the figures' facts
        (:func:`rabc.study.report.figure_facts`)."""
        return self.claims() + figure_facts(self.runs)


def reproduce(out: str | Path = "rabc-out", examples: Iterable[int] = (1, 2),
              progress: Callable[[str], None] | None = None,
              report: bool = True) -> Study:
    """Run the study and write the figures, ``metrics.csv`` and ``report.md`` into ``out``."""
    examples = list(examples)
    bad = [e for e in examples if e not in EXAMPLES]
    if bad:
        raise InputError(f"examples must be 1 and/or 2, got {bad[0]!r}")
    out = ensure_writable_dir(out)
    t0 = time.perf_counter()
    loops: dict[int, dict[str, ClosedLoop]] = {ex: {} for ex in examples}
    results: dict[int, Mapping[str, Outcome]] = {
        ex: run_example(ex, progress=progress, loops=loops[ex]) for ex in examples}
    sweep = {}
    if 1 in results and "avsc" in results[1]:
        if progress:
            progress("Example 1: AVSC at other values of rho1")
        sweep = run_avsc_rho_sweep()
    figures: dict[int, list[str]] = {}
    for ex, res in results.items():
        if progress:
            progress(f"Example {ex}: figures")
        figures[ex] = []
        for name, fig in FIGURES[ex](res).items():
            plots.save(fig, out / name)
            figures[ex].append(name)
    write_metrics(out / "metrics.csv", results)
    study = Study(results, sweep, figures, time.perf_counter() - t0, out, loops)
    if report:
        write_report(out / "report.md", results, figures=figures, avsc_sweep=sweep,
                     wall_s=study.wall_s)
    return study
