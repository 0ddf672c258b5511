"""A campaign's summary (``summary.md``), its figures and its page (``report.html``), rebuilt
from its store alone.

With ``[acceptance]`` criteria, both say how many runs pass, per criterion and overall, with
a 95 % Wilson interval, and list the runs furthest from passing; the page shows a histogram
of each criterion with its limit, the worst runs' tracking error and command (simulated
again from their drawn values), and the drawn parameters coloured by pass or fail.
"""

from __future__ import annotations

import multiprocessing
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .. import plots
from .._io import atomic_write_text
from ..analysis.acceptance import Acceptance, excess, pass_shares
from ..analysis.health import WARNING_KINDS, count_warnings, health_warnings
from ..design.law import design_label
from ..design.registry import controller_type
from ..scenarios import ScenarioRunner
from ..scenarios.files import from_merged
from .definition import CampaignDef
from .html import HtmlPage, write_html
from .record import RunRecord, RunStatus
from .store import STORE_NAME, Store
from .worker import noise_seed

__all__ = ["rebuild_report", "write_report"]

_PCT = (0, 5, 25, 50, 75, 95, 100)
#: Runs listed as the worst, and those of them whose time histories the page shows.
WORST, WORST_PLOTTED = 10, 3


def _label(kind) -> str:
    """A controller type as written in a file (any spelling), as reports show it."""
    return design_label(controller_type(kind) or str(kind))


def rebuild_report(out: str | Path) -> list[str]:
    """Rebuild ``summary.md``, the figures and ``report.html`` of the campaign in ``out``
    from its store."""
    store = Store(out, readonly=True)
    try:
        return write_report(store, Path(out))
    finally:
        store.close()


def write_report(store: Store, out: Path, scenario=None, options=None) -> list[str]:
    """Write ``summary.md``, the figures and ``report.html`` of the campaign in ``store``
    into ``out``. The worst runs are simulated again for the page: with ``scenario`` and
    ``options`` (those of the campaign, whose loop is then built already) or, by default,
    from the scenario the store holds."""
    meta = store.meta()
    rows = store.rows()
    definition = meta.get("definition", {})
    camp = CampaignDef.from_json(definition.get("campaign", {}))
    params = list(camp.parameters)
    rank_by = camp.rank_by
    scen = definition.get("scenario", {})
    ok = [r for r in rows if r.ok]
    bad = [r for r in rows if not r.ok]
    counts = {st.value: sum(r.status is st for r in rows) for st in RunStatus}
    names = [k for k, v in (ok[0].metrics.columns() if ok else [])
             if k not in ("success", "t_final") and isinstance(v, (int, float))]
    M = {k: np.array([r.metrics.column(k) for r in ok], dtype=float) for k in names}
    M = {k: v for k, v in M.items() if np.isfinite(v).any()}
    X = {p: np.array([r.drawn.get(p, np.nan) for r in ok], dtype=float) for p in params}

    md = [f"# Campaign: {scen.get('name', out.name)}", ""]
    if scen.get("description"):
        md += [scen["description"], ""]
    walls = [r.wall_s for r in rows if r.wall_s]
    md += [f"- runs: {len(rows)} of {camp.total} in the store "
           f"({counts['ok']} ok, {counts['failed']} failed, {counts['error']} errors)",
           f"- seed: {camp.seed}; controller: "
           f"{_label(scen.get('controller', {}).get('type', '?'))}; t_final = "
           f"{scen.get('simulation', {}).get('t_final')} s; output grid dt = "
           f"{camp.dt or scen.get('simulation', {}).get('dt', 0.01)} s",
           f"- simulation time per run: mean {np.mean(walls):.3f} s, max {np.max(walls):.3f} s"
           if walls else "- simulation time per run: -",
           "", "## Drawn parameters", "", "| parameter | distribution |", "|---|---|"]
    for p, dist in camp.parameters.items():
        md.append(f"| `{p}` | {dist.describe()} |")
    md += ["", f"## Metrics over the {len(ok)} runs that reached t_final", ""]
    if M:
        md += ["| metric | mean | " + " | ".join(f"p{q}" for q in _PCT) + " |",
               "|---|---|" + "---|" * len(_PCT)]
        for k, v in M.items():
            v = v[np.isfinite(v)]
            pct = np.percentile(v, _PCT)
            md.append(f"| {k} | {_g(np.mean(v))} | " + " | ".join(_g(x) for x in pct) + " |")
    else:
        md.append("No run reached t_final.")
    md += _warnings(ok)
    files = []
    if rank_by in M and ok:
        order = np.argsort(-np.nan_to_num(M[rank_by], nan=-np.inf))[:10]
        md += ["", f"## The {len(order)} worst runs by {rank_by}", "",
               f"| run | {rank_by} | " + " | ".join(f"`{p}`" for p in params) + " |",
               "|---|---|" + "---|" * len(params)]
        for j in order:
            r = ok[int(j)]
            md.append(f"| {r.idx} | {_g(M[rank_by][j])} | "
                      + " | ".join(_g(r.drawn.get(p, float("nan"))) for p in params) + " |")
    criteria = _criteria(rows)
    if criteria:
        md += ["", *_acceptance_md(criteria, rows, params)]
    if bad:
        md += ["", f"## Runs that failed ({len(bad)})", "",
               "| run | status | message | " + " | ".join(f"`{p}`" for p in params) + " |",
               "|---|---|---|" + "---|" * len(params)]
        for r in bad[:20]:
            msg = r.message.replace("|", "/")[:160]
            md.append(f"| {r.idx} | {r.status.value} | {msg} | "
                      + " | ".join(_g(r.drawn.get(p, float("nan"))) for p in params) + " |")
        if len(bad) > 20:
            md.append(f"| … | | {len(bad) - 20} more in {STORE_NAME} | |")
    jobs: list[tuple] = []
    if M:
        varying = {k: v for k, v in M.items() if np.nanmax(v) > np.nanmin(v)}
        jobs.append(("histograms.png", "fig_campaign_histograms", (varying or M,)))
        md += ["", "## Figures", "", "![Histograms of the metrics](histograms.png)"]
        for k in dict.fromkeys([rank_by, "rms_error", "max_abs_v"]):
            if k in M and params:
                fname = f"scatter_{k}.png"
                jobs.append((fname, "fig_campaign_scatter", (X, M[k], k)))
                md.append(f"![{k} against each drawn parameter]({fname})")
    page, page_jobs = _page(md[0][2:], scen, rows, criteria, camp, M, scenario, options,
                            definition)
    jobs += page_jobs
    _draw(jobs, out)
    files += [name for name, _, _ in jobs]
    md += ["", "The same as one page, with the acceptance figures and the worst runs' time "
           "histories: [report.html](report.html).",
           "", f"Rebuild with `rabc campaign-report {out}`; every run is in `{STORE_NAME}`.", ""]
    atomic_write_text(out / "summary.md", "\n".join(md))
    for _, parts in page.sections:  # the page's figures, drawn with the others, go inside it
        for k, part in enumerate(parts):
            if part[0] == "figure":
                parts[k] = ("figure", (out / part[1]).read_bytes(), part[2])
    write_html(page, out / "report.html")
    return ["summary.md", *files, "report.html"]


def _criteria(rows: list[RunRecord]) -> Acceptance | None:
    """The ``[acceptance]`` criteria the runs were checked against (``None``: there were
    none)."""
    for r in rows:
        if r.acceptance is not None:
            return Acceptance(tuple(c.criterion for c in r.acceptance.results))
    return None


def _worst(criteria: Acceptance | None, rows: list[RunRecord], rank_by: str) -> list[RunRecord]:
    """The runs furthest from passing (:func:`~rabc.analysis.acceptance.excess`); without
    criteria, the runs that failed, then those with the largest ``rank_by``."""
    if criteria:
        return sorted(rows, key=lambda r: (-excess(r.acceptance), r.idx))[:WORST]

    def key(r):
        v = r.metrics.column(rank_by) if r.ok and r.metrics is not None else None
        return (r.ok, -(float(v) if isinstance(v, (int, float)) and np.isfinite(v)
                        else -np.inf), r.idx)

    return sorted(rows, key=key)[:WORST]


def _failures(r: RunRecord, criteria: Acceptance | None, rank_by: str) -> str:
    """How a run fails its criteria, in words (without criteria: its status and ``rank_by``)."""
    if not criteria or r.acceptance is None:
        v = r.metrics.column(rank_by) if r.metrics is not None else None
        return r.status.value + (f", {rank_by} = {v:.3g}" if isinstance(v, float) else "")
    return ", ".join(f"{c.criterion.label} = {c.value:.3g} ({c.criterion.limit})"
                     for c in r.acceptance.failures()) or "passes"


def _values(r: RunRecord, k: int) -> str:
    if r.acceptance is None:
        return "—"
    return _g(r.acceptance.results[k].value)


def _acceptance_md(criteria: Acceptance, rows: list[RunRecord], params: list[str]
                   ) -> list[str]:
    total, each = pass_shares(criteria, [r.acceptance for r in rows])
    md = ["## Acceptance", "", f"**{total.line()}** (a run passes when it reached t_final "
          "and meets every criterion; the interval is Wilson's).", "",
          "| criterion | limit | runs that meet it | share | 95 % interval |",
          "|---|---|---|---|---|"]
    for c, sh in zip(criteria.criteria, each, strict=True):
        lo, hi = sh.interval
        md.append(f"| {c.label} | {c.limit} | {sh.passed} of {sh.n} | {100 * sh.share:.3g} % "
                  f"| {100 * lo:.3g} – {100 * hi:.3g} % |")
    md += ["", "![Each criterion over the runs](acceptance.png)", "",
           "![The drawn parameters, by pass or fail](draws.png)"]
    worst = _worst(criteria, rows, "")
    md += ["", f"### The {len(worst)} runs furthest from passing", "",
           "| run | passes | " + " | ".join(criteria.labels) + " | "
           + " | ".join(f"`{p}`" for p in params) + " |",
           "|---|---|" + "---|" * (len(criteria.criteria) + len(params))]
    for r in worst:
        ok = "yes" if r.acceptance is not None and r.acceptance.passed else "no"
        md.append(f"| {r.idx} | {ok} | "
                  + " | ".join(_values(r, k) for k in range(len(criteria.criteria))) + " | "
                  + " | ".join(_g(r.drawn.get(p, float("nan"))) for p in params) + " |")
    return md


def _rerun(rows: list[RunRecord], camp: CampaignDef, scenario, options, definition) -> list:
    """The Results of ``rows``, simulated again from their drawn values (the same runs: the
    campaign's output grid and, for a sampled-data run, its measurement noise)."""
    from .worker import runner

    if scenario is None:
        scenario = from_merged(definition.get("scenario", {}), "the campaign's store")
    if options is None:
        options = scenario.options.replace(**({"dt": camp.dt} if camp.dt else {}))
    if scenario.sampled is None:
        run = runner(scenario, options)
    else:
        run = ScenarioRunner(scenario, options=options, certificate=False)
    out = []
    for r in rows:
        seed = noise_seed(scenario, r.idx) if run.sampled is not None else None
        out.append(run.run(r.drawn, seed=seed).result)
    return out


def _page(title: str, scen: dict, rows: list[RunRecord], criteria: Acceptance | None,
          camp: CampaignDef, M: dict, scenario, options, definition
          ) -> tuple[HtmlPage, list[tuple]]:
    """The page, its figures named by their files, and the jobs that draw them
    (:func:`_draw`)."""
    jobs: list[tuple] = []
    params = list(camp.parameters)
    ok = [r for r in rows if r.ok]
    page = HtmlPage(title, [scen["description"]] if scen.get("description") else [])
    counts = {st.value: sum(r.status is st for r in rows) for st in RunStatus}
    page.intro.append(f"{len(rows)} of {camp.total} runs in the store: {counts['ok']} reached "
                      f"t_final, {counts['failed']} stopped early, {counts['error']} could not "
                      f"be made. Controller {_label(scen.get('controller', {}).get('type', '?'))}, "
                      f"t_final = {scen.get('simulation', {}).get('t_final')} s, seed "
                      f"{camp.seed}.")
    sec = page.section("Acceptance" if criteria else "Runs that reached t_final")
    if criteria:
        results = [r.acceptance for r in rows]
        total, each = pass_shares(criteria, results)
        sec.append(("share", total.line(), total.passed == total.n))
        sec.append(("p", "A run passes when it reached t_final and meets every criterion of "
                         "[acceptance]; the intervals are 95 % Wilson score intervals."))
        sec.append(("table", ["criterion", "limit", "runs that meet it", "share",
                              "95 % interval"],
                    [[c.label, c.limit, f"{sh.passed} of {sh.n}", f"{100 * sh.share:.3g} %",
                      f"{100 * sh.interval[0]:.3g} – {100 * sh.interval[1]:.3g} %"]
                     for c, sh in zip(criteria.criteria, each, strict=True)]))
        values = {c.label: np.array([r.results[k].value if r is not None else np.nan
                                     for r in results]) for k, c in enumerate(criteria.criteria)}
        limits = {c.label: (c.min, c.max) for c in criteria.criteria}
        jobs.append(("acceptance.png", "fig_acceptance_histograms", (values, limits)))
        sec.append(("figure", "acceptance.png",
                    "Each criterion's values over the runs; the red line is its limit."))
        passed = [r.acceptance is not None and r.acceptance.passed for r in rows]
        legend = ("passes every criterion", "fails")
    else:
        sec.append(("share", f"{len(ok)} of {len(rows)} runs reached t_final",
                    len(ok) == len(rows)))
        sec.append(("p", "The scenario has no [acceptance] table: a run passes when it "
                         "reaches t_final."))
        if M:
            sec.append(("figure", "histograms.png",
                        "The distribution of each metric over the runs that reached t_final."))
        passed = [r.ok for r in rows]
        legend = ("reached t_final", "stopped early or not made")
    worst = _worst(criteria, rows, camp.rank_by)
    sec = page.section("The worst runs")
    how = ("furthest from passing: the largest excess of a value over its limit, relative to "
           "the limit" if criteria else f"the runs that stopped early, then by {camp.rank_by}")
    sec.append(("p", f"The {len(worst)} runs {how}."))
    head = ["run", "status"] + (criteria.labels if criteria else [camp.rank_by]) + params
    table = []
    for r in worst:
        vals = ([_values(r, k) for k in range(len(criteria.criteria))] if criteria
                else [_g(float(v)) if r.metrics is not None and isinstance(
                    v := r.metrics.column(camp.rank_by), (int, float)) else "—"])
        status = (("passes" if r.acceptance is not None and r.acceptance.passed else "fails")
                  if criteria else r.status.value)
        table.append([r.idx, status, *vals, *(_g(r.drawn.get(p, np.nan)) for p in params)])
    sec.append(("table", head, table))
    shown = [r for r in worst if r.status is not RunStatus.ERROR][:WORST_PLOTTED]
    try:
        results = _rerun(shown, camp, scenario, options, definition) if shown else []
    except (ValueError, TypeError) as exc:  # a store whose scenario this rabc refuses
        sec.append(("p", f"The worst runs could not be simulated again: {exc}"))
        shown = []
    if shown:
        labels = [f"run {r.idx}: " + _failures(r, criteria, camp.rank_by) for r in shown]
        jobs.append(("worst_runs.png", "fig_runs_error_command",
                     (results, labels, f"The {len(shown)} worst runs")))
        sec.append(("figure", "worst_runs.png",
                    "Tracking error and command of the worst runs, simulated again from their "
                    "drawn values."))
    if params and rows:
        drawn = {p: np.array([r.drawn.get(p, np.nan) for r in rows], dtype=float)
                 for p in params}
        sec = page.section("The drawn parameters")
        jobs.append(("draws.png", "fig_draws_pass_fail", (drawn, passed, legend)))
        sec.append(("figure", "draws.png",
                    "Each run's drawn parameters, green where it passes, red where it fails."))
    return page, jobs


def _warnings(ok: list) -> list[str]:
    """The health warnings' section: the runs with each kind, and a few of each."""
    warned = [(r, health_warnings(dict(r.metrics.columns()))) for r in ok]
    counts = count_warnings(w for _, w in warned)
    md = ["", "## Health warnings", ""]
    if not counts["any"]:
        return md + [f"None of the {len(ok)} runs that reached t_final has one."]
    md += [f"{counts['any']} of the {len(ok)} runs that reached t_final have one.", "",
           "| warning | runs | e.g. |", "|---|---|---|"]
    for kind in WARNING_KINDS:
        if counts[kind]:
            first = next((r, w) for r, ws in warned for w in ws if w.kind == kind)
            md.append(f"| {kind.replace('_', ' ')} | {counts[kind]} | run {first[0].idx}: "
                      f"{first[1].message} |")
    return md


def _draw_one(name: str, fig: str, args: tuple, out: Path) -> None:
    plots.save(getattr(plots, fig)(*args), out / name, tight=False)


def _draw(jobs: list, out: Path) -> None:
    """Draw and save the figures, two at a time in forked processes where that is possible
    (each figure is independent; drawing is most of the report's time)."""
    if len(jobs) > 1 and sys.platform.startswith("linux") and threading.active_count() == 1:
        ctx = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as ex:
            for fut in [ex.submit(_draw_one, *job, out) for job in jobs]:
                fut.result()
        return
    for job in jobs:
        _draw_one(*job, out)


def _g(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.4g}"
