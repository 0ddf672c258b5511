"""A campaign's summary (``summary.md``) and figures, rebuilt from its store alone."""

from __future__ import annotations

import multiprocessing
import sys
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from .. import plots
from .._io import atomic_write_text
from ..analysis.health import WARNING_KINDS, count_warnings, health_warnings
from ..design.law import design_label
from ..design.registry import controller_type
from .definition import CampaignDef
from .record import RunStatus
from .store import STORE_NAME, Store

__all__ = ["rebuild_report", "write_report"]

_PCT = (0, 5, 25, 50, 75, 95, 100)


def _label(kind) -> str:
    """A controller type as written in a file (any spelling), as reports show it."""
    return design_label(controller_type(kind) or str(kind))


def rebuild_report(out: str | Path) -> list[str]:
    """Rebuild ``summary.md`` and the figures of the campaign in ``out`` from its store."""
    store = Store(out, readonly=True)
    try:
        return write_report(store, Path(out))
    finally:
        store.close()


def write_report(store: Store, out: Path) -> list[str]:
    """Write ``summary.md`` and the figures of the campaign in ``store`` into ``out``."""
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
    if M:
        varying = {k: v for k, v in M.items() if np.nanmax(v) > np.nanmin(v)}
        jobs = [("histograms.png", "fig_campaign_histograms", (varying or M,))]
        md += ["", "## Figures", "", "![Histograms of the metrics](histograms.png)"]
        for k in dict.fromkeys([rank_by, "rms_error", "max_abs_v"]):
            if k in M and params:
                fname = f"scatter_{k}.png"
                jobs.append((fname, "fig_campaign_scatter", (X, M[k], k)))
                md.append(f"![{k} against each drawn parameter]({fname})")
        _draw(jobs, out)
        files += [name for name, _, _ in jobs]
    md += ["", f"Rebuild with `rabc campaign-report {out}`; every run is in `{STORE_NAME}`.", ""]
    atomic_write_text(out / "summary.md", "\n".join(md))
    return ["summary.md", *files]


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
