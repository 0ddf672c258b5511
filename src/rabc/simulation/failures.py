"""Where and why a continuous run failed, in words, with the partial result kept.

A run is one CVODES session; when it fails, what it reached is kept and the failure is
described: the state or signal that became NaN or Inf (with the time it starts, bisected), the
state that left its bound, the step budget that ran out, or the integrator's own failure. Only
a run that exceeds its step budget without failing is integrated again, in pieces, to say where
the budget ran out.
"""

from __future__ import annotations

import math
import re

import numpy as np

from .result import IntegratorStats, Status

__all__ = ["check_states", "describe_failure", "cvodes_flag", "locate_budget", "CHUNKS"]

#: Pieces of the horizon when a run that overran its step budget is integrated again.
CHUNKS = 16


def cvodes_flag(text: str) -> str:
    """The ``CV_...`` flag in a CasADi error message (or its last line)."""
    m = re.search(r"CV_[A-Z_]+", text)
    return m.group(0) if m else text.strip().splitlines()[-1][:200]


def check_states(xs: np.ndarray, names, bound: np.ndarray):
    """``(column, status, description)`` of the first non-finite or out-of-bound state, or
    ``None``."""
    with np.errstate(invalid="ignore"):
        if (np.abs(xs) <= bound.reshape(-1, 1)).all():  # NaN compares False: fast path
            return None
    bad = ~np.isfinite(xs)
    with np.errstate(invalid="ignore"):
        big = np.abs(xs) > bound.reshape(-1, 1)
    hit = bad | big
    if not hit.any():
        return None
    col = int(np.min(np.flatnonzero(hit.any(axis=0))))
    row = int(np.flatnonzero(hit[:, col])[0])
    if bad[row, col]:
        return col, Status.NONFINITE, f"state {names[row]} became NaN or Inf"
    return col, Status.STATE_BOUND, (f"state {names[row]} left the bound ±{bound[row]:g} "
                                     f"(state_bound; value {xs[row, col]:.4g})")


def describe_failure(loop, t_fail: float, t_last: float, s: np.ndarray, P: np.ndarray,
                     flag: str, stats: dict, total_steps: int, max_steps: int,
                     dt: float) -> tuple[Status, str]:
    """The status and message of an integrator failure at ``t_fail``.

    ``s`` is the last good state, at ``t_last``; ``dt`` the output step; ``total_steps`` the
    steps of the run so far.
    """
    def first_bad(t: float):
        sig = np.asarray(loop.signals_fn(t, s, P)).ravel()
        bad = np.flatnonzero(~np.isfinite(sig))
        if bad.size:
            return f"signal {loop.signal_names[bad[0]]}"
        rhs = np.asarray(loop.rhs(t, s, P)).ravel()
        bad = np.flatnonzero(~np.isfinite(rhs))
        return f"the derivative of state {loop.state_names[bad[0]]}" if bad.size else None

    # a value that turns NaN or Inf in time, with the last good state? probe from t_fail to
    # two output steps on, then bisect for the time it starts
    span = max(t_fail - t_last, 0.0) + 2.0 * dt
    probes = [t_fail + span * f for f in (0, 1e-12, 1e-9, 1e-6, 1e-3, 1e-2, 0.1, 0.25, 0.5, 1)]
    good = t_last
    for tp in probes:
        what = first_bad(tp)
        if what is None:
            good = tp
            continue
        lo, hi = good, tp
        if first_bad(lo) is None:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if first_bad(mid) is None:
                    lo = mid
                else:
                    hi = mid
        what = first_bad(hi)
        return Status.NONFINITE, (f"{what} became NaN or Inf at t = {hi:.6g} s; the integrator "
                                  f"stopped at t = {t_fail:.6g} s ({flag})")
    j = int(np.argmax(np.abs(s)))
    largest = (f"the largest state at t = {t_last:.6g} s was {loop.state_names[j]} = "
               f"{s[j]:.4g}")
    if "TOO_MUCH_WORK" in flag:
        return Status.STEP_BUDGET, (
            f"step budget exhausted at t = {t_fail:.6g} s: the remaining steps of max_steps = "
            f"{max_steps} did not reach the next output point after t = {t_last:.6g} s; "
            f"{largest}; the loop is likely unstable there, or too stiff for these gains (then "
            "raise max_steps)")
    if "RHSFUNC" in flag:
        return Status.NONFINITE, (
            f"the closed-loop right-hand side (or its Jacobian) became NaN or Inf at "
            f"t = {t_fail:.6g} s ({flag}); {largest}; the state may be escaping to infinity "
            "there")
    h = float(stats.get("hcur", float("nan")))
    step = f", step size {h:.3g}" if math.isfinite(h) else ""
    return Status.INTEGRATOR_FAILURE, (
        f"integrator failed at t = {t_fail:.6g} s ({flag}{step}); {largest}; the closed loop "
        "is likely unstable or ill-conditioned there")


def _call(run, t0: float, tout: np.ndarray, s: np.ndarray, P: np.ndarray, max_steps: int):
    """Run a session from ``(t0, s)``; ``(states, stats, None)`` or ``(None, stats, flag)``."""
    out = np.full((s.size, tout.size), np.nan, order="F")
    st, flag = run(t0, tout, s, P, max_steps, out)
    return (None if flag is not None else out), st, flag


def locate_budget(run, names, grid: np.ndarray, s0: np.ndarray, P: np.ndarray, opts,
                  bound: np.ndarray):
    """Integrate again in :data:`CHUNKS` pieces until ``opts.max_steps`` steps are used up.

    For a run that reached ``t_final`` with more than ``max_steps`` steps; ``run`` is the
    run's CVODES session (:func:`rabc.simulation.continuous.runner`), ``names`` its states'.
    The piece in which the budget runs out is redone one output step at a time. Returns
    ``(columns, stats, status, message)``: the states on ``grid[:columns.shape[1]]``.
    """
    N = grid.size - 1
    per = max(1, math.ceil(N / CHUNKS))
    budget = opts.max_steps
    cols, stats, used = [s0[:, None]], IntegratorStats(), 0
    k0, s = 0, s0
    while k0 < N:
        m = min(per, N - k0)
        xs, st, flag = _call(run, grid[k0], grid[k0 + 1:k0 + m + 1], s, P,
                             max(1, budget - used))
        stats = stats + IntegratorStats.from_cvodes(st)
        if flag is None and used + int(st["nsteps"]) <= budget:
            used += int(st["nsteps"])
            cols.append(xs)
            s, k0 = xs[:, -1], k0 + m
            continue
        # this piece overruns: one output step at a time
        for j in range(m):
            xs, st, flag = _call(run, grid[k0 + j], grid[k0 + j + 1:k0 + j + 2], s, P,
                                 max(1, budget - used))
            if flag is not None or used + int(st["nsteps"]) > budget:
                count = (f"more than {budget}" if flag is not None
                         else str(used + int(st["nsteps"])))
                msg = (f"step budget exhausted at t = {grid[k0 + j]:.6g} s: the next output "
                       f"step would bring the count to {count} (max_steps = {budget}); raise "
                       "max_steps, or the loop is too stiff for these gains")
                stats = IntegratorStats(**{**stats.as_dict(), "nsteps": used})
                return np.hstack(cols), stats, Status.STEP_BUDGET, msg
            used += int(st["nsteps"])
            bad = check_states(xs, names, bound)
            if bad is not None:
                return (np.hstack(cols), stats, bad[1],
                        f"{bad[2]} at t = {grid[k0 + j + 1]:.6g} s")
            cols.append(xs)
            s = xs[:, -1]
        k0 += m
    return np.hstack(cols), stats, Status.SUCCESS, "ok"
