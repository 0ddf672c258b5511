"""CMA-ES over the controller fields of a ``[tune]`` table, every run stored as it finishes.

One *candidate* is a point of the unit cube (one value per tuned field, on its scale); it is
evaluated on every training draw of the plant (the same draws and the same measurement noise
for every candidate) on the campaign backends. CMA-ES minimises the aggregated objective
(relative to the baseline's) under the constraints through cma's augmented Lagrangian
(:class:`cma.ConstrainedFitnessAL`), which lets the search approach the boundary of the
feasible set from both sides, where constrained optima lie. The result is the best candidate
that meets every constraint (no constraint is ever traded for objective). The gain condition
(53) is checked before anything runs: a candidate that fails it costs no simulation.

Every run is a row of ``tune.sqlite`` in the output folder. A tune started again (after an
interruption, or a SIGKILL) replays the optimiser from its seed: each generation asks for the
same candidates, finds their runs in the store and tells the same fitness, so it continues
where it was and reaches the same result.
"""

from __future__ import annotations

import enum
import hashlib
import json
import math
import sys
import time
import warnings
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .._io import ensure_writable_dir
from ..analysis.certificate import certify
from ..analysis.outcome import Outcome
from ..campaign.backends import Backend
from ..campaign.record import RunRecord, RunStatus
from ..campaign.runner import execute
from ..campaign.store import Store
from ..errors import InputError
from ..scenarios import Scenario, ScenarioRunner
from ..simulation.metrics import Metrics
from ..simulation.options import SimOptions
from .definition import (
    Constraint,
    TuneDef,
    baseline_of,
    metric_value,
    objective_value,
    tune_def,
    values_of,
)
from .excitation import unexcited_gains

__all__ = ["STORE_NAME", "Candidate", "ConstraintResult", "RunKind", "TuneResult", "run_tune"]

STORE_NAME = "tune.sqlite"
#: The fewest dimensions CMA-ES searches in (pycma does not support one).
INERT_DIMENSIONS = 2


class RunKind(enum.IntEnum):
    """The kinds of run of a tune; each has a range of the store's row indices of its own."""

    TRAIN = 0
    """A candidate (or the baseline) on the training draws."""
    HOLDOUT = 1
    """The baseline on the held-out draws."""
    TUNED_HOLDOUT = 2
    """The tuned candidate on the held-out draws."""
    NOMINAL = 3
    """A candidate on the nominal plant, continuous time, for its certificate."""

    def idx(self, j: int) -> int:
        """The store's row index of run ``j`` of this kind.

        >>> RunKind.NOMINAL.idx(5), RunKind.of(RunKind.NOMINAL.idx(5))
        (3000000005, <RunKind.NOMINAL: 3>)
        """
        return int(self) * _RANGE + int(j)

    @classmethod
    def of(cls, idx: int) -> RunKind:
        """The kind of the run at row ``idx``."""
        return cls(idx // _RANGE)


_RANGE = 10**9


@dataclass(frozen=True)
class ConstraintResult:
    """One constraint of a ``[tune]`` table evaluated for one candidate.

    Attributes
    ----------
    constraint : str
        The constraint in words.
    ok : bool
    value : float, int, bool or None
        The metric's aggregate, the count of failed runs, ``λ_min`` of (53) or the
        certificate's verdict.
    limit : float or None
        The limit on a metric, or the least share of draws that pass ``[acceptance]``
        (``None`` for a check such as the gain condition).
    lower : bool
        ``limit`` is a lower limit (the share of passing draws), not an upper one.
    """

    constraint: str
    ok: bool
    value: float | int | bool | None
    limit: float | None = None
    lower: bool = False

    @property
    def is_limit(self) -> bool:
        """A limit on a metric (not a check)."""
        return self.limit is not None

    def to_json(self) -> dict[str, object]:
        out: dict[str, object] = {"constraint": self.constraint, "value": self.value}
        if self.is_limit:
            out["limit"] = self.limit
        if self.lower:
            out["lower"] = True
        out["ok"] = self.ok
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, object]) -> ConstraintResult:
        return cls(d["constraint"], bool(d["ok"]), d.get("value"), d.get("limit"),
                   bool(d.get("lower", False)))


@dataclass
class Candidate:
    """One evaluated controller setting."""

    generation: int  # -1 for the baseline (the file's own values)
    index: int
    values: Mapping[str, float]
    objective: float = float("nan")
    feasible: bool = False
    constraints: list[ConstraintResult] = field(default_factory=list)  # one per constraint
    failed: int = 0
    metrics: list[Metrics | None] = field(default_factory=list, repr=False)

    def to_json(self) -> dict[str, object]:
        return {"generation": self.generation, "index": self.index,
                "values": dict(self.values), "objective": self.objective,
                "feasible": self.feasible,
                "constraints": [c.to_json() for c in self.constraints],
                "failed_runs": self.failed}


@dataclass
class TuneResult:
    """What a tune found: the baseline, every candidate, the best feasible one (or ``None``),
    and both on the held-out draws."""

    out: Path
    definition: TuneDef
    baseline: Candidate
    history: list[list[Candidate]]
    best: Candidate | None
    holdout: Mapping[str, Candidate]
    ran: int
    wall_s: float
    files: list[str] = field(default_factory=list)
    skipped: Mapping[str, str] = field(default_factory=dict)
    """The fields of ``[tune.parameters]`` left at the file's values, each with why (the
    adaptation rate of a parameter the nominal run does not excite,
    :mod:`rabc.tuning.excitation`)."""

    @property
    def ok(self) -> bool:
        """A tuned controller was found; on the held-out draws it meets every constraint and
        its objective is no worse than the baseline's."""
        tuned, base = self.holdout.get("tuned"), self.holdout.get("baseline")
        return (self.best is not None and tuned is not None and tuned.feasible
                and not tuned.objective > base.objective)


class _Evaluator:
    """Runs candidates on a set of draws through the store (computing what is missing)."""

    def __init__(self, scenario: Scenario, td: TuneDef, options: SimOptions, store: Store,
                 backend: Backend | None, loop=None) -> None:
        self.scenario, self.td, self.options, self.store = scenario, td, options, store
        self.backend = backend
        # a damaged row (or one of an older version's) is run again, as a campaign does
        self.rows = {r.idx: r for r in store.rows(skip_damaged=True)}
        self.ran = 0
        self.draws = {w: td.plant_draws(w) for w in ("train", "holdout")}
        self.nominal = ScenarioRunner(scenario, loop=loop, options=options, sampled=None)
        self.checks = {c.check for c in td.constraints if c.check}

    def _values(self, cand: Candidate, which: str, j: int) -> dict[str, float]:
        return {**self.draws[which][j], **cand.values}

    def runs(self, jobs: list[tuple[Candidate, str, int]], on_row: Callable | None = None
             ) -> None:
        """Make sure every ``(candidate, set, first index)`` has its runs in the store."""
        pending = []
        for cand, which, base in jobs:
            for j in range(len(self.draws[which])):
                idx = base + j
                values = self._values(cand, which, j)
                row = self.rows.get(idx)
                # rows of the environment's errors (a lost Dask task, …) are run again
                if row is None or row.drawn != values or row.status is RunStatus.ERROR:
                    pending.append((idx, values, self.td.noise_seed(which, j)))

        def record(run: RunRecord) -> None:
            self.store.put(run)
            self.rows[run.idx] = run
            self.ran += 1
            if on_row:
                on_row()

        if pending:
            execute(self.scenario, self.options, pending, record, self.backend)

    def metrics(self, which: str, base: int) -> tuple[list[Metrics | None], int]:
        rows = [self.rows[base + j] for j in range(len(self.draws[which]))]
        return [r.metrics if r.ok else None for r in rows], sum(not r.ok for r in rows)

    def accepted(self, which: str, base: int) -> list[bool]:
        """Whether each draw's run passes the scenario's ``[acceptance]`` criteria."""
        rows = [self.rows[base + j] for j in range(len(self.draws[which]))]
        return [r.acceptance is not None and r.acceptance.passed for r in rows]

    def gain_condition(self, cand: Candidate) -> float | None:
        """``λ_min(Λ)`` of (53) with the candidate's gains (``None`` if the design has none)."""
        gc = self.nominal.loop.law.gain_condition(self.nominal.inputs(cand.values)["params"])
        return None if gc is None else gc.lambda_min

    def certificate(self, cand: Candidate, idx: int) -> bool:
        """Theorem 1 on the nominal plant, continuous time, with the candidate's values."""
        row = self.rows.get(idx)
        if row is None or row.drawn != cand.values:
            out = self.nominal.run(cand.values)
            if out.certificate is None:
                out = Outcome(out.result, certify(self.nominal.loop, out.result))
            row = RunRecord(idx, RunStatus.OK if out.success else RunStatus.FAILED,
                            dict(cand.values), out.metrics(), out.certificate.message)
            self.store.put(row)
            self.rows[idx] = row
        return bool(row.metrics.certificate.ok)


def _assess(td: TuneDef, cand: Candidate, metrics: list[Metrics | None], failed: int,
            lam: float | None, cert: bool | None,
            reference: Mapping[Constraint, float] | None,
            accepted: list[bool] | None = None) -> None:
    """Fill in the candidate's objective and its constraints (``accepted``: whether each
    run passes ``[acceptance]``)."""
    cand.metrics, cand.failed = metrics, failed
    cand.objective = objective_value(td, metrics) if metrics else float("nan")
    out = []
    for c in td.constraints:
        what = c.describe()
        if c.check == "gain_condition":
            out.append(ConstraintResult(what, lam is None or lam > 0, lam))
        elif c.check == "no_failed_runs":
            out.append(ConstraintResult(what, metrics != [] and failed == 0, failed))
        elif c.check == "certificate":
            out.append(ConstraintResult(what, bool(cert), cert))
        elif c.check == "acceptance":
            share = (sum(accepted) / len(accepted)) if accepted else float("nan")
            out.append(ConstraintResult(what, bool(accepted) and share >= c.min_share, share,
                                        c.min_share, lower=True))
        else:
            value = metric_value(c, metrics) if metrics else float("nan")
            limit = c.max if c.max is not None else c.max_ratio * (reference or {}).get(c, np.nan)
            out.append(ConstraintResult(what, bool(np.isfinite(value) and value <= limit),
                                        value, float(limit)))
    cand.constraints = out
    cand.feasible = all(e.ok for e in out) and math.isfinite(cand.objective)


def _fingerprint(scenario: Scenario, td: TuneDef) -> tuple[str, dict[str, object]]:
    """What makes a tune's runs differ (its budget, ``generations``, does not: a tune can be
    continued with more)."""
    d = {k: v for k, v in td.to_json().items() if k not in ("generations", "holdout")}
    definition = {"scenario": scenario.fingerprint(), "tune": d}
    return (hashlib.sha256(json.dumps(definition, sort_keys=True).encode()).hexdigest(),
            definition)


def run_tune(scenario: Scenario, out: str | Path, *, backend: Backend | None = None,
             compiled: bool | None = None, progress: bool = True,
             generations: int | None = None) -> TuneResult:
    """Tune the controller of ``scenario`` by its ``[tune]`` table; the runs go to ``out``.

    Parameters
    ----------
    scenario : Scenario
        With ``[campaign.parameters]`` (the plant draws) and ``[tune]``.
    out : path
        Output folder: the store ``tune.sqlite`` (resumable), and what the report writes.
    backend : Backend, optional
        Where the runs execute, as for :func:`rabc.run_campaign`.
    compiled : bool, optional
        Compile the loop to C (default: where a compiler is found).
    progress : bool
        A progress bar on stderr: the generation, the best objective and its constraints.
    generations : int, optional
        The budget, instead of the table's ``generations``.

    Returns
    -------
    TuneResult
    """
    import cma  # an optional dependency: pip install "rabc[tune]"

    t0 = time.perf_counter()
    td = tune_def(scenario)
    if generations is not None:
        td = _replace(td, generations=int(generations))
    options = scenario.options.replace(compiled=compiled) if compiled is not None \
        else scenario.options
    nominal = ScenarioRunner(scenario, options=options, sampled=None, certificate=False)
    skipped = unexcited_gains(td, nominal, baseline_of(td, scenario))
    if skipped:
        kept = tuple(p for p in td.parameters if p.path not in skipped)
        if not kept:
            raise InputError("[tune.parameters]: nothing is left to tune; "
                             + "; ".join(f"{k}: {v}" for k, v in skipped.items()))
        td = _replace(td, parameters=kept)
    out = ensure_writable_dir(out)
    store = Store(out, name=STORE_NAME, lock=True)
    try:
        store.claim(*_fingerprint(scenario, td))
        ev = _Evaluator(scenario, td, options, store, backend, nominal.loop)
        D, n = td.train, len(td.parameters)
        popsize = td.popsize or 4 + int(3 * math.log(n))
        stride = popsize * D

        def evaluate(cands: list[Candidate], bases: list[int], nominal: list[int],
                     reference, on_row=None) -> None:
            lams = [ev.gain_condition(c) for c in cands]
            jobs = [(c, "train", b) for c, b, lam in zip(cands, bases, lams, strict=True)
                    if lam is None or lam > 0 or "gain_condition" not in ev.checks]
            ev.runs(jobs, on_row)
            for c, b, k, lam in zip(cands, bases, nominal, lams, strict=True):
                ran = lam is None or lam > 0 or "gain_condition" not in ev.checks
                metrics, failed = ev.metrics("train", b) if ran else ([], 0)
                cert = ev.certificate(c, k) if "certificate" in ev.checks and ran else None
                _assess(td, c, metrics, failed, lam, cert, reference,
                        ev.accepted("train", b) if ran else [])

        base = Candidate(-1, 0, baseline_of(td, scenario))
        evaluate([base], [RunKind.TRAIN.idx(0)], [RunKind.NOMINAL.idx(0)], None)
        reference = {c: metric_value(c, base.metrics) for c in td.constraints if c.metric}
        _assess(td, base, base.metrics, base.failed, ev.gain_condition(base),
                _cert_of(ev, base, RunKind.NOMINAL.idx(0)),
                reference, ev.accepted("train", RunKind.TRAIN.idx(0)))

        x0 = [min(max(p.to_unit(base.values[p.path]), 0.0), 1.0) for p in td.parameters]
        # CMA-ES does not run in one dimension: one field is searched in two, the second
        # coordinate changing nothing (its value is never read)
        x0 += [0.5] * (INERT_DIMENSIONS - len(x0))
        es = cma.CMAEvolutionStrategy(x0, td.sigma0, {
            "seed": td.seed + 1, "bounds": [0.0, 1.0], "popsize": popsize, "verbose": -9,
            "maxiter": td.generations})
        scores: dict[tuple, tuple[float, list[float]]] = {}
        fitness = _fitness(cma, scores, len(x0), bool(td.constraints))
        bar = _bar(td.generations, progress)
        history: list[list[Candidate]] = []
        best: Candidate | None = None
        try:
            for g in range(td.generations):
                X = es.ask()
                cands = [Candidate(g, c, values_of(td, x[:n])) for c, x in enumerate(X)]
                bases = [RunKind.TRAIN.idx(D + g * stride + c * D) for c in range(popsize)]
                nominal = [RunKind.NOMINAL.idx(1 + g * popsize + c) for c in range(popsize)]
                evaluate(cands, bases, nominal, reference)
                for x, c in zip(X, cands, strict=True):
                    scores[tuple(x)] = _scores(c, base)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    es.tell(X, [fitness(x) for x in X])
                    if td.constraints:
                        fitness.update(es)
                scores.clear()
                history.append(cands)
                for c in cands:
                    if c.feasible and (best is None or c.objective < best.objective):
                        best = c
                bar.update(1)
                bar.set_postfix_str(_status(best, base, cands), refresh=True)
        finally:
            bar.close()

        holdout = {}
        hb = Candidate(-1, 0, base.values)
        ev.runs([(hb, "holdout", RunKind.HOLDOUT.idx(0))])
        m, f = ev.metrics("holdout", RunKind.HOLDOUT.idx(0))
        href = {c: metric_value(c, m) for c in td.constraints if c.metric}
        _assess(td, hb, m, f, ev.gain_condition(hb), _cert_of(ev, base, RunKind.NOMINAL.idx(0)),
                href, ev.accepted("holdout", RunKind.HOLDOUT.idx(0)))
        holdout["baseline"] = hb
        if best is not None:
            hbase = RunKind.TUNED_HOLDOUT.idx((best.generation * popsize + best.index)
                                              * td.holdout)
            ht = Candidate(best.generation, best.index, best.values)
            ev.runs([(ht, "holdout", hbase)])
            m, f = ev.metrics("holdout", hbase)
            k = RunKind.NOMINAL.idx(1 + best.generation * popsize + best.index)
            _assess(td, ht, m, f, ev.gain_condition(ht), _cert_of(ev, best, k), href,
                    ev.accepted("holdout", hbase))
            holdout["tuned"] = ht
        return TuneResult(Path(out), td, base, history, best, holdout, ev.ran,
                          time.perf_counter() - t0, skipped=skipped)
    finally:
        store.close()


def _fitness(cma, scores: dict, dimension: int, constrained: bool) -> Callable:
    """What CMA-ES minimises: the objective under cma's augmented Lagrangian of the
    constraints, or the objective alone for a tune without constraints."""
    if not constrained:
        return lambda x: scores[tuple(x)][0]
    with warnings.catch_warnings():  # cma's notices of its own setup, not the user's
        warnings.simplefilter("ignore")
        fitness = cma.ConstrainedFitnessAL(lambda x: scores[tuple(x)][0],
                                           lambda x: scores[tuple(x)][1], archives=False,
                                           dimension=dimension, logging=0)
        _quiet_al(fitness)
    return fitness


def _scores(c: Candidate, base: Candidate) -> tuple[float, list[float]]:
    """The objective relative to the baseline's, and each constraint as ``g <= 0``."""
    f = c.objective / base.objective if math.isfinite(c.objective) else 10.0
    g = []
    for e in c.constraints:
        v = e.value
        if e.lower:  # the least share of passing draws: the share missing
            g.append(e.limit - v if isinstance(v, float) and math.isfinite(v) else 1.0)
        elif e.is_limit:  # a limit on a metric: its relative excess
            lim = e.limit
            ok_num = isinstance(v, float) and math.isfinite(v) and math.isfinite(lim) and lim > 0
            g.append(v / lim - 1.0 if ok_num else 1.0)
        else:  # a check: 0 when it holds, its miss (or 1) otherwise
            g.append(0.0 if e.ok else (min(1.0, abs(v)) if isinstance(v, float) else 1.0))
    return f, g


def _cert_of(ev: _Evaluator, cand: Candidate, idx: int) -> bool | None:
    return ev.certificate(cand, idx) if "certificate" in ev.checks else None


def _replace(td: TuneDef, **changes) -> TuneDef:
    import dataclasses

    return dataclasses.replace(td, **changes)


def _status(best: Candidate | None, base: Candidate, cands: list[Candidate]) -> str:
    feasible = sum(c.feasible for c in cands)
    if best is None:
        return f"no feasible candidate yet ({feasible}/{len(cands)} feasible)"
    ratio = best.objective / base.objective if base.objective else float("nan")
    return (f"best {best.objective:.4g} ({ratio:.2f}× baseline), constraints met; "
            f"{feasible}/{len(cands)} feasible this generation")


def _bar(total: int, enabled: bool):
    from tqdm.auto import tqdm

    tqdm.monitor_interval = 0  # no monitoring thread (so that local workers can fork)
    return tqdm(total=total, unit="gen", desc="tune", file=sys.stderr, dynamic_ncols=True,
                disable=not enabled)


def _quiet_al(fitness) -> None:
    """Create the augmented Lagrangian of ``fitness`` without its file loggers.

    cma's ``AugmentedLagrangian`` opens loggers in ``outcmaes/`` of the working directory when
    it is created, before ``logging=0`` reaches it; its module names ``_Logger`` as the switch.
    """
    from cma import constraints_handler as ch
    from cma.logger import LoggerDummy

    saved, ch._Logger = ch._Logger, LoggerDummy
    try:
        fitness.al  # noqa: B018 - the property creates it
    finally:
        ch._Logger = saved
