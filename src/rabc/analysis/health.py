"""Health warnings of a run: what a rig engineer would not put on the hardware.

Read from the actuator-health and identifiability metrics (:mod:`rabc.simulation.metrics`),
with no configuration, and printed in the verdict line; they never change the exit status. A
campaign counts them over its runs. A warning is raised when

- the command sits on its limit in more than half the samples (``saturation_share`` >
  :data:`SATURATION_SHARE_MAX`);
- it reverses faster than :data:`REVERSALS_PER_MIN_MAX` times a minute, two a second on
  average (``reversals_per_min``);
- an adaptive law's gate never opened (``adaptation_active_share[<estimate>]`` = 0: its
  dead-band held the estimate still the whole run); the warning gives the error the loop
  reached (``max_abs_error``) and the settings that would open the gate;
- an estimate sits on its projection box in more than half the samples
  (``at_bound_share[<estimate>]`` > :data:`AT_BOUND_SHARE_MAX`), with the settings that
  would free it;
- an unknown parameter's term stays below :data:`~rabc.simulation.metrics.EXCITATION_MIN` of
  the channel it enters (``excitation[<parameter>]``): the run carries too little of it to
  identify it;

- the tracking error grows an order of magnitude beyond what an output that never moved
  would give: ``max |e| >`` :data:`RUNAWAY_FACTOR` ``(|e(0)| + 2 max |y_d|)`` (a runaway;
  ``runaway_ratio`` > :data:`RUNAWAY_FACTOR`);
- the plant never receives an input: the actuator output ``u`` is 0 at every point (the
  command never left the dead-zone: ``max_abs_u`` = 0), or the command ``v`` never changes
  (``tv_v`` = 0).

The last two are also read from the run's signals (:func:`motion_warnings`), which tell when
the runaway starts; the verdict of ``rabc simulate`` gives those in place of the metrics'.

Examples
--------
>>> [w.kind for w in health_warnings({"saturation_share": 0.9, "reversals_per_min": 300.0,
...                                    "excitation[alpha]": 1e-6})]
['saturation', 'reversals', 'unidentifiable']
>>> [w.kind for w in health_warnings({"runaway_ratio": 40.0, "max_abs_u": 0.0})]
['runaway', 'no_input']
>>> health_warnings({"saturation_share": 0.2, "excitation[alpha]": 0.4})
()
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..simulation.metrics import EXCITATION_MIN, per_estimate

__all__ = ["AT_BOUND_SHARE_MAX", "REVERSALS_PER_MIN_MAX", "RUNAWAY_FACTOR", "SATURATION_SHARE_MAX",
           "WARNING_KINDS", "HealthWarning", "count_warnings", "health_warnings",
           "motion_warnings"]

#: The command on its limit in more than this share of the samples is warned about.
SATURATION_SHARE_MAX = 0.5
#: Sign changes of the command per minute above which it is warned about (two a second).
REVERSALS_PER_MIN_MAX = 120.0
#: An estimate on its projection box in more than this share of the samples is pinned there.
AT_BOUND_SHARE_MAX = 0.5
#: A tracking error this many times ``|e(0)| + 2 max |y_d|`` (what an output that never moved
#: gives) is a runaway.
RUNAWAY_FACTOR = 10.0
#: The kinds of warning, in the order they are listed.
WARNING_KINDS = ("saturation", "reversals", "gate_never_open", "pinned_estimate",
                 "unidentifiable", "runaway", "no_input")


@dataclass(frozen=True)
class HealthWarning:
    """One warning: its kind (one of :data:`WARNING_KINDS`), what it is about (the metric's
    estimate or parameter, or ``"v"``) and the sentence the verdict line prints."""

    kind: str
    subject: str
    message: str

    def __str__(self) -> str:
        return self.message


def health_warnings(values: Mapping[str, float]) -> tuple[HealthWarning, ...]:
    """The warnings of a run from its metrics by name (:func:`~rabc.simulation.metrics.
    metric_values`, or a metrics row's columns); metrics that are missing or not finite
    give none."""
    out: list[HealthWarning] = []
    sat = _num(values.get("saturation_share"))
    if sat is not None and sat > SATURATION_SHARE_MAX:
        out.append(HealthWarning("saturation", "v", f"the command is on its limit in "
                                 f"{100 * sat:.0f} % of the samples, more than half"))
    rev = _num(values.get("reversals_per_min"))
    if rev is not None and rev > REVERSALS_PER_MIN_MAX:
        out.append(HealthWarning("reversals", "v", f"the command reverses {rev:.0f} times a "
                                 f"minute, more than {REVERSALS_PER_MIN_MAX:g}"))
    fam: dict[str, list[tuple[str, float]]] = {}
    for k, v in values.items():
        m = per_estimate(k)
        x = _num(v)
        if m and x is not None:
            fam.setdefault(m[0], []).append((m[1], x))
    err = _num(values.get("max_abs_error"))
    reached = f" (max |e| = {err:.3g})" if err is not None else ""
    for name, x in fam.get("adaptation_active_share", []):
        if x == 0:
            out.append(HealthWarning(
                "gate_never_open", name, f"the adaptation of {name} never opened: its "
                f"dead-band held it the whole run, wider than the error the loop "
                f"reached{reached}; to open it set [controller.adaptation] deadband below "
                "that error (a number), or declare the true measurement noise for "
                "deadband = \"auto\" ([simulation] noise), or remove the dead-band"))
    for name, x in fam.get("at_bound_share", []):
        if x > AT_BOUND_SHARE_MAX:
            out.append(HealthWarning(
                "pinned_estimate", name, f"{name} sits on its projection box in "
                f"{100 * x:.0f} % of the samples: the box may exclude the value the loop "
                f"needs, or noise drives the estimate against it; widen the box (the "
                f"parameter's min and max, Theta_max, or br_max and bl_min of "
                f"[controller.adaptation]) or add a dead-band (deadband = \"auto\")"))
    for name, x in fam.get("excitation", []):
        if x < EXCITATION_MIN:
            out.append(HealthWarning("unidentifiable", name, f"{name} is not identifiable from "
                                     f"this run: its term is {x:.2g} of the channel it enters, "
                                     f"below {EXCITATION_MIN:g}"))
    return tuple(out) + _motion(values)


def _motion(values: Mapping[str, float]) -> tuple[HealthWarning, ...]:
    """The runaway and no-input warnings of the motion metrics (the module docstring)."""
    out: list[HealthWarning] = []
    ratio = values.get("runaway_ratio")
    if (_num(ratio) is not None or ratio == math.inf) and ratio > RUNAWAY_FACTOR:
        err = _num(values.get("max_abs_error"))
        out.append(HealthWarning(
            "runaway", "z1", "the tracking error grows"
            f"{f' to {err:.3g}' if err is not None else ''}, {ratio:.3g} times what an output "
            "that never moved would give "
            f"(|e(0)| + 2 max |y_d|), more than {RUNAWAY_FACTOR:g}: the output runs away from "
            "the reference"))
    v = _num(values.get("max_abs_v"))
    if _num(values.get("max_abs_u")) == 0:
        out.append(HealthWarning("no_input", "u", "the actuator output u is 0 all run: the "
                                 f"command{f' (max |v| = {v:.3g})' if v is not None else ''} "
                                 "never left the dead-zone, so the plant received no input"))
    elif _num(values.get("tv_v")) == 0:
        out.append(HealthWarning("no_input", "v", "the command v never changes"
                                 f"{f' (|v| = {v:.3g})' if v is not None else ''}: the "
                                 "controller never acted"))
    return tuple(out)


def motion_warnings(signals: Mapping[str, np.ndarray], time: np.ndarray
                    ) -> tuple[HealthWarning, ...]:
    """The warnings read from a run's signals (``z1``, ``yd``, ``u``, ``v``: a
    :class:`~rabc.simulation.result.Result`'s ``signals``, on its ``time``): a runaway of the
    tracking error, and a plant that never received an input (see the module docstring).

    >>> t = np.linspace(0.0, 2.0, 5)
    >>> yd = 0.5 * np.sin(t)
    >>> [w.kind for w in motion_warnings({"z1": 100 * t - yd, "yd": yd, "u": 0 * t,
    ...                                   "v": 0.1 + 0 * t}, t)]
    ['runaway', 'no_input']
    >>> motion_warnings({"z1": 0.1 * yd, "yd": yd, "u": yd, "v": yd}, t)
    ()
    """
    out: list[HealthWarning] = []
    e, yd = (np.asarray(signals.get(k, ()), dtype=float) for k in ("z1", "yd"))
    if e.size > 1 and yd.size == e.size and np.all(np.isfinite(yd)):
        still = abs(e[0]) + 2.0 * float(np.max(np.abs(yd)))
        big = np.abs(e) > RUNAWAY_FACTOR * still
        if big.any():  # NaN compares False: a run with a NaN error stopped early, and says so
            k = int(np.flatnonzero(big)[0])
            out.append(HealthWarning(
                "runaway", "z1", f"the tracking error grows to {np.nanmax(np.abs(e)):.3g}, more "
                f"than {RUNAWAY_FACTOR:g} times what an output that never moved would give "
                f"(|e(0)| + 2 max |y_d| = {still:.3g}), from t = {float(time[k]):.4g} s on: the "
                "output runs away from the reference"))
    u, v = (np.asarray(signals.get(k, ()), dtype=float) for k in ("u", "v"))
    if u.size > 1 and np.all(u == 0):
        out.append(HealthWarning("no_input", "u", "the actuator output u is 0 all run: the "
                                 f"command (max |v| = {np.max(np.abs(v)) if v.size else 0:.3g}) "
                                 "never left the dead-zone, so the plant received no input"))
    elif v.size > 1 and np.ptp(v) == 0:
        out.append(HealthWarning("no_input", "v", f"the command v stays at {v[0]:.3g} all run: "
                                 "the controller never acted"))
    return tuple(out)


def count_warnings(runs: Iterable[Iterable[HealthWarning]]) -> Mapping[str, int]:
    """How many runs carry each kind of warning (every kind of :data:`WARNING_KINDS`, and
    ``"any"``: the runs with at least one).

    >>> count_warnings([health_warnings({"saturation_share": 0.9}), ()])
    {'saturation': 1, 'reversals': 0, 'gate_never_open': 0, 'pinned_estimate': 0, \
'unidentifiable': 0, 'runaway': 0, 'no_input': 0, 'any': 1}
    """
    out = dict.fromkeys(WARNING_KINDS, 0)
    out["any"] = 0
    for ws in runs:
        kinds = {w.kind for w in ws}
        for k in kinds:
            out[k] += 1
        out["any"] += bool(kinds)
    return out


def _num(v: object) -> float | None:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        return None
    return float(v) if math.isfinite(v) else None
