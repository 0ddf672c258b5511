"""Continuous-time simulation of a closed loop with CVODES."""

from __future__ import annotations

import math
import re
import time as _time
from collections.abc import Mapping

import numpy as np

from . import _validate as V
from .closedloop import ClosedLoop
from .result import Result

__all__ = ["simulate"]


def simulate(
    loop: ClosedLoop,
    t_final: float = 80.0,
    *,
    dt: float = 0.01,
    rtol: float = 1e-8,
    atol: float = 1e-10,
    params: Mapping[str, object] | None = None,
    x0=None,
    xi0=None,
    max_steps: int = 2_000_000,
    state_bound: float = 1e8,
    chunks: int = 16,
    example: str = "",
    **kwargs,
) -> Result:
    """Simulate ``loop`` on ``[0, t_final]`` and log every signal on a grid of step ``dt``.

    The horizon is integrated in ``chunks`` pieces by one CVODES integrator (BDF, exact
    Jacobian from AD). Between pieces the run is checked; it stops with ``success=False``
    and a message naming the time and the signal when a value is NaN or Inf, a state leaves
    ``±state_bound``, the integrator fails, or ``max_steps`` steps are used up. The partial
    result up to that point is kept.

    Parameters
    ----------
    loop : ClosedLoop
    t_final : float
        Horizon, > 0.
    dt : float
        Output grid step, > 0 (adjusted down so that it divides ``t_final``).
    rtol, atol : float
        CVODES tolerances.
    params : mapping, optional
        Overrides of any plant or controller parameter by name.
    x0, xi0 : array_like, optional
        Initial plant and controller states.
    max_steps : int
        Budget of integrator steps for the whole run.
    state_bound : float
        A run stops when any state exceeds this in magnitude.
    chunks : int
        Number of integration pieces (checks happen between them).

    Returns
    -------
    Result
    """
    V.no_extra("simulate()", kwargs)
    t_final = V.positive("t_final", t_final)
    dt = V.positive("dt", dt)
    rtol = V.positive("rtol", rtol)
    atol = V.positive("atol", atol)
    state_bound = V.positive("state_bound", state_bound)
    if int(max_steps) < 1:
        raise ValueError(f"max_steps must be >= 1, got {max_steps}")
    if int(chunks) < 1:
        raise ValueError(f"chunks must be >= 1, got {chunks}")
    n_int = max(1, math.ceil(t_final / dt - 1e-9))
    dt = t_final / n_int
    per = max(1, math.ceil(n_int / int(chunks)))
    P = loop.pack(params)
    s0 = loop.initial_state(x0, xi0)
    max_steps = int(max_steps)
    names = loop.state_names

    times, states = [0.0], [s0]
    total_steps, success, message = 0, True, "ok"
    wall = _time.perf_counter()
    bad0 = _check_states(s0.reshape(-1, 1), names, state_bound)
    if bad0 is not None:
        success = False
        message = f"{bad0[1]} at t = 0 s (the initial state)"
    k0, s = 0, s0
    while k0 < n_int and success:
        m = min(per, n_int - k0)
        grid = dt * np.arange(m + 1)
        P[0] = k0 * dt
        F = loop.integrator(grid, rtol, atol, _step_limit(max_steps - total_steps, max_steps))
        xs, nst, err = _call(F, s, P)
        if err is None and total_steps + nst <= max_steps:
            bad = _check_states(xs, names, state_bound)
            if bad is None:
                times += list(P[0] + grid[1:])
                states += [xs[:, j] for j in range(m)]
                total_steps += nst
                s = xs[:, -1]
                k0 += m
                continue
            # keep the points before the bad one
            col, what = bad
            times += list(P[0] + grid[1:col + 1])
            states += [xs[:, j] for j in range(col)]
            total_steps += nst
            success = False
            message = f"{what} at t = {P[0] + grid[col + 1]:.6g} s"
            break
        # the piece failed or used up the budget: redo it one output step at a time, to keep
        # every point before the failure and to say exactly when and why it happened
        t_part, s_part, total_steps, fail = _pinpoint(
            loop, s, P.copy(), k0, m, dt, rtol, atol, total_steps, max_steps, state_bound)
        times += t_part
        states += s_part
        if fail is not None:
            success, message = False, fail
            break
        s = s_part[-1]  # the piece went through one step at a time (restarts change the steps)
        k0 += m
    wall = _time.perf_counter() - wall

    time = np.asarray(times)
    S = np.column_stack(states)
    sig = _signals(loop, time, S, P)
    if success:
        for nm, arr in sig.items():
            if not np.all(np.isfinite(arr)):
                j = int(np.flatnonzero(~np.isfinite(arr))[0])
                success = False
                message = f"signal {nm} became NaN or Inf at t = {time[j]:.6g} s"
                break
    values = loop.plant_params.unpack(P[1:1 + loop.plant_params.size])
    values.update(loop.ctrl_params.unpack(P[1 + loop.plant_params.size:]))
    return Result(
        time=time,
        signals=sig,
        success=success,
        message=message,
        stats={"nsteps": total_steps, "wall_s": wall, "rtol": rtol, "atol": atol,
               "dt": dt},
        params={k: v.tolist() for k, v in values.items()},
        controller=loop.law.name,
        example=example,
    )


def _signals(loop: ClosedLoop, time: np.ndarray, S: np.ndarray, P: np.ndarray) -> dict:
    P = P.copy()
    P[0] = 0.0
    f = loop.signals_fn.map(time.size)
    out = np.asarray(f(time.reshape(1, -1), S, np.tile(P.reshape(-1, 1), (1, time.size))))
    sig = {nm: out[i].copy() for i, nm in enumerate(loop.signal_names)}
    for j, nm in enumerate(loop.law.state_names):
        sig.setdefault(nm, S[loop.plant.system.n + j].copy())
    return sig


def _step_limit(remaining: int, max_steps: int) -> int:
    """CVODES's per-output-step limit: the remaining budget, rounded up to a power of two.

    The rounding keeps the number of distinct cached integrators small; overshooting the
    budget within a piece is caught afterwards and pinned down by :func:`_pinpoint`.
    """
    remaining = max(1, remaining)
    return min(max_steps, 1 << (remaining - 1).bit_length())


def _call(F, s: np.ndarray, P: np.ndarray):
    """Run ``F``; return ``(states, steps, None)`` or ``(None, steps, (flag, stats))``."""
    try:
        out = F(x0=s, p=P)
    except RuntimeError as exc:
        stats = F.stats()
        return None, int(stats.get("nsteps", 0)), (_cvodes_flag(str(exc)), stats)
    return np.asarray(out["xf"]), int(F.stats().get("nsteps", 0)), None


def _check_states(xs: np.ndarray, names, bound: float):
    """``(column, description)`` of the first non-finite or out-of-bound state, or ``None``."""
    bad = ~np.isfinite(xs)
    with np.errstate(invalid="ignore"):
        big = np.abs(xs) > bound
    hit = bad | big
    if not hit.any():
        return None
    col = int(np.min(np.flatnonzero(hit.any(axis=0))))
    row = int(np.flatnonzero(hit[:, col])[0])
    if bad[row, col]:
        return col, f"state {names[row]} became NaN or Inf"
    return col, (f"state {names[row]} left the bound ±{bound:g} "
                 f"(state_bound; value {xs[row, col]:.4g})")


def _pinpoint(loop: ClosedLoop, s: np.ndarray, P: np.ndarray, k0: int, m: int, dt: float,
              rtol: float, atol: float, total_steps: int, max_steps: int, bound: float):
    """Integrate one output step at a time from grid point ``k0`` until the run fails.

    Returns the times and states reached, the step count and the failure message (``None``
    when the piece goes through this way).
    """
    names = loop.state_names
    F = loop.integrator(np.array([0.0, dt]), rtol, atol,
                        _step_limit(max_steps - total_steps, max_steps))
    times: list[float] = []
    states: list[np.ndarray] = []
    t_last = k0 * dt
    for j in range(m):
        P[0] = (k0 + j) * dt
        xs, nst, err = _call(F, s, P)
        total_steps += nst
        if err is not None:
            flag, stats = err
            t_fail = P[0] + float(stats.get("tcur", 0.0))
            if total_steps >= max_steps:
                msg = (f"step budget exhausted at t = {t_fail:.6g} s after {total_steps} steps "
                       f"(max_steps = {max_steps}); raise max_steps, or the loop is too stiff "
                       "for these gains")
            else:
                msg = _diagnose(loop, t_fail, t_last, s, P, flag, stats)
            return times, states, total_steps, msg
        if total_steps > max_steps:
            msg = (f"step budget exhausted at t = {P[0]:.6g} s: the next output step would "
                   f"bring the count to {total_steps} (max_steps = {max_steps}); raise "
                   "max_steps, or the loop is too stiff for these gains")
            return times, states, total_steps - nst, msg
        bad = _check_states(xs, names, bound)
        if bad is not None:
            return times, states, total_steps, f"{bad[1]} at t = {P[0] + dt:.6g} s"
        s = xs[:, -1]
        t_last = P[0] + dt
        times.append(t_last)
        states.append(s)
    return times, states, total_steps, None


def _diagnose(loop: ClosedLoop, t_fail: float, t_last: float, s: np.ndarray, P: np.ndarray,
              flag: str, stats: dict) -> str:
    """Name the signal behind an integrator failure at ``t_fail`` (last good state ``s``)."""
    P0 = P.copy()
    P0[0] = 0.0
    h = float(stats.get("hcur", float("nan")))
    # the failure is at or just after t_fail; probe there, then at the last good point
    probes = [t_fail + e * max(1.0, abs(t_fail)) for e in (0.0, 1e-12, 1e-9, 1e-6)] + [t_last]
    for t_probe in probes:
        sig = np.asarray(loop.signals_fn(t_probe, s, P0)).ravel()
        rhs = np.asarray(loop.rhs(t_probe, s, P0)).ravel()
        bad = np.flatnonzero(~np.isfinite(sig))
        if bad.size:
            return (f"signal {loop.signal_names[bad[0]]} became NaN or Inf at t = "
                    f"{t_probe:.6g} s; the integrator stopped at t = {t_fail:.6g} s ({flag})")
        bad = np.flatnonzero(~np.isfinite(rhs))
        if bad.size:
            return (f"the derivative of state {loop.state_names[bad[0]]} became NaN or Inf at "
                    f"t = {t_probe:.6g} s; the integrator stopped at t = {t_fail:.6g} s ({flag})")
    j = int(np.argmax(np.abs(s)))
    step = f", step size {h:.3g}" if math.isfinite(h) else ""
    return (f"integrator failed at t = {t_fail:.6g} s ({flag}{step}); the largest "
            f"state at t = {t_last:.6g} s was {loop.state_names[j]} = {s[j]:.4g}; the closed "
            "loop is likely unstable or ill-conditioned there")


def _cvodes_flag(text: str) -> str:
    m = re.search(r"CV_[A-Z_]+", text)
    return m.group(0) if m else text.strip().splitlines()[-1][:200]
