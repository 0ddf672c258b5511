"""The ``[campaign]`` table: how many runs, from which distributions, drawn up front.

::

    [campaign]
    runs = 1000                  # per grid point when there are grid parameters
    seed = 2015
    dt = 0.05                    # optional: output grid of each run (metrics only)
    rank_by = "max_abs_error"    # optional: the metric that orders the worst runs
    [campaign.parameters]        # any numeric field of the scenario, by dotted path
    "plant.deadzone.br" = { dist = "uniform", low = 3.5, high = 6.5 }
    "controller.k[0]" = { dist = "loguniform", low = 50.0, high = 400.0 }
    "plant.theta.sigma.true" = { dist = "normal", mean = 3.0, std = 0.5, clip = [2.0, 4.0] }
    "plant.constants.d_amp" = { dist = "choice", values = [0.25, 0.5] }
    "controller.eps" = { dist = "grid", values = [0.05, 0.1, 0.2] }   # full factorial

Every draw is made up front in the calling process: each parameter has its own random stream,
``numpy.random.default_rng([seed, crc32(path)])``. The runs are therefore the same whatever the
backend and the number of workers.
"""

from __future__ import annotations

import itertools
import math
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..scenarios import Scenario
from ..scenarios.locations import isnum, kind
from ..simulation.metrics import BASE_METRICS, HEALTH_METRICS, window_key

__all__ = [
    "CAMPAIGN_KEYS",
    "DISTRIBUTIONS",
    "MAX_RUNS",
    "CampaignDef",
    "Distribution",
    "campaign_def",
    "metric_names",
    "strip_location",
]

CAMPAIGN_KEYS = ("runs", "seed", "dt", "rank_by", "parameters")
DISTRIBUTIONS = {
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("clip",)),
    "loguniform": (("low", "high"), ()),
    "choice": (("values",), ()),
    "grid": (("values",), ()),
}
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class Distribution:
    """One drawn parameter: ``kind`` is uniform, normal, loguniform, choice or grid.

    Examples
    --------
    >>> d = Distribution("uniform", {"low": 1.0, "high": 2.0})
    >>> x = d.draw(np.random.default_rng(0), 1000)
    >>> bool(x.min() >= 1.0 and x.max() <= 2.0)
    True
    """

    kind: str
    args: Mapping[str, float | list[float]]

    def draw(self, rng: np.random.Generator, size: int) -> np.ndarray:
        a = self.args
        if self.kind == "uniform":
            return rng.uniform(a["low"], a["high"], size)
        if self.kind == "loguniform":
            return np.exp(rng.uniform(math.log(a["low"]), math.log(a["high"]), size))
        if self.kind == "normal":
            x = rng.normal(a["mean"], a["std"], size)
            return np.clip(x, *a["clip"]) if "clip" in a else x
        if self.kind == "choice":
            return np.asarray(a["values"], dtype=float)[rng.integers(0, len(a["values"]), size)]
        raise InputError(f"a {self.kind} parameter is not drawn at random")

    def extremes(self) -> list[float]:
        """The values a draw can reach at its ends (for checking them before running)."""
        a = self.args
        if self.kind in ("uniform", "loguniform"):
            return [a["low"], a["high"]]
        if self.kind == "normal":
            return list(a["clip"]) if "clip" in a else [a["mean"]]
        return list(a["values"])

    def describe(self) -> str:
        a = self.args
        if self.kind in ("uniform", "loguniform"):
            return f"{self.kind} [{a['low']:g}, {a['high']:g}]"
        if self.kind == "normal":
            clip = f", clipped to [{a['clip'][0]:g}, {a['clip'][1]:g}]" if "clip" in a else ""
            return f"normal (mean {a['mean']:g}, std {a['std']:g}{clip})"
        return f"{self.kind} {{{', '.join(f'{v:g}' for v in a['values'])}}}"


@dataclass(frozen=True)
class CampaignDef:
    """A checked ``[campaign]`` table.

    Attributes
    ----------
    runs : int
        Random draws (per grid point when there are grid parameters).
    seed : int
    dt : float or None
        Output grid of each run; ``None`` keeps ``[simulation] dt``.
    rank_by : str
        The metric that orders the worst runs.
    parameters : mapping
        Dotted path -> :class:`Distribution`, in the file's order.
    """

    runs: int
    seed: int
    dt: float | None
    rank_by: str
    parameters: Mapping[str, Distribution] = field(default_factory=dict)

    @property
    def grid(self) -> list[tuple[str, list[float]]]:
        return [(p, list(d.args["values"])) for p, d in self.parameters.items()
                if d.kind == "grid"]

    @property
    def total(self) -> int:
        """Number of runs: grid points × ``runs``."""
        return math.prod(len(v) for _, v in self.grid) * self.runs

    def design(self) -> list[Mapping[str, float]]:
        """The drawn values of every run, in run-index order (grid point major)."""
        total = self.total
        draws = {}
        for path, dist in self.parameters.items():
            if dist.kind != "grid":
                rng = np.random.default_rng([self.seed, zlib.crc32(path.encode())])
                draws[path] = dist.draw(rng, total)
        grid = self.grid
        out = []
        for g, combo in enumerate(itertools.product(*[v for _, v in grid])):
            for r in range(self.runs):
                idx = g * self.runs + r
                values = {}
                for path in self.parameters:
                    if path in draws:
                        values[path] = float(draws[path][idx])
                    else:
                        values[path] = float(combo[[p for p, _ in grid].index(path)])
                out.append(values)
        return out

    def to_json(self) -> dict[str, object]:
        """The table as JSON (as the store keeps it); :meth:`from_json` reads it back.

        >>> cd = CampaignDef(4, 1, None, "iae", {"a": Distribution("grid", {"values": [1, 2]})})
        >>> CampaignDef.from_json(cd.to_json()) == cd, cd.total
        (True, 8)
        """
        return {"runs": self.runs, "seed": self.seed, "dt": self.dt, "rank_by": self.rank_by,
                "parameters": {p: {"dist": d.kind, **d.args} for p, d in self.parameters.items()}}

    @classmethod
    def from_json(cls, d: Mapping[str, object]) -> CampaignDef:
        params = {p: Distribution(spec["dist"], {k: v for k, v in spec.items() if k != "dist"})
                  for p, spec in d.get("parameters", {}).items()}
        return cls(int(d.get("runs", 1)), int(d.get("seed", 0)), d.get("dt"),
                   d.get("rank_by", "max_abs_error"), params)


def metric_names(scenario: Scenario) -> list[str]:
    """The numeric metrics a run of ``scenario`` has: the base ones, its windows', the
    actuator-health ones (:data:`~rabc.simulation.metrics.HEALTH_METRICS`, over the run and
    over its windows) and the certificate's."""
    base = [k for k in BASE_METRICS if k not in ("success", "status")]
    return base + [window_key(*w) for w in scenario.windows] + [*HEALTH_METRICS,
        *(f"{k}_{t0:g}_{t1:g}" for t0, t1 in scenario.windows for k in HEALTH_METRICS),
        "gain_lambda_min", "certificate_worst_margin", "certificate_worst_time",
        "certificate_growth_58"]


def campaign_def(scenario: Scenario) -> CampaignDef:
    """Check the ``[campaign]`` table of ``scenario`` (errors name ``file:line``)."""
    C = scenario.checker
    camp = scenario.campaign
    if camp is None:
        raise scenario.error((), "this scenario has no [campaign] table; add one with runs, "
                                 "seed and [campaign.parameters]")
    base = ("campaign",)
    C.keys(camp, base, CAMPAIGN_KEYS)
    for k in ("seed", "parameters"):
        if k not in camp:
            raise C.err(base, f"missing key {k!r} in [campaign]")
    seed = int(C.number(camp["seed"], base + ("seed",), lo=0, integer=True))
    params_raw = camp["parameters"]
    if not isinstance(params_raw, dict) or not params_raw:
        raise C.err(base + ("parameters",), "must be a table of \"dotted.path\" = "
                                            "{ dist = ..., ... } with at least one entry")
    fields = scenario.numeric_fields()
    params: dict[str, Distribution] = {}

    def leaves(table, path):  # accept both "plant.deadzone.br" = {...} and dotted keys
        for k, v in table.items():
            if isinstance(v, dict) and "dist" not in v and v:
                yield from leaves(v, path + (k,))
            else:
                yield path + (k,), v

    for kpath, spec in leaves(params_raw, base + ("parameters",)):
        name = ".".join(kpath[2:])
        if name not in fields:
            raise C.err(kpath, scenario.unknown_field(name, fields))
        if not isinstance(spec, dict):
            raise C.err(kpath, f"must be a table {{ dist = \"uniform\", low = ..., high = ... }}, "
                               f"got {kind(spec)}")
        if "dist" not in spec:
            raise C.err(kpath, f"missing key 'dist' (one of {', '.join(DISTRIBUTIONS)})")
        dname = C.string(spec["dist"], kpath + ("dist",), tuple(DISTRIBUTIONS))
        req, opt = DISTRIBUTIONS[dname]
        C.keys(spec, kpath, ("dist", *req, *opt))
        for k in req:
            if k not in spec:
                raise C.err(kpath, f"missing key {k!r}: a {dname} distribution needs "
                                   f"{', '.join(req)}")
        args: dict = {}
        if dname in ("uniform", "loguniform"):
            lo = C.number(spec["low"], kpath + ("low",),
                          lo=0 if dname == "loguniform" else None, lo_open=True)
            hi = C.number(spec["high"], kpath + ("high",))
            if hi < lo:
                raise C.err(kpath + ("high",), f"high = {hi:g} is below low = {lo:g}")
            args = {"low": lo, "high": hi}
        elif dname == "normal":
            args = {"mean": C.number(spec["mean"], kpath + ("mean",)),
                    "std": C.number(spec["std"], kpath + ("std",), lo=0, lo_open=True)}
            if "clip" in spec:
                clip = C.numbers(spec["clip"], kpath + ("clip",), 2, scalar_ok=False)
                if clip[1] < clip[0]:
                    raise C.err(kpath + ("clip",), "clip must be [lower, upper] with lower "
                                                   "<= upper")
                args["clip"] = clip
        else:
            vals = spec["values"]
            if not isinstance(vals, list) or not vals or not all(isnum(v) for v in vals):
                raise C.err(kpath + ("values",), "must be a non-empty array of numbers")
            args = {"values": [float(v) for v in vals]}
        dist = Distribution(dname, args)
        for x in dist.extremes():  # a value the draw can reach must make a valid scenario
            try:
                scenario.with_values({name: x})
            except ValueError as exc:
                raise C.err(kpath, f"the value {x:g} it can draw is not valid: "
                                   f"{strip_location(str(exc))}") from None
        params[name] = dist

    has_grid = any(d.kind == "grid" for d in params.values())
    if "runs" in camp:
        runs = int(C.number(camp["runs"], base + ("runs",), lo=1, integer=True))
    elif has_grid:
        runs = 1
    else:
        raise C.err(base, "missing key 'runs' in [campaign] (the number of drawn runs)")
    dt = None
    if "dt" in camp:
        dt = C.number(camp["dt"], base + ("dt",), lo=0, lo_open=True, hi=scenario.t_final)
    names = metric_names(scenario)
    rank_by = C.string(camp.get("rank_by", "max_abs_error"), base + ("rank_by",), names)
    cd = CampaignDef(runs=runs, seed=seed, dt=dt, rank_by=rank_by, parameters=params)
    if cd.total > MAX_RUNS:
        raise C.err(base, f"the campaign has {cd.total:,} runs; the limit is {MAX_RUNS:,}")
    return cd


def strip_location(msg: str) -> str:
    """Drop the leading ``file:line:col: `` of a scenario message."""
    parts = msg.split(": ", 1)
    return parts[1] if len(parts) == 2 and parts[0].count(":") >= 2 else msg
