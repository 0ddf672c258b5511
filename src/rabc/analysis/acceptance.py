"""The user's acceptance criteria: limits on a run's metrics, and the pass share of many runs.

A scenario's ``[acceptance]`` table names metrics, each with an upper limit ``max``, a lower
limit ``min`` (or both) and, optionally, the time window ``[t0, t1]`` it is measured over
(default: the whole run)::

    [acceptance]
    max_abs_error = { max = 2e-4, window = [50, 80] }
    saturation_share = { max = 0.05 }
    reversals_per_min = { max = 30 }

A metric may carry several criteria (an array of such tables, e.g. one over the whole run and
one over a window). A run *passes* when it reached ``t_final`` and every criterion holds; a
value that is not finite (NaN: a window the run does not cover) fails its criterion.
``rabc simulate`` exits with status 1 when a criterion fails; a campaign counts the runs that
pass, per criterion and overall, with a 95 % Wilson interval (:func:`wilson_interval`).

Examples
--------
>>> import rabc
>>> from rabc.study import example2
>>> res = rabc.simulate(example2.loop("rabc"), 2.0)
>>> acc = Acceptance((Criterion("max_abs_error", max=1.0),
...                   Criterion("max_abs_error", max=1e-9, window=(1.0, 2.0))))
>>> verdict = acc.evaluate(res)
>>> verdict.passed, [r.passed for r in verdict.results]
(False, [True, False])
>>> print(verdict.failures()[0])  # doctest: +ELLIPSIS
max_abs_error over [1, 2] s = 0.0001... (limit: <= 1e-09)
"""

from __future__ import annotations

import math
import re
import statistics
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from ..errors import InputTypeError, ParameterError
from ..simulation.metrics import METRIC_NAMES, PER_ESTIMATE_METRICS, metric_values

__all__ = [
    "Acceptance",
    "AcceptanceResult",
    "Criterion",
    "CriterionResult",
    "PassShare",
    "excess",
    "is_metric",
    "metric_choices",
    "parse_acceptance",
    "pass_shares",
    "wilson_interval",
]

CRITERION_KEYS = ("max", "min", "window")
#: ``z`` of a two-sided 95 % interval: the 97.5 % quantile of the standard normal.
Z95 = statistics.NormalDist().inv_cdf(0.975)
_FAMILY = re.compile(r"(" + "|".join(PER_ESTIMATE_METRICS) + r")\[(.+)\]")


def metric_choices() -> str:
    """The metrics a criterion can name, in words (for error messages).

    >>> metric_choices().split(", ")[:4]
    ['max_abs_error', 'rms_error', 'iae', 'ise']
    """
    return (", ".join(METRIC_NAMES) + "; per estimate or parameter: "
            + ", ".join(f"{f}[<name>]" for f in PER_ESTIMATE_METRICS))


def is_metric(name: str) -> bool:
    """``name`` is a metric a criterion can name: one of :data:`METRIC_NAMES`, or
    ``<family>[<name>]`` of :data:`PER_ESTIMATE_METRICS` (its estimate or parameter is checked
    against a run: :meth:`Acceptance.unknown`).

    >>> is_metric("saturation_share"), is_metric("at_bound_share[theta_hat[0]]")
    (True, True)
    >>> is_metric("max_abs_error_50_80"), is_metric("at_bound_share")
    (False, False)
    """
    return name in METRIC_NAMES or _FAMILY.fullmatch(name) is not None


def _finite(name: str, x) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, np.number)):
        raise InputTypeError(f"{name} must be a number, got {x!r}")
    if not math.isfinite(float(x)):
        raise ParameterError(name, f"{name} must be a finite number, got {x!r}")
    return float(x)


@dataclass(frozen=True)
class Criterion:
    """A limit on one metric of a run: ``min <= value <= max`` over ``window``.

    Parameters
    ----------
    metric : str
        A metric of :func:`~rabc.simulation.metrics.metric_values` (:func:`is_metric`).
    max, min : float, optional
        The limits (at least one; finite; ``min <= max``).
    window : (float, float), optional
        ``[t0, t1]`` with ``0 <= t0 < t1``; default the whole run.

    Examples
    --------
    >>> c = Criterion("max_abs_error", max=2e-4, window=(50, 80))
    >>> c.label, c.limit, c.passes(1e-4), c.passes(float("nan"))
    ('max_abs_error over [50, 80] s', '<= 0.0002', True, False)
    >>> Criterion("max_abs_v", max=1.0, min=2.0)
    Traceback (most recent call last):
    ...
    rabc.errors.ParameterError: max = 1 is below min = 2
    """

    metric: str
    max: float | None = None
    min: float | None = None
    window: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if not is_metric(self.metric):
            raise ParameterError("metric", f"{self.metric!r} is not a metric; the metrics "
                                           f"are {metric_choices()}")
        for k in ("max", "min"):
            if getattr(self, k) is not None:
                object.__setattr__(self, k, _finite(k, getattr(self, k)))
        if self.max is None and self.min is None:
            raise ParameterError("max", "a criterion needs max = (an upper limit) or min = "
                                        "(a lower limit), or both")
        if self.max is not None and self.min is not None and self.max < self.min:
            raise ParameterError("max", f"max = {self.max:g} is below min = {self.min:g}")
        if self.window is not None:
            try:
                t0, t1 = (_finite("window", x) for x in self.window)
            except (TypeError, ValueError) as exc:
                if isinstance(exc, ParameterError):
                    raise
                raise InputTypeError(f"window must be a pair [t0, t1], got "
                                     f"{self.window!r}") from None
            if not 0 <= t0 < t1:
                raise ParameterError("window", f"window = [{t0:g}, {t1:g}] must satisfy "
                                               "0 <= t0 < t1")
            object.__setattr__(self, "window", (t0, t1))

    @property
    def label(self) -> str:
        """The metric and its window, as reports name the criterion."""
        if self.window is None:
            return self.metric
        return f"{self.metric} over [{self.window[0]:g}, {self.window[1]:g}] s"

    @property
    def limit(self) -> str:
        """The limits in words: ``<= 0.05``, ``>= 1``, or ``in [1, 2]``."""
        if self.min is None:
            return f"<= {self.max:g}"
        if self.max is None:
            return f">= {self.min:g}"
        return f"in [{self.min:g}, {self.max:g}]"

    def passes(self, value: float | None) -> bool:
        """``value`` is finite and within the limits."""
        if value is None or not math.isfinite(value):
            return False
        return ((self.max is None or value <= self.max)
                and (self.min is None or value >= self.min))

    def to_json(self) -> dict[str, object]:
        out: dict[str, object] = {"metric": self.metric}
        for k in ("max", "min"):
            if getattr(self, k) is not None:
                out[k] = getattr(self, k)
        if self.window is not None:
            out["window"] = list(self.window)
        return out

    @classmethod
    def from_json(cls, d: Mapping[str, object]) -> Criterion:
        w = d.get("window")
        return cls(str(d["metric"]), d.get("max"), d.get("min"),
                   None if w is None else tuple(w))


@dataclass(frozen=True)
class CriterionResult:
    """One criterion evaluated on one run: the metric's value and whether it holds."""

    criterion: Criterion
    value: float
    passed: bool

    def __str__(self) -> str:
        return f"{self.criterion.label} = {self.value:.4g} (limit: {self.criterion.limit})"


@dataclass(frozen=True)
class AcceptanceResult:
    """Every criterion of an :class:`Acceptance` evaluated on one run.

    ``finished`` says the run reached ``t_final``; it passes when it did and every criterion
    holds. It round-trips through JSON (:meth:`to_json`: the campaign stores keep it).
    """

    results: tuple[CriterionResult, ...]
    finished: bool = True

    @property
    def passed(self) -> bool:
        return self.finished and all(r.passed for r in self.results)

    def failures(self) -> list[CriterionResult]:
        """The criteria that do not hold."""
        return [r for r in self.results if not r.passed]

    def line(self) -> str:
        """One line: how many criteria hold, and each one that does not."""
        n, bad = len(self.results), self.failures()
        head = (f"acceptance {'met' if self.passed else 'NOT MET'} "
                f"({n - len(bad)} of {n} criteria hold")
        tail = "" if self.finished else "; the run did not reach t_final"
        return head + "".join(f"; FAILS {r}" for r in bad) + tail + ")"

    def to_json(self) -> dict[str, object]:
        return {"finished": self.finished,
                "criteria": [{**r.criterion.to_json(),
                              "value": r.value if math.isfinite(r.value) else None,
                              "passed": r.passed} for r in self.results]}

    @classmethod
    def from_json(cls, d: Mapping[str, object]) -> AcceptanceResult:
        out = []
        for c in d["criteria"]:
            crit = Criterion.from_json(c)
            v = c.get("value")
            out.append(CriterionResult(crit, float("nan") if v is None else float(v),
                                       bool(c["passed"])))
        return cls(tuple(out), bool(d.get("finished", True)))


@dataclass(frozen=True)
class Acceptance:
    """The criteria of a scenario's ``[acceptance]`` table, in the file's order."""

    criteria: tuple[Criterion, ...]

    def __bool__(self) -> bool:
        return bool(self.criteria)

    @property
    def labels(self) -> list[str]:
        return [c.label for c in self.criteria]

    def evaluate(self, result) -> AcceptanceResult:
        """Every criterion on ``result`` (a :class:`~rabc.simulation.result.Result`)."""
        cache: dict = {}
        out = []
        for c in self.criteria:
            if c.window not in cache:
                cache[c.window] = metric_values(result, c.window)
            v = float(cache[c.window].get(c.metric, math.nan))
            out.append(CriterionResult(c, v, c.passes(v)))
        return AcceptanceResult(tuple(out), bool(result.success))

    def unknown(self, names) -> list[Criterion]:
        """The criteria whose metric is not among ``names`` (those of a run of the loop: a
        criterion may name an estimate or a parameter the controller does not have)."""
        names = set(names)
        return [c for c in self.criteria if c.metric not in names]

    def to_json(self) -> list[dict[str, object]]:
        return [c.to_json() for c in self.criteria]

    @classmethod
    def from_json(cls, d: Sequence[Mapping[str, object]]) -> Acceptance:
        return cls(tuple(Criterion.from_json(c) for c in d))


def parse_acceptance(check, raw, t_final: float) -> Acceptance:
    """The ``[acceptance]`` table ``raw`` of a scenario, checked by ``check`` (the scenario's
    :class:`~rabc.scenarios.locations.Checker`): every error names ``file:line`` and the key.
    A window must lie within the run, ``[0, t_final]``."""
    path = ("acceptance",)
    if raw is None:
        return Acceptance(())
    if not isinstance(raw, dict):
        raise check.err(path, "must be a table of metric = { max = ..., min = ..., window = "
                              "[t0, t1] }")
    out = []
    for name, spec in raw.items():
        p = path + (name,)
        if not is_metric(name):
            raise check.err(p, f"{name!r} is not a metric; the metrics are "
                               f"{metric_choices()}")
        specs = spec if isinstance(spec, list) and spec else [spec]
        for i, s in enumerate(specs):
            q = p + (i,) if isinstance(spec, list) else p
            if not isinstance(s, dict):
                raise check.err(q, "must be a table { max = ..., min = ..., window = [t0, t1] }"
                                   " (or an array of them)")
            check.keys(s, q, CRITERION_KEYS)
            lim = {k: check.number(s[k], q + (k,)) for k in ("max", "min") if k in s}
            window = None
            if "window" in s:
                t0, t1 = check.numbers(s["window"], q + ("window",), 2, scalar_ok=False)
                if not 0 <= t0 < t1 or t1 > t_final * (1 + 1e-12):
                    raise check.err(q + ("window",),
                                    f"window = [{t0:g}, {t1:g}] lies outside the run [0, "
                                    f"{t_final:g}] s; it must satisfy 0 <= t0 < t1 <= "
                                    "t_final")
                window = (t0, t1)
            try:
                out.append(Criterion(name, lim.get("max"), lim.get("min"), window))
            except ParameterError as exc:
                raise check.err(q + ((exc.name,) if exc.name in s else ()), str(exc)) \
                    from None
    return Acceptance(tuple(out))


def wilson_interval(passed: int, n: int, z: float = Z95) -> tuple[float, float]:
    """The Wilson score interval of a pass share ``passed / n`` (95 % by default).

    It is the set of shares ``p`` with ``|passed/n - p| <= z sqrt(p (1 - p) / n)``; unlike
    ``p̂ ± z sqrt(p̂ (1 - p̂) / n)`` it stays in ``[0, 1]`` and is not empty when every run (or
    none) passes. ``n = 0`` gives ``(0, 1)``.

    Examples
    --------
    >>> lo, hi = wilson_interval(10, 10)
    >>> round(lo, 4), hi
    (0.7225, 1.0)
    >>> [round(x, 4) for x in wilson_interval(81, 263)]
    [0.2553, 0.3662]
    """
    if isinstance(passed, bool) or isinstance(n, bool) or not 0 <= passed <= n:
        raise ParameterError("passed", f"passed must satisfy 0 <= passed <= n, got "
                                       f"passed = {passed!r}, n = {n!r}")
    if n == 0:
        return 0.0, 1.0
    p, z2 = passed / n, z * z
    centre = (p + z2 / (2 * n)) / (1 + z2 / n)
    half = z / (1 + z2 / n) * math.sqrt(p * (1 - p) / n + z2 / (4 * n * n))
    # an end at 0 or 1 exactly where every run fails or passes (not a rounding error from it)
    lo = 0.0 if passed == 0 else max(0.0, centre - half)
    hi = 1.0 if passed == n else min(1.0, centre + half)
    return lo, hi


@dataclass(frozen=True)
class PassShare:
    """How many of ``n`` runs pass (one criterion, or all of them: ``label`` says which)."""

    label: str
    passed: int
    n: int

    @property
    def share(self) -> float:
        return self.passed / self.n if self.n else float("nan")

    @property
    def interval(self) -> tuple[float, float]:
        """The 95 % Wilson interval of the share (:func:`wilson_interval`)."""
        return wilson_interval(self.passed, self.n)

    def line(self) -> str:
        """``180 of 200 runs pass (90 %; 95 % interval 85.1 – 93.5 %)``."""
        lo, hi = self.interval
        return (f"{self.passed} of {self.n} runs pass ({100 * self.share:.3g} %; 95 % "
                f"interval {100 * lo:.3g} – {100 * hi:.3g} %)")


def pass_shares(criteria: Acceptance, results: Sequence[AcceptanceResult | None]
                ) -> tuple[PassShare, list[PassShare]]:
    """The runs that pass every criterion, and those that pass each one.

    ``results`` holds one entry per run: ``None`` for a run that could not be made (it
    passes nothing); a run that stopped early passes no criterion's count either, since its
    metrics are not those of the whole run.

    Examples
    --------
    >>> acc = Acceptance((Criterion("iae", max=1.0), Criterion("max_abs_v", max=5.0)))
    >>> r = [AcceptanceResult((CriterionResult(acc.criteria[0], a, a <= 1.0),
    ...                        CriterionResult(acc.criteria[1], b, b <= 5.0)))
    ...      for a, b in [(0.5, 1.0), (2.0, 1.0), (0.1, 9.0)]] + [None]
    >>> total, each = pass_shares(acc, r)
    >>> total.passed, total.n, [x.passed for x in each]
    (1, 4, [2, 2])
    """
    n = len(results)
    done = [r for r in results if r is not None and r.finished]
    each = [PassShare(c.label, sum(r.results[k].passed for r in done), n)
            for k, c in enumerate(criteria.criteria)]
    return PassShare("every criterion", sum(r.passed for r in done), n), each


def excess(result: AcceptanceResult | None) -> float:
    """How far a run is from passing: the largest excess of a value over its limit, relative
    to the limit (``0.5``: 50 % over; negative: the smallest margin of a run that passes);
    ``inf`` for a run that could not be made, stopped early or has a value that is not
    finite. The worst runs of a campaign are those with the largest excess.

    >>> c = Criterion("iae", max=2.0)
    >>> excess(AcceptanceResult((CriterionResult(c, 3.0, False),))), excess(None)
    (0.5, inf)
    """
    if result is None or not result.finished or not result.results:
        return math.inf
    worst = -math.inf
    for r in result.results:
        c, v = r.criterion, r.value
        if not math.isfinite(v):
            return math.inf
        for lim, sign in ((c.max, 1.0), (c.min, -1.0)):
            if lim is not None:
                worst = max(worst, sign * (v - lim) / (abs(lim) or 1.0))
    return worst
