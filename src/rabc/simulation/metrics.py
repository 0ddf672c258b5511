"""The metrics of a run, and the metrics table (``metrics.csv``).

Every run gets the same columns: whether it succeeded and how it ended, the horizon reached,
``max |e|``, the RMS error, IAE ``∫|e|``, ISE ``∫e²``, ``max |v|``, the total variation of the
command ``TV(v)`` (a chattering index), ``∫v²`` and the integrator's step count (a sampled-data
run adds ``samples``, the controller's samples, and leaves ``nsteps`` empty unless its plant
integrator's steps are counted: the fixed-step ``rk4`` one). Windowed maxima
``max |e|`` over ``[t0, t1]`` are added for the windows a caller asks for (a scenario's
``[metrics] windows``, the paper's windows in the study): the column is
``max_abs_error_<t0>_<t1>``. A window the run does not cover (it ends after the run's last
time, e.g. because the run stopped early) is left empty rather than given a made-up number.
Given a certificate (:func:`rabc.certify`, e.g. through :class:`rabc.Outcome`), its columns
are added. A row is a :class:`Metrics` record.

**Actuator health and identifiability** (the last columns; :data:`HEALTH_METRICS` and the
per-estimate families :data:`PER_ESTIMATE_METRICS`) are measured at the controller's sample
instants ``t_k = k Ts``, ``k = 0 … N−1`` (the rows of ``signals.csv`` at those times), on the
command as applied, ``v`` (after the delay and the limit); a continuous run uses every point of
its output grid:

- ``saturation_share``: the share of samples with ``|v_k| >= v_max (1 − 1e-9)`` (0 without a
  limit ``v_max``);
- ``reversals_per_min``: the sign changes of ``v`` between consecutive nonzero samples, per
  minute of the samples' span (``N Ts`` sampled, ``t_last − t_first`` on a continuous grid);
- ``tv_per_sample``: ``Σ |v_k − v_{k−1}|`` over the number of differences;
- ``max_rate``: ``max |v_k − v_{k−1}| / Ts`` (the grid step on a continuous grid);
- ``adaptation_active_share[<estimate>]``: per adaptive law, named by the estimate it drives
  (``theta_hat[0]``, ``Theta_hat[1]``, ``eta_hat[0]``), the share of samples its gate is open
  (its dead-band factor ``adapt_gain`` is above 0; a law without a dead-band is always open);
- ``at_bound_share[<estimate>]``: per projected estimate, the share of samples it sits on or
  beyond its box ``[min, max]`` (within ``1e-9`` of the edge's size), where the projection holds
  it;
- ``excitation[<parameter>]``: per unknown parameter the controller estimates (the plant's
  ``θ`` entries by their names, ``theta[0]`` when unnamed; the dead-zone's ``eta[j]``), the RMS
  over the samples of the term it contributes, with its true value, against the RMS of the
  channel it enters: ``θ_m φ_im(x)`` against ``ẋ_i`` (the largest over the rows ``i``), and
  ``η_j ω_j(v)`` against the plant input ``u``. Below :data:`EXCITATION_MIN` the run carries too
  little of the parameter to identify it;
- ``estimation_max_error[<state>]``, ``estimation_rms_error[<state>]`` (a run whose law reads
  an estimator's ``x̂``): ``max |x̂_i − x_i|`` and its RMS over the samples, the estimate the
  law read at ``t_k`` against the true state there;
- ``mean_nis`` (a run with an EKF): the mean over the samples of the normalised innovation
  squared ``ν_kᵀ S_k⁻¹ ν_k``; a consistent filter's is near the number of outputs.

The **motion** metrics ``runaway_ratio`` and ``max_abs_u`` (:mod:`rabc.simulation.motion`)
follow, on the output grid.

:func:`metric_values` gives every scalar metric of a run by name, over a window or the whole
run; the per-estimate families are there for the estimates and parameters the run has. For
each window ``[t0, t1]`` a caller asks for, the command's health metrics over it are columns
too, as the windowed maxima are: ``<metric>_<t0>_<t1>`` (``tv_per_sample_50_80``).
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._io import atomic_write_text
from ..errors import InputTypeError, ParameterError
from .motion import MOTION_METRICS, motion_values

__all__ = [
    "BASE_METRICS",
    "ESTIMATION_METRICS",
    "EXCITATION_MIN",
    "HEALTH_METRICS",
    "METRIC_NAMES",
    "MOTION_METRICS",
    "PER_ESTIMATE_METRICS",
    "CertificateMetrics",
    "EstimateTrace",
    "ExcitationTrace",
    "HealthInputs",
    "Metrics",
    "WindowError",
    "check_windows",
    "integral",
    "is_health_metric",
    "metric_values",
    "metrics",
    "per_estimate",
    "sample_points",
    "window_key",
    "write_metrics_csv",
]

#: The columns every run has, before the windows and the certificate's.
BASE_METRICS = ("success", "status", "t_final", "max_abs_error", "rms_error", "iae", "ise",
                "max_abs_v", "tv_v", "int_v2", "nsteps")
#: The actuator-health metrics of the command (see the module docstring).
HEALTH_METRICS = ("saturation_share", "reversals_per_min", "tv_per_sample", "max_rate")
#: Every scalar metric every run has, by name (:func:`metric_values`).
METRIC_NAMES = ("max_abs_error", "rms_error", "iae", "ise", "max_abs_v", "tv_v", "int_v2",
                *HEALTH_METRICS, *MOTION_METRICS)
#: The families of metrics per estimate or parameter: ``<family>[<name>]``, e.g.
#: ``at_bound_share[theta_hat[0]]``, ``excitation[sigma]``.
PER_ESTIMATE_METRICS = ("adaptation_active_share", "at_bound_share", "excitation",
                        "estimation_max_error", "estimation_rms_error")
#: The metrics of a state estimator's consistency (a run with an EKF).
ESTIMATION_METRICS = ("mean_nis",)
#: ``|v| >= v_max (1 − SATURATION_TOL)`` is on the limit.
SATURATION_TOL = 1e-9
#: Below this excitation (the parameter's term against its channel) a parameter is not
#: identifiable from the run.
EXCITATION_MIN = 1e-3


def window_key(t0: float, t1: float) -> str:
    """The column of ``max |e|`` over ``[t0, t1]``.

    >>> window_key(50.0, 80.0), window_key(0.5, 2)
    ('max_abs_error_50_80', 'max_abs_error_0.5_2')
    """
    return f"max_abs_error_{t0:g}_{t1:g}"


def check_windows(windows: Iterable) -> tuple[tuple[float, float], ...]:
    """``windows`` as a tuple of ``(t0, t1)`` pairs with ``0 <= t0 < t1``."""
    out = []
    for k, w in enumerate(windows):
        try:
            t0, t1 = (float(v) for v in w)
        except (TypeError, ValueError):
            raise InputTypeError(f"windows[{k}] must be a pair [t0, t1], got {w!r}") from None
        if not (math.isfinite(t0) and math.isfinite(t1) and 0 <= t0 < t1):
            raise ParameterError("windows", f"windows[{k}] = [{t0:g}, {t1:g}] must satisfy "
                                            "0 <= t0 < t1")
        out.append((t0, t1))
    return tuple(out)


def integral(y: np.ndarray, x: np.ndarray) -> float:
    """``∫ y dx`` by the trapezoid rule on the grid ``x``."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x))) if x.size > 1 else 0.0


@dataclass(frozen=True)
class EstimateTrace:
    """What the health metrics read of one estimate beside the signals.

    Attributes
    ----------
    name : str
        The estimate's signal (``"theta_hat[0]"``).
    gate : str or None
        The signal of its law's gate (the dead-band factor ``"adapt_gain[0]"``); ``None``: the
        law has no gate (always open).
    box : tuple of two float, or None
        Its projection box ``(min, max)``; ``None``: not projected.
    """

    name: str
    gate: str | None = None
    box: tuple[float, float] | None = None


@dataclass(frozen=True)
class ExcitationTrace:
    """One unknown parameter's term in each channel it enters, at the sample instants.

    Attributes
    ----------
    name : str
        The parameter (``"sigma"``, ``"theta[0]"``, ``"eta[1]"``).
    terms, channels : ndarray, shape (rows, K)
        Its term (with its true value) and the channel it enters (``ẋ_i``, or the plant input
        ``u``), one row per channel, at the :func:`sample_points` of the run.
    """

    name: str
    terms: np.ndarray
    channels: np.ndarray


@dataclass(frozen=True)
class HealthInputs:
    """What a run's health metrics need beyond its signals and options: its estimates (gates,
    boxes) and its unknown parameters' terms (see the module docstring)."""

    estimates: tuple[EstimateTrace, ...] = ()
    excitation: tuple[ExcitationTrace, ...] = ()


def sample_points(result) -> slice:
    """The points of ``result.time`` at the controller's sample instants ``t_k = k Ts``,
    ``k = 0 … N−1`` (every grid point of a continuous run), as a slice of the grid."""
    if getattr(result.options, "Ts", None) is None or not result.stats.samples:
        return slice(0, result.time.size)
    m = result.options.substeps
    return slice(0, int(result.stats.samples) * m, m)


def _window_slice(times: np.ndarray, window: tuple[float, float] | None) -> slice:
    """The points of the sorted ``times`` in ``window`` (all of them when ``None``)."""
    if window is None:
        return slice(0, times.size)
    lo = int(np.searchsorted(times, window[0] - 1e-12, "left"))
    return slice(lo, max(lo, int(np.searchsorted(times, window[1] + 1e-12, "right"))))


def _compose(outer: slice, inner: slice, n: int) -> slice:
    """The grid points ``outer[inner]`` as one slice of a grid of ``n`` points."""
    r = range(n)[outer][inner]
    return slice(r.start, r.stop, r.step)


def _limit(result) -> float | None:
    return getattr(result.options, "saturation", None)


def _command_health(result, idx: slice) -> dict[str, float]:
    """The metrics of :data:`HEALTH_METRICS` on the samples ``idx``."""
    nan = float("nan")
    v = np.asarray(result.signals["v"])[idx] if "v" in result.signals else np.zeros(0)
    t = result.time[idx]
    if v.size == 0:
        return dict.fromkeys(HEALTH_METRICS, nan)
    lim = _limit(result)
    sat = float(np.mean(np.abs(v) >= lim * (1 - SATURATION_TOL))) if lim is not None else 0.0
    nz = np.sign(v[v != 0])
    reversals = int(np.count_nonzero(nz[1:] != nz[:-1]))
    sampled = bool(result.stats.samples) and hasattr(result.options, "Ts")
    span = v.size * result.options.Ts if sampled else float(t[-1] - t[0])
    per_min = reversals / (span / 60.0) if span > 0 else (0.0 if reversals == 0 else nan)
    dv = np.abs(np.diff(v))
    if dv.size == 0:
        tv_k, rate = nan, nan
    else:
        tv_k = float(np.sum(dv) / dv.size)
        rate = float(np.max(dv / (result.options.Ts if sampled else np.diff(t))))
    return {"saturation_share": sat, "reversals_per_min": float(per_min),
            "tv_per_sample": tv_k, "max_rate": rate}


def _estimate_health(result, idx: slice, sel: slice) -> dict[str, float]:
    """``adaptation_active_share[…]``, ``at_bound_share[…]`` and ``excitation[…]`` on the grid
    points ``idx`` (``sel``: which of the run's :func:`sample_points` they are)."""
    h = getattr(result, "health", None)
    if h is None:
        return {}
    out: dict[str, float] = {}
    for e in h.estimates:
        if e.gate is not None:
            g = np.asarray(result.signals[e.gate])[idx]
            out[f"adaptation_active_share[{e.name}]"] = (float(np.mean(g > 0)) if g.size
                                                         else float("nan"))
        else:
            out[f"adaptation_active_share[{e.name}]"] = (
                1.0 if len(range(result.time.size)[idx]) else float("nan"))
    for e in h.estimates:
        if e.box is not None:
            lo, hi = e.box
            est = np.asarray(result.signals[e.name])[idx]
            tol = SATURATION_TOL * max(abs(lo), abs(hi))
            on = (est >= hi - tol) | (est <= lo + tol)
            out[f"at_bound_share[{e.name}]"] = float(np.mean(on)) if est.size else float("nan")
    for x in h.excitation:
        out[f"excitation[{x.name}]"] = _excitation(x.terms[:, sel], x.channels[:, sel])
    return out


def _excitation(terms: np.ndarray, channels: np.ndarray) -> float:
    """The largest over the rows of ``RMS(term) / RMS(channel)`` (0 where the term is 0)."""
    if terms.shape[1] == 0:
        return float("nan")
    best = 0.0
    for a, b in zip(terms, channels, strict=True):
        ra, rb = math.sqrt(float(np.mean(a**2))), math.sqrt(float(np.mean(b**2)))
        if ra > 0:
            best = max(best, ra / rb if rb > 0 else math.inf)
    return best


def metric_values(result, window: tuple[float, float] | None = None) -> Mapping[str, float]:
    """Every scalar metric of ``result`` by name, over ``window = (t0, t1)`` (the whole run
    when ``None``).

    The names are :data:`METRIC_NAMES` and, for the estimates and parameters the run has,
    ``<family>[<name>]`` of :data:`PER_ESTIMATE_METRICS` (see the module docstring). The
    tracking and command metrics are computed on the grid points in the window, the health
    metrics on the sample instants in it; over the whole run they equal :func:`metrics`'
    columns. A window that holds no point, or that the run does not reach (it ends before
    ``t1``), gives NaN for every metric; one that is not a pair ``0 <= t0 < t1`` raises
    :class:`~rabc.errors.ParameterError`.

    Examples
    --------
    >>> from rabc.study import example2
    >>> res = example2.loop("rabc").simulate(2.0)
    >>> vals = metric_values(res)
    >>> vals["max_abs_error"] == res.max_abs_error(), vals["saturation_share"]
    (True, 0.0)
    >>> sorted(k for k in vals if k.startswith("excitation"))
    ['excitation[eta[0]]', 'excitation[eta[1]]', 'excitation[sigma]']
    >>> metric_values(res, (1.0, 2.0))["max_abs_error"] == res.max_abs_error(1.0, 2.0)
    True
    """
    t = result.time
    t_end = float(t[-1]) if t.size else 0.0
    if window is not None:
        ((_, t1),) = check_windows([window])
        if t1 > t_end + 1e-9 * max(1.0, abs(t_end)):
            return {k: float("nan") for k in _names(result)}
    grid = _window_slice(t, window)
    e = np.asarray(result.signals["z1"])[grid]
    v = (np.asarray(result.signals["v"]) if "v" in result.signals else np.zeros(0))
    tw = t[grid]
    vw = v[grid] if v.size == t.size else v
    span = float(tw[-1] - tw[0]) if tw.size > 1 else 1.0
    nan = float("nan")
    out = {
        "max_abs_error": float(np.max(np.abs(e))) if e.size else nan,
        "rms_error": math.sqrt(integral(e**2, tw) / span) if e.size else nan,
        "iae": integral(np.abs(e), tw) if e.size else nan,
        "ise": integral(e**2, tw) if e.size else nan,
        "max_abs_v": float(np.max(np.abs(vw))) if vw.size else nan,
        "tv_v": float(np.sum(np.abs(np.diff(vw)))) if vw.size else nan,
        "int_v2": integral(vw**2, tw) if vw.size == tw.size and vw.size else nan,
    }
    pts = sample_points(result)
    sel = _window_slice(t[pts], window)
    idx = _compose(pts, sel, t.size)
    out.update(_command_health(result, idx))
    out.update(_estimate_health(result, idx, sel))
    out.update(_state_estimation(result, idx, sel))
    out.update(motion_values(result.signals, grid))
    return out


def _state_estimation(result, idx: slice, sel: slice) -> dict[str, float]:
    """The estimator's metrics on the samples ``idx`` (none for a run without one)."""
    est = result.extra.get("estimation") if result.extra else None
    if not est:
        return {}
    out: dict[str, float] = {}
    nan = float("nan")
    for i, nm in enumerate(est["states"]):
        err = (np.asarray(result.signals[f"x{i + 1}_hat"])[idx]
               - np.asarray(result.signals[f"x{i + 1}"])[idx])
        out[f"estimation_max_error[{nm}]"] = float(np.max(np.abs(err))) if err.size else nan
        out[f"estimation_rms_error[{nm}]"] = (math.sqrt(float(np.mean(err ** 2))) if err.size
                                              else nan)
    if est["kind"] == "ekf":
        nis = np.asarray(est["nis"])[sel]
        out["mean_nis"] = float(np.mean(nis)) if nis.size else nan
    return out


def _names(result) -> list[str]:
    return list(metric_values(result))


@dataclass(frozen=True)
class WindowError:
    """``max |e|`` over ``[t0, t1]``; ``value`` is ``None`` when the run does not cover the
    window (it ended before ``t1``)."""

    t0: float
    t1: float
    value: float | None

    @property
    def key(self) -> str:
        """Its column, :func:`window_key`."""
        return window_key(self.t0, self.t1)


@dataclass(frozen=True)
class CertificateMetrics:
    """The certificate's columns of a metrics row (see :meth:`rabc.Certificate.metrics`).

    Attributes
    ----------
    applies : bool
        A certificate applies to the controller; when not, only ``gain_lambda_min`` is set.
    ok : bool or None
        Theorem 1 holds along the run (``None`` where none applies).
    worst_margin, worst_time, growth_58 : float or None
        The smallest margin of (57)/(58) in units of its tolerance, where it occurs, and the
        largest growth of ``V_n`` allowed by (58).
    assumption_violations : str or None
        The assumptions the run violates, ``"; "``-separated.
    gain_lambda_min : float or None
        ``λ_min(Λ)`` of the gain condition (53) (``None`` for a design without one).
    """

    applies: bool
    ok: bool | None = None
    worst_margin: float | None = None
    worst_time: float | None = None
    growth_58: float | None = None
    assumption_violations: str | None = None
    gain_lambda_min: float | None = None

    def columns(self) -> list[tuple[str, object]]:
        """``(column, value)`` in the order of ``metrics.csv``."""
        return [("gain_lambda_min", self.gain_lambda_min),
                ("certificate_ok", self.ok if self.applies else "n/a"),
                ("certificate_worst_margin", self.worst_margin),
                ("certificate_worst_time", self.worst_time),
                ("certificate_growth_58", self.growth_58),
                ("assumption_violations", self.assumption_violations)]



@dataclass(frozen=True)
class Metrics:
    """The metrics of one run: one row of ``metrics.csv`` (see the module docstring).

    Columns are also reachable by name (:meth:`column`), the names a scenario's
    ``rank_by`` and ``[tune]`` constraints use. It round-trips through JSON
    (:meth:`to_json`, :meth:`from_json`: the campaign stores keep it so).

    Examples
    --------
    >>> m = Metrics(True, "success", 2.0, 0.1, 0.05, 0.1, 0.01, 3.0, 4.0, 5.0, 120,
    ...             windows=(WindowError(1.0, 2.0, 0.02),))
    >>> m.column("max_abs_error_1_2"), Metrics.from_json(m.to_json()) == m
    (0.02, True)
    """

    success: bool
    status: str
    t_final: float
    max_abs_error: float
    rms_error: float
    iae: float
    ise: float
    max_abs_v: float
    tv_v: float
    int_v2: float
    nsteps: int | None
    samples: int | None = None
    windows: tuple[WindowError, ...] = ()
    certificate: CertificateMetrics | None = None
    health: tuple[tuple[str, float], ...] = ()
    """The actuator-health and identifiability metrics, ``(name, value)`` in order."""

    def window(self, t0: float, t1: float) -> float | None:
        """``max |e|`` over ``[t0, t1]`` (``None`` when the run does not cover it)."""
        return self.column(window_key(t0, t1))

    def columns(self) -> list[tuple[str, object]]:
        """``(column, value)`` in the order of ``metrics.csv``."""
        out: list[tuple[str, object]] = [(k, getattr(self, k)) for k in BASE_METRICS]
        if self.samples is not None:
            out.append(("samples", self.samples))
        out += [(w.key, w.value) for w in self.windows]
        if self.certificate is not None:
            out += self.certificate.columns()
        out += list(self.health)
        return out

    def column(self, name: str) -> object:
        """The value of the column ``name`` (``KeyError`` naming the columns there are)."""
        for k, v in self.columns():
            if k == name:
                return v
        raise KeyError(f"no metric {name!r}; available: "
                       f"{', '.join(k for k, _ in self.columns())}")

    def to_json(self) -> dict[str, object]:
        """The columns as a JSON object (plain Python numbers)."""
        return {k: _plain(v) for k, v in self.columns()}

    @classmethod
    def from_json(cls, row: Mapping[str, object]) -> Metrics:
        """The inverse of :meth:`to_json` (also reads the rows of older stores)."""
        windows = []
        for k, v in row.items():
            m = _WINDOW.fullmatch(k)
            if m:
                windows.append(WindowError(float(m[1]), float(m[2]), v))
        cert = (_certificate_of(row) if "certificate_ok" in row or "gain_lambda_min" in row
                else None)
        health = tuple((k, v) for k, v in row.items() if is_health_metric(k))
        return cls(*(row[k] for k in BASE_METRICS), samples=row.get("samples"),
                   windows=tuple(windows), certificate=cert, health=health)


_WINDOW = re.compile(r"max_abs_error_([^_]+)_([^_]+)")
_HEALTH_WINDOW = re.compile(r"(" + "|".join(HEALTH_METRICS) + r")_([^_]+)_([^_]+)")
_FAMILY = re.compile(r"(" + "|".join(PER_ESTIMATE_METRICS) + r")\[(.+)\]")


def per_estimate(name: str) -> tuple[str, str] | None:
    """``(family, name)`` of a per-estimate metric (``None`` for any other name).

    >>> per_estimate("at_bound_share[theta_hat[0]]"), per_estimate("tv_v")
    (('at_bound_share', 'theta_hat[0]'), None)
    """
    m = _FAMILY.fullmatch(name)
    return (m[1], m[2]) if m else None


def is_health_metric(name: str) -> bool:
    """``name`` is one of :data:`HEALTH_METRICS`, :data:`MOTION_METRICS` or of a
    :data:`PER_ESTIMATE_METRICS` family.

    >>> is_health_metric("saturation_share"), is_health_metric("excitation[sigma]")
    (True, True)
    >>> is_health_metric("tv_per_sample_50_80"), is_health_metric("max_abs_error_50_80")
    (True, False)
    >>> is_health_metric("excitation"), is_health_metric("tv_v")
    (False, False)
    """
    return (name in HEALTH_METRICS or name in ESTIMATION_METRICS or name in MOTION_METRICS
            or _FAMILY.fullmatch(name) is not None or _HEALTH_WINDOW.fullmatch(name) is not None)


def _certificate_of(row: Mapping[str, object]) -> CertificateMetrics:
    ok = row.get("certificate_ok")
    return CertificateMetrics(applies=ok != "n/a", ok=None if ok == "n/a" else ok,
                              worst_margin=row.get("certificate_worst_margin"),
                              worst_time=row.get("certificate_worst_time"),
                              growth_58=row.get("certificate_growth_58"),
                              assumption_violations=row.get("assumption_violations"),
                              gain_lambda_min=row.get("gain_lambda_min"))


def _plain(v: object) -> object:
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    return float(v)


def metrics(result, windows: Sequence[tuple[float, float]] = (),
            certificate: CertificateMetrics | None = None) -> Metrics:
    """The metrics of ``result`` (see the module docstring), with the columns of its
    ``certificate`` (:meth:`rabc.Certificate.metrics`) when one is given."""
    t = result.time
    t_end = float(t[-1]) if t.size else 0.0
    sampled = bool(result.stats.samples)  # the controller's samples; plant steps if counted
    wins = []
    for t0, t1 in check_windows(windows):
        covered = t.size > 0 and t1 <= t_end + 1e-9 * max(1.0, abs(t_end))
        wins.append(WindowError(t0, t1, result.max_abs_error(t0, t1) if covered else None))
    vals = metric_values(result)
    tracking = BASE_METRICS[3:-1]  # max_abs_error … int_v2
    return Metrics(
        bool(result.success), result.status.label, t_end, *(vals[k] for k in tracking),
        nsteps=(int(result.stats.nsteps) or None) if sampled else int(result.stats.nsteps),
        samples=int(result.stats.samples) if sampled else None,
        windows=tuple(wins),
        certificate=certificate,
        health=tuple((k, x) for k, x in vals.items() if k not in tracking)
        + tuple((f"{k}_{t0:g}_{t1:g}", metric_values(result, (t0, t1))[k] if w.value is not None
                 else None) for (t0, t1), w in zip(check_windows(windows), wins, strict=True)
                for k in HEALTH_METRICS),
    )


def _cell(v: object) -> object:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return v


def write_metrics_csv(path, rows: Sequence[Metrics],
                      labels: Sequence[Mapping[str, str]] = ()) -> None:
    """Write metrics rows as CSV, atomically (a crash leaves no partial file).

    ``labels`` (one per row, e.g. ``{"example": "example1", "controller": "rabc"}``) come
    first. Empty cells mark values that do not apply (a window the run does not cover, a
    certificate that does not apply).
    """
    if labels and len(labels) != len(rows):
        raise ValueError(f"write_metrics_csv: {len(labels)} labels for {len(rows)} rows")
    dicts = [{**(labels[i] if labels else {}), **dict(m.columns())} for i, m in enumerate(rows)]
    cols: list[str] = []
    for row in dicts:
        cols += [k for k in row if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, restval="")
    w.writeheader()
    for row in dicts:
        w.writerow({k: _cell(v) for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())
