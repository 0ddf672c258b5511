"""The ``[tune]`` table: what to tune, what to minimise over which plants, under what limits.

A scenario file with a ``[campaign]`` table (the plant draws) and a ``[tune]`` table::

    [tune]
    seed = 1                      # draws, noise and the optimiser's own random numbers
    train = 24                    # plant draws the optimiser sees
    holdout = 200                 # separate draws, for validation only
    generations = 30              # the optimiser's budget (CMA-ES generations)
    objective = { iae = 1.0 }     # weighted sum of metrics, per run
    aggregate = "quantile"        # over the draws: "mean", "max" or "quantile"
    quantile = 0.9

    [tune.parameters]             # controller fields, each in a box, log or linear scale
    "controller.k[0]" = { low = 20.0, high = 2000.0, scale = "log" }

    [[tune.constraints]]          # a limit on an aggregated metric (absolute or relative)
    metric = "tv_v"
    quantile = 0.9
    max_ratio = 0.5               # ≤ 0.5 × the file's own gains' value on the same draws
    [[tune.constraints]]
    check = "gain_condition"      # or "no_failed_runs", or "certificate" (nominal plant)
    [[tune.constraints]]
    check = "acceptance"          # the share of draws that pass [acceptance] ...
    min_share = 0.95              # ... at least this (default 1: every draw)

Every error names the file, the line and the key.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..campaign.definition import CampaignDef, campaign_def, metric_names, strip_location
from ..scenarios import Scenario
from ..scenarios.locations import kind
from ..simulation.metrics import Metrics

__all__ = [
    "AGGREGATES",
    "CHECKS",
    "OBJECTIVE_METRICS",
    "TUNE_KEYS",
    "Constraint",
    "Parameter",
    "TuneDef",
    "aggregate",
    "tune_def",
]

TUNE_KEYS = ("seed", "train", "holdout", "generations", "popsize", "sigma0", "objective",
             "aggregate", "quantile", "parameters", "constraints")
AGGREGATES = ("mean", "max", "quantile")
#: checks a constraint can name instead of a metric, described as their value reads in tune.md
CHECKS = {
    "gain_condition": "gain condition (53): λ_min(Λ) > 0",
    "no_failed_runs": "runs stopped before t_final (none allowed)",
    "certificate": "certificate of Theorem 1 on the nominal plant, in continuous time",
    "acceptance": "share of the draws that pass [acceptance]",
}
#: metrics a tune may weigh in its objective (besides windowed maxima)
OBJECTIVE_METRICS = ("iae", "ise", "rms_error", "max_abs_error", "int_v2", "tv_v", "max_abs_v")
CONSTRAINT_KEYS = ("metric", "check", "aggregate", "quantile", "max", "max_ratio", "min_share")


@dataclass(frozen=True)
class Parameter:
    """A tuned controller field: its dotted path, its box and its scale."""

    path: str
    low: float
    high: float
    scale: str  # "log" or "linear"

    def to_unit(self, x: float) -> float:
        """The value in the optimiser's coordinates, ``[0, 1]`` over the box."""
        if self.scale == "log":
            return (math.log(x) - math.log(self.low)) / (math.log(self.high) - math.log(self.low))
        return (x - self.low) / (self.high - self.low)

    def at_bound(self, x: float, within: float = 0.01) -> str | None:
        """``"low"`` or ``"high"`` when ``x`` lies within ``within`` of the box's width (on its
        scale) of that end, else ``None``: an optimum there may lie outside the box.

        >>> p = Parameter("controller.eps", 0.005, 50.0, "log")
        >>> p.at_bound(49.96), p.at_bound(1.0), p.at_bound(0.00505)
        ('high', None, 'low')
        """
        u = self.to_unit(x)
        return "low" if u <= within else "high" if u >= 1 - within else None

    def from_unit(self, u: float) -> float:
        u = min(max(float(u), 0.0), 1.0)
        if self.scale == "log":
            return math.exp(math.log(self.low) + u * (math.log(self.high) - math.log(self.low)))
        return self.low + u * (self.high - self.low)


@dataclass(frozen=True)
class Constraint:
    """A limit on an aggregated metric, or a check (:data:`CHECKS`)."""

    metric: str | None = None
    check: str | None = None
    aggregate: str = "quantile"
    quantile: float = 0.9
    max: float | None = None
    max_ratio: float | None = None
    min_share: float | None = None  # check = "acceptance": the least share of passing draws

    def describe(self) -> str:
        if self.check == "acceptance":
            return f"{CHECKS[self.check]} ≥ {self.min_share:g}"
        if self.check:
            return CHECKS[self.check]
        agg = _agg_name(self.aggregate, self.quantile)
        lim = (f"≤ {self.max_ratio:g} × the baseline's" if self.max_ratio is not None
               else f"≤ {self.max:g}")
        return f"{agg} of {self.metric} {lim}"


@dataclass(frozen=True)
class TuneDef:
    """A checked ``[tune]`` table (see the module docstring)."""

    seed: int
    train: int
    holdout: int
    generations: int
    popsize: int | None
    sigma0: float
    objective: Mapping[str, float]
    aggregate: str
    quantile: float
    parameters: tuple[Parameter, ...]
    constraints: tuple[Constraint, ...]
    draws: CampaignDef = field(repr=False)

    def describe_objective(self) -> str:
        terms = " + ".join(f"{w:g}·{m}" if w != 1 else m for m, w in self.objective.items())
        return f"{_agg_name(self.aggregate, self.quantile)} of {terms}"

    def plant_draws(self, which: str) -> list[Mapping[str, float]]:
        """The plant draws of the ``"train"`` or ``"holdout"`` set (seeded, disjoint streams)."""
        n, k = (self.train, 1) if which == "train" else (self.holdout, 2)
        cd = dataclasses.replace(self.draws, runs=n, seed=_mix(self.seed, k))
        return cd.design()

    def noise_seed(self, which: str, j: int) -> int:
        """The measurement-noise seed of draw ``j`` of a set: the same for every candidate (so
        that candidates are compared on the same noise)."""
        return _mix(self.seed, 10 + (which == "holdout"), j)

    def to_json(self) -> dict[str, object]:
        return {"seed": self.seed, "train": self.train, "holdout": self.holdout,
                "generations": self.generations, "popsize": self.popsize,
                "sigma0": self.sigma0, "objective": self.objective,
                "aggregate": self.aggregate, "quantile": self.quantile,
                "parameters": [dataclasses.asdict(p) for p in self.parameters],
                "constraints": [{k: v for k, v in dataclasses.asdict(c).items()
                                 if k != "min_share" or v is not None}
                                for c in self.constraints],
                "draws": self.draws.to_json()}


def _mix(*keys: int) -> int:
    return int(np.random.SeedSequence([int(k) for k in keys]).generate_state(1)[0])


def _agg_name(agg: str, q: float) -> str:
    return {"mean": "mean", "max": "worst case"}.get(agg, f"{100 * q:g} % quantile")


def aggregate(values: Sequence[float], how: str, q: float = 0.9) -> float:
    """``values`` over the draws: their mean, their maximum or their ``q`` quantile (NaN
    values, from failed runs, make the result NaN).

    >>> aggregate([1.0, 2.0, 3.0, 4.0], "quantile", 0.5), aggregate([1.0, 5.0], "max")
    (2.5, 5.0)
    """
    a = np.asarray(values, dtype=float)
    if a.size == 0 or not np.all(np.isfinite(a)):
        return float("nan")
    if how == "mean":
        return float(a.mean())
    if how == "max":
        return float(a.max())
    return float(np.quantile(a, q))


def tune_def(scenario: Scenario) -> TuneDef:
    """Check the ``[tune]`` table of ``scenario`` (and its ``[campaign.parameters]``)."""
    C = scenario.checker
    t = scenario.tune
    base = ("tune",)
    if t is None:
        raise scenario.error((), "this scenario has no [tune] table; add one with [tune."
                                 "parameters], an objective and [[tune.constraints]]")
    C.keys(t, base, TUNE_KEYS)
    for k in ("seed", "parameters", "objective"):
        if k not in t:
            raise C.err(base, f"missing key {k!r} in [tune]")
    draws = campaign_def(scenario)  # the plant draws' distributions
    integer = {k: int(C.number(t[k], base + (k,), lo=1, integer=True))
               for k in ("train", "holdout", "generations", "popsize") if k in t}
    seed = int(C.number(t["seed"], base + ("seed",), lo=0, integer=True))
    sigma0 = C.number(t.get("sigma0", 0.25), base + ("sigma0",), lo=0, lo_open=True, hi=1.0)
    names = metric_names(scenario)
    agg = C.string(t.get("aggregate", "mean"), base + ("aggregate",), AGGREGATES)
    q = C.number(t.get("quantile", 0.9), base + ("quantile",), lo=0, hi=1)

    obj = t["objective"]
    if not isinstance(obj, dict) or not obj:
        raise C.err(base + ("objective",), "must be a table of metric = weight, e.g. "
                                           "{ iae = 1.0 }")
    windowed = [m for m in names if m.startswith("max_abs_error_")]
    allowed = (*OBJECTIVE_METRICS, *windowed)
    objective = {}
    for m, w in obj.items():
        path = base + ("objective", m)
        C.string(m, path, allowed)
        objective[m] = C.number(w, path, lo=0, lo_open=True)

    params_raw = t["parameters"]
    if not isinstance(params_raw, dict) or not params_raw:
        raise C.err(base + ("parameters",), 'must be a table of "controller.field" = { low = '
                                            '..., high = ..., scale = "log" }')
    fields = scenario.numeric_fields()
    params = []
    for name, spec in params_raw.items():
        path = base + ("parameters", name)
        if not name.startswith("controller."):
            raise C.err(path, "only controller fields are tuned (controller.k[0], "
                              "controller.Gamma, …); plant values are drawn in "
                              "[campaign.parameters]")
        if name not in fields:
            raise C.err(path, scenario.unknown_field(name, fields))
        if not isinstance(spec, dict):
            raise C.err(path, f"must be a table {{ low = ..., high = ..., scale = ... }}, got "
                              f"{kind(spec)}")
        C.keys(spec, path, ("low", "high", "scale"))
        for k in ("low", "high"):
            if k not in spec:
                raise C.err(path, f"missing key {k!r}")
        scale = C.string(spec.get("scale", "linear"), path + ("scale",), ("linear", "log"))
        lo = C.number(spec["low"], path + ("low",), lo=0 if scale == "log" else None,
                      lo_open=True)
        hi = C.number(spec["high"], path + ("high",))
        if not hi > lo:
            raise C.err(path + ("high",), f"high = {hi:g} must exceed low = {lo:g}")
        for x in (lo, hi):  # both ends must make a valid controller
            try:
                scenario.with_values({name: x})
            except ValueError as exc:
                raise C.err(path, f"the value {x:g} in its box is not valid: "
                                  f"{strip_location(str(exc))}") from None
        params.append(Parameter(name, lo, hi, scale))

    cons_raw = t.get("constraints", [])
    if not isinstance(cons_raw, list) or not all(isinstance(c, dict) for c in cons_raw):
        raise C.err(base + ("constraints",), "must be an array of tables ([[tune.constraints]])")
    constraints = []
    for i, c in enumerate(cons_raw):
        path = base + ("constraints", i)
        C.keys(c, path, CONSTRAINT_KEYS)
        if ("metric" in c) == ("check" in c):
            raise C.err(path, "needs either metric = \"...\" (a limit on an aggregated metric) "
                              f"or check = \"...\" (one of {', '.join(CHECKS)})")
        if "check" in c:
            check = C.string(c["check"], path + ("check",), tuple(CHECKS))
            extra = [k for k in c if k not in ("check", "min_share")
                     or (k == "min_share" and check != "acceptance")]
            if extra:
                raise C.err(path + (extra[0],), "a check takes no other key" if check !=
                            "acceptance" else "check = \"acceptance\" takes only min_share")
            share = None
            if check == "acceptance":
                if not scenario.acceptance:
                    raise C.err(path + ("check",), "needs the criteria of an [acceptance] "
                                                   "table in the scenario")
                share = C.number(c.get("min_share", 1.0), path + ("min_share",), lo=0,
                                 lo_open=True, hi=1)
            constraints.append(Constraint(check=check, min_share=share))
            continue
        metric = C.string(c["metric"], path + ("metric",), names)
        if ("max" in c) == ("max_ratio" in c):
            raise C.err(path, "needs either max = (an absolute limit) or max_ratio = (a "
                              "multiple of the baseline's value)")
        constraints.append(Constraint(
            metric=metric,
            aggregate=C.string(c.get("aggregate", agg), path + ("aggregate",), AGGREGATES),
            quantile=C.number(c.get("quantile", q), path + ("quantile",), lo=0, hi=1),
            max=C.number(c["max"], path + ("max",)) if "max" in c else None,
            max_ratio=(C.number(c["max_ratio"], path + ("max_ratio",), lo=0, lo_open=True)
                       if "max_ratio" in c else None)))
    return TuneDef(seed=seed, train=integer.get("train", 24),
                   holdout=integer.get("holdout", 200),
                   generations=integer.get("generations", 30), popsize=integer.get("popsize"),
                   sigma0=sigma0, objective=objective, aggregate=agg, quantile=q,
                   parameters=tuple(params), constraints=tuple(constraints), draws=draws)


def values_of(td: TuneDef, u: Sequence[float]) -> Mapping[str, float]:
    """The controller values of a point of the optimiser's unit cube."""
    return {p.path: p.from_unit(x) for p, x in zip(td.parameters, u, strict=True)}


def baseline_of(td: TuneDef, scenario: Scenario) -> Mapping[str, float]:
    """The file's own values of the tuned fields (the baseline)."""
    fields = scenario.numeric_fields()
    return {p.path: fields[p.path] for p in td.parameters}


def objective_value(td: TuneDef, metrics: Sequence[Metrics | None]) -> float:
    """The aggregated objective of one candidate from its runs' metrics (``None`` for a run
    that did not reach ``t_final``)."""
    per_run = [sum(w * _num(m, k) for k, w in td.objective.items()) for m in metrics]
    return aggregate(per_run, td.aggregate, td.quantile)


def _num(m: Metrics | None, k: str) -> float:
    v = None if m is None else m.column(k)
    return float("nan") if v is None else float(v)


def metric_value(c: Constraint, metrics: Sequence[Metrics | None]) -> float:
    return aggregate([_num(m, c.metric) for m in metrics], c.aggregate, c.quantile)
