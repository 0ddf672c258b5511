"""The motion metrics of a run: did the output run away, did the plant receive an input.

Two columns of every metrics row (:data:`MOTION_METRICS`), computed on the output grid (over a
window ``[t0, t1]``, on its points, ``t0`` being its first):

- ``runaway_ratio``: ``max |e| / (|e(t0)| + 2 max |y_d|)``, the tracking error against what an
  output that never moved would give (0 when both are 0, ``inf`` when only the latter is);
  NaN for fewer than two points or a reference that is not finite;
- ``max_abs_u``: ``max |u|``, the largest actuator output (after the dead-zone) the plant
  received; 0 means the command never left the dead-zone.

They are what :func:`rabc.analysis.health.health_warnings` reads to warn of a runaway and of a
plant without input, so a metrics row (a campaign's) carries those warnings too.

Examples
--------
An error growing to 20 under a reference of 0.5 from ``e(0) = 0``: ``20 / (0 + 2 · 0.5)``.

>>> t = np.linspace(0.0, 2.0, 5)
>>> vals = motion_values({"z1": 10 * t, "yd": 0.5 + 0 * t, "u": 0 * t}, slice(0, 5))
>>> vals["runaway_ratio"], vals["max_abs_u"]
(20.0, 0.0)
>>> motion_values({"z1": 10 * t, "yd": 0.5 + 0 * t}, slice(1, 5))  # from e = 5: 20 / (5 + 1)
{'runaway_ratio': 3.3333333333333335, 'max_abs_u': nan}
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

__all__ = ["MOTION_METRICS", "motion_values"]

#: The motion metrics every run has (see the module docstring).
MOTION_METRICS = ("runaway_ratio", "max_abs_u")


def motion_values(signals: Mapping[str, np.ndarray], grid: slice) -> Mapping[str, float]:
    """:data:`MOTION_METRICS` of ``signals`` (``z1``, ``yd``, ``u``) on the grid points
    ``grid``."""
    nan = float("nan")
    e, yd, u = (np.asarray(signals[k], dtype=float)[grid] if k in signals else np.zeros(0)
                for k in ("z1", "yd", "u"))
    ratio = nan
    if e.size > 1 and yd.size == e.size and np.all(np.isfinite(yd)) and not np.all(np.isnan(e)):
        still = float(abs(e[0])) + 2.0 * float(np.max(np.abs(yd)))  # an output that never moved
        err = float(np.nanmax(np.abs(e)))
        if still > 0:
            ratio = err / still
        elif not np.isnan(still):
            ratio = 0.0 if err == 0 else float("inf")
    return {"runaway_ratio": ratio, "max_abs_u": float(np.max(np.abs(u))) if u.size else nan}
