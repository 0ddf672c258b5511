"""Which uncertainty drives a metric: Sobol indices over a scenario's uncertain parameters.

The parameters are the file's ``[campaign.parameters]`` (with their distributions), or the
controller fields of its ``[tune.parameters]`` (uniform on their scale within their boxes).
Saltelli's scheme (SALib's Sobol sequence) gives ``N (d + 2)`` points of the unit cube; each
column is mapped through its distribution's inverse CDF, so the indices are those of the
file's own distributions. A sampled-data scenario's runs all get the same measurement noise
(the file's ``noise_seed``). Every run goes through the campaign backends into
``sensitivity.sqlite`` (resumable); SALib computes the first-order and total indices with
bootstrap confidence intervals. With an ``[acceptance]`` table, the output ``acceptance``
is pass or fail (1 or 0) of each run: its indices say which parameters decide whether a run
passes (a run that stops early fails; with that output alone, such runs are kept).
"""

from __future__ import annotations

import hashlib
import json
import math
import statistics
import sys
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .. import plots
from .._io import atomic_write_text, ensure_writable_dir
from ..campaign.backends import Backend
from ..campaign.definition import Distribution, campaign_def, metric_names
from ..campaign.record import RunRecord
from ..campaign.runner import execute
from ..campaign.store import Store
from ..errors import ParameterError
from ..scenarios import Scenario
from .definition import tune_def

__all__ = [
    "DEFAULT_METRICS",
    "PASS_FAIL",
    "STORE_NAME",
    "SensitivityResult",
    "run_sensitivity",
    "write_sensitivity_report",
]

STORE_NAME = "sensitivity.sqlite"
DEFAULT_METRICS = ("iae", "max_abs_error_50_80")
#: The output that is a run's pass (1) or fail (0) of the scenario's ``[acceptance]``.
PASS_FAIL = "acceptance"


@dataclass
class SensitivityResult:
    """Sobol indices of each metric: ``indices[metric][parameter] = {S1, S1_conf, ST,
    ST_conf}``; ``ranking[metric]`` the parameters by total index, largest first."""

    out: Path
    parameters: list[str]
    metrics: list[str]
    samples: int
    runs: int
    ran: int
    indices: Mapping[str, Mapping[str, Mapping[str, float]]] = field(default_factory=dict)
    ranking: Mapping[str, list[str]] = field(default_factory=dict)
    spread: Mapping[str, Mapping[str, float]] = field(default_factory=dict)  # 5/50/90/95 %
    wall_s: float = 0.0


def _columns(scenario: Scenario, of: str) -> Mapping[str, Distribution]:
    """Each parameter's distribution: the campaign's, or uniform in a tuned field's box on
    its scale."""
    if of == "tune":
        td = tune_def(scenario)
        return {p.path: Distribution("loguniform" if p.scale == "log" else "uniform",
                                     {"low": p.low, "high": p.high}) for p in td.parameters}
    cd = campaign_def(scenario)
    out = {}
    for path, d in cd.parameters.items():
        if d.kind in ("choice", "grid"):
            raise ParameterError("parameters", f"{path}: a {d.kind} parameter takes discrete "
                                               "values; Sobol indices need continuous ones "
                                               "(uniform, loguniform or normal)")
        out[path] = d
    return out


def _from_unit(d: Distribution, u: np.ndarray) -> np.ndarray:
    a = d.args
    if d.kind == "uniform":
        return a["low"] + u * (a["high"] - a["low"])
    if d.kind == "loguniform":
        return np.exp(math.log(a["low"]) + u * (math.log(a["high"]) - math.log(a["low"])))
    nd = statistics.NormalDist(a["mean"], a["std"])
    x = np.array([nd.inv_cdf(min(max(v, 1e-12), 1 - 1e-12)) for v in u])
    return np.clip(x, *a["clip"]) if "clip" in a else x


def run_sensitivity(scenario: Scenario, out: str | Path, *,
                    metrics: tuple[str, ...] | None = None, samples: int = 512,
                    of: str = "campaign", seed: int | None = None,
                    backend: Backend | None = None, compiled: bool | None = None,
                    progress: bool = True) -> SensitivityResult:
    """Sobol indices of ``metrics`` with respect to the scenario's uncertain parameters.

    Parameters
    ----------
    scenario : Scenario
    out : path
        Output folder (the store ``sensitivity.sqlite``; the report).
    metrics : tuple of str
        Per-run metrics (default: IAE and max |e| over [50, 80] s, where the scenario has
        that window), or :data:`PASS_FAIL`, the run's pass (1) or fail (0) of the scenario's
        ``[acceptance]``.
    samples : int
        ``N`` of Saltelli's scheme, a power of 2 (``N (d + 2)`` runs for ``d`` parameters).
    of : {"campaign", "tune"}
        The parameters: ``[campaign.parameters]`` or ``[tune.parameters]``.
    seed : int, optional
        Seed of the scrambled Sobol sequence and of the bootstrap (default: the campaign's).
    backend : Backend, optional
        Where the runs execute, as for :func:`rabc.run_campaign`.

    Returns
    -------
    SensitivityResult
    """
    from SALib.analyze import sobol as analyze  # an optional dependency: rabc[tune]
    from SALib.sample import sobol as sample

    t0 = time.perf_counter()
    if of not in ("campaign", "tune"):
        raise ParameterError("of", f"of must be 'campaign' or 'tune', got {of!r}")
    if samples < 8 or samples & (samples - 1):
        raise ParameterError("samples", f"samples must be a power of 2, at least 8, got "
                                        f"{samples}")
    cols = _columns(scenario, of)
    names = metric_names(scenario) + ([PASS_FAIL] if scenario.acceptance else [])
    metrics = tuple(metrics or [m for m in DEFAULT_METRICS if m in names])
    bad = [m for m in metrics if m not in names]
    if bad:
        hint = (f"; the output {PASS_FAIL!r} needs an [acceptance] table in the scenario"
                if bad[0] == PASS_FAIL else "")
        raise ParameterError("metrics", f"unknown metric {bad[0]!r}; the metrics are "
                                        f"{', '.join(names)}{hint}")
    seed = campaign_def(scenario).seed if seed is None else int(seed)
    params = list(cols)
    problem = {"num_vars": len(params), "names": params, "bounds": [[0.0, 1.0]] * len(params)}
    U = sample.sample(problem, samples, calc_second_order=False, seed=seed)
    X = np.column_stack([_from_unit(cols[p], U[:, j]) for j, p in enumerate(params)])
    design = [{p: float(x) for p, x in zip(params, row, strict=True)} for row in X]

    out = ensure_writable_dir(out)
    store = Store(out, name=STORE_NAME, lock=True)
    ran = 0
    try:
        definition = {"scenario": scenario.fingerprint(), "of": of, "samples": samples,
                      "seed": seed, "parameters": params}
        key = hashlib.sha256(json.dumps(definition, sort_keys=True).encode()).hexdigest()
        store.claim(key, definition)
        have = {r.idx: r for r in store.rows()}
        # a sampled-data run: the same measurement noise for every point, so that the indices
        # are those of the parameters alone
        noise = () if scenario.sampled is None else (int(scenario.sampled.seed or 0),)
        pending = [(i, v, *noise) for i, v in enumerate(design) if i not in have]
        options = scenario.options.replace(compiled=compiled) if compiled is not None \
            else scenario.options
        if pending:
            from tqdm.auto import tqdm

            tqdm.monitor_interval = 0
            bar = tqdm(total=len(design), initial=len(design) - len(pending), unit="run",
                       desc="sensitivity", file=sys.stderr, disable=not progress)

            def record(run: RunRecord) -> None:
                nonlocal ran
                store.put(run)
                have[run.idx] = run
                ran += 1
                bar.update(1)

            try:
                execute(scenario, options, pending, record, backend)
            finally:
                bar.close()
    finally:
        store.close()

    rows = [have[i] for i in range(len(design))]
    failed = [r for r in rows if not r.ok]
    if failed and set(metrics) != {PASS_FAIL}:
        raise ParameterError("parameters", f"{len(failed)} of {len(rows)} runs did not reach "
                                           f"t_final (e.g. run {failed[0].idx}: "
                                           f"{failed[0].message}); Sobol indices need "
                                           "every run")
    indices, ranking, spread = {}, {}, {}
    for m in metrics:
        Y = np.array([_output(r, m) for r in rows])
        Si = analyze.analyze(problem, Y, calc_second_order=False, seed=seed)
        indices[m] = {p: {k: float(Si[k][j]) for k in ("S1", "S1_conf", "ST", "ST_conf")}
                      for j, p in enumerate(params)}
        ranking[m] = sorted(params, key=lambda p, ix=indices[m]: -ix[p]["ST"])
        spread[m] = {f"q{q}": float(np.quantile(Y, q / 100)) for q in (5, 50, 90, 95)}
    res = SensitivityResult(Path(out), params, list(metrics), samples, len(design), ran,
                            indices, ranking, spread)
    res.wall_s = time.perf_counter() - t0
    return res


def _output(r: RunRecord, m: str) -> float:
    if m == PASS_FAIL:
        return float(r.acceptance is not None and r.acceptance.passed)
    return float(r.metrics.column(m))


def write_sensitivity_report(res: SensitivityResult, scenario: Scenario) -> list[str]:
    """``sensitivity.json``, ``sensitivity.md`` and ``sensitivity.png`` in ``res.out``."""
    out = res.out
    plots.save(plots.fig_sobol_indices(res.indices, res.parameters), out / "sensitivity.png")
    data = {"scenario": scenario.name, "parameters": res.parameters, "samples": res.samples,
            "runs": res.runs, "indices": res.indices, "ranking": res.ranking,
            "spread": res.spread, "wall_s": res.wall_s}
    atomic_write_text(out / "sensitivity.json", json.dumps(data, indent=1) + "\n")
    md = [f"# Sensitivity of `{scenario.name}`", "",
          f"Sobol indices (SALib, Saltelli's scheme, N = {res.samples}: {res.runs} runs) of "
          "each metric of a run with respect to the uncertain parameters, with 95 % "
          "bootstrap confidence intervals. *First order* is the share of the metric's "
          "variance a parameter explains alone; *total* adds its interactions with the "
          "others. The parameters are ranked by their total index.", "",
          "![Sobol indices](sensitivity.png)", ""]
    for m in res.metrics:
        sp = res.spread[m]
        md += [f"## {m}", "", f"Over the runs: median {sp['q50']:.4g}, 90 % quantile "
               f"{sp['q90']:.4g} (5–95 %: {sp['q5']:.4g} – {sp['q95']:.4g}).", "",
               "| rank | parameter | first order | total |", "|---|---|---|---|"]
        for k, p in enumerate(res.ranking[m], 1):
            s = res.indices[m][p]
            md.append(f"| {k} | `{p}` | {s['S1']:.3f} ± {s['S1_conf']:.3f} | "
                      f"{s['ST']:.3f} ± {s['ST_conf']:.3f} |")
        md.append("")
    atomic_write_text(out / "sensitivity.md", "\n".join(md))
    return ["sensitivity.png", "sensitivity.json", "sensitivity.md"]
