"""The couplings along a run: each ``g_i`` keeps its sign, away from zero.

A scenario's couplings are checked before the run at ``x0`` and on the operating region at
``t = 0``; a coupling that depends on time, or on a state that moves out of where it was
checked, can still cross zero during the run, where the controller divides by it. The
verdict of a run checks the sign of every ``g_i`` of the controller's nominal model at every
output point, and, when the scenario declares a state bound, on points of that region at
output times across the run. A run that stops early with a coupling fallen below
:data:`NEAR_ZERO` of its largest value along the run stopped at its zero.

Examples
--------
>>> import numpy as np
>>> from rabc.study import example2
>>> res = example2.loop("rabc").simulate(1.0)
>>> coupling_crossing(res, example2.system()) is None  # the paper's class: g_i = 1
True
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

__all__ = ["NEAR_ZERO", "CouplingCrossing", "coupling_crossing"]

#: A run that stopped with ``|g_i|`` below this share of its largest value stopped at its zero.
NEAR_ZERO = 1e-2
#: At most this many output times at which the state bound's points are checked.
REGION_TIMES = 100


@dataclass(frozen=True)
class CouplingCrossing:
    """Where a coupling crossed zero: ``g{index + 1}`` at ``time``, and how, in words."""

    index: int
    time: float
    message: str

    def __str__(self) -> str:
        return self.message


def _values(system, x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """``g(x_k, t_k)`` for the columns ``x_k`` of ``x`` (``(n, m)``), as ``(n, m)``."""
    n = system.n
    xs, ts = ca.SX.sym("x", n), ca.SX.sym("t")
    g = system.couplings([xs[i] for i in range(n)], ts)
    F = ca.Function("g", [xs, ts], [ca.vertcat(*map(ca.SX, g))])
    return np.asarray(F.map(x.shape[1])(x, np.asarray(t, dtype=float)[None, :]))


def _first_bad(row: np.ndarray) -> tuple[int, str] | None:
    top = float(np.nanmax(np.abs(row))) if np.isfinite(row).any() else 0.0
    zero = ~np.isfinite(row) | (np.abs(row) <= 1e-12 * max(1.0, top))
    flip = np.sign(row) != np.sign(row[0])
    bad = zero | flip
    if not bad.any():
        return None
    k = int(np.flatnonzero(bad)[0])
    return k, ("is 0" if zero[k] else "changes sign")


def coupling_crossing(result, system) -> CouplingCrossing | None:
    """The first coupling of ``system`` (the controller's nominal model) that crosses zero
    along ``result``, or ``None`` (also for a system without couplings, ``g_i = 1``)."""
    if getattr(system, "g", None) is None or result.time.size == 0:
        return None
    t = np.asarray(result.time, dtype=float)
    x = np.vstack([np.asarray(result.signals[f"x{i + 1}"], dtype=float)
                   for i in range(system.n)])
    g = _values(system, x, t)
    first = None
    for i, row in enumerate(g):
        bad = _first_bad(row)
        if bad is not None and (first is None or bad[0] < first[1]):
            first = (i, bad[0], bad[1])
    if first is not None:
        i, k, how = first
        xs = ", ".join(f"{v:.4g}" for v in x[:, k])
        return CouplingCrossing(i, float(t[k]), f"coupling g{i + 1} {how} at t = {t[k]:.4g} s "
                                f"(x = ({xs})): it must keep one sign, away from zero")
    if system.region is not None:
        found = _on_region(system, x[:, 0], t)
        if found is not None:
            return found
    if not result.success:
        for i, row in enumerate(g):
            top = float(np.max(np.abs(row)))
            if abs(row[-1]) < NEAR_ZERO * top:
                return CouplingCrossing(
                    i, float(t[-1]), f"coupling g{i + 1} fell to {abs(row[-1]) / top:.2g} of "
                    f"its largest value by t = {t[-1]:.4g} s, where the run stopped: it was "
                    "crossing zero, where the controller divides by it")
    return None


def _on_region(system, x0: np.ndarray, t: np.ndarray) -> CouplingCrossing | None:
    """The couplings on the state bound's points at up to :data:`REGION_TIMES` output times."""
    pts = system.sample_points(x0)
    times = t[np.unique(np.linspace(0, t.size - 1, min(t.size, REGION_TIMES)).astype(int))]
    m = len(pts)
    g = _values(system, np.tile(pts.T, (1, times.size)), np.repeat(times, m))
    for i, row in enumerate(g):
        bad = _first_bad(row)
        if bad is not None:
            k, how = bad
            xs = ", ".join(f"{v:.4g}" for v in pts[k % m])
            return CouplingCrossing(i, float(times[k // m]), f"coupling g{i + 1} {how} at "
                                    f"t = {times[k // m]:.4g} s on the state bound (x = ({xs})): "
                                    "it must keep one sign, away from zero, where the plant "
                                    "operates")
    return None
