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
  identify it.

Examples
--------
>>> [w.kind for w in health_warnings({"saturation_share": 0.9, "reversals_per_min": 300.0,
...                                    "excitation[alpha]": 1e-6})]
['saturation', 'reversals', 'unidentifiable']
>>> health_warnings({"saturation_share": 0.2, "excitation[alpha]": 0.4})
()
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

from ..simulation.metrics import EXCITATION_MIN, per_estimate

__all__ = ["AT_BOUND_SHARE_MAX", "REVERSALS_PER_MIN_MAX", "SATURATION_SHARE_MAX",
           "WARNING_KINDS", "HealthWarning", "count_warnings", "health_warnings"]

#: The command on its limit in more than this share of the samples is warned about.
SATURATION_SHARE_MAX = 0.5
#: Sign changes of the command per minute above which it is warned about (two a second).
REVERSALS_PER_MIN_MAX = 120.0
#: An estimate on its projection box in more than this share of the samples is pinned there.
AT_BOUND_SHARE_MAX = 0.5
#: The kinds of warning, in the order they are listed.
WARNING_KINDS = ("saturation", "reversals", "gate_never_open", "pinned_estimate",
                 "unidentifiable")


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
    return tuple(out)


def count_warnings(runs: Iterable[Iterable[HealthWarning]]) -> Mapping[str, int]:
    """How many runs carry each kind of warning (every kind of :data:`WARNING_KINDS`, and
    ``"any"``: the runs with at least one).

    >>> count_warnings([health_warnings({"saturation_share": 0.9}), ()])
    {'saturation': 1, 'reversals': 0, 'gate_never_open': 0, 'pinned_estimate': 0, \
'unidentifiable': 0, 'any': 1}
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
