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

    times, states = [0.0], [s0]
    total_steps, success, message = 0, True, "ok"
    wall = _time.perf_counter()
    k0, s = 0, s0
    names = loop.state_names
    while k0 < n_int and success:
        m = min(per, n_int - k0)
        grid = dt * np.arange(m + 1)
        F = loop.integrator(grid, rtol, atol, max_steps - total_steps)
        P[0] = k0 * dt
        try:
            out = F(x0=s, p=P)
            xs = np.asarray(out["xf"])
        except RuntimeError as exc:
            stats = F.stats()
            tc = P[0] + float(stats.get("tcur", 0.0))
            total_steps += int(stats.get("nsteps", 0))
            flag = _cvodes_flag(str(exc))
            success = False
            if "TOO_MUCH_WORK" in flag:
                message = (f"step budget exhausted at t = {tc:.6g} s after {total_steps} "
                           f"steps (max_steps = {max_steps}); raise max_steps, or the loop "
                           "is too stiff for these gains")
            else:
                message = (f"integrator failed at t = {tc:.6g} s ({flag}); the closed loop "
                           "is likely unstable or ill-conditioned there")
            break
        total_steps += int(F.stats().get("nsteps", 0))
        bad = ~np.isfinite(xs)
        big = np.abs(xs) > state_bound
        if bad.any() or big.any():
            col = int(np.min(np.flatnonzero((bad | big).any(axis=0))))
            row = int(np.flatnonzero((bad | big)[:, col])[0])
            tbad = P[0] + grid[col + 1]
            what = ("became NaN or Inf" if bad[row, col]
                    else f"left the bound ±{state_bound:g} (value {xs[row, col]:.4g})")
            success = False
            message = f"state {names[row]} {what} at t = {tbad:.6g} s"
            keep = col  # keep the points before the bad one
            times += list(P[0] + grid[1:keep + 1])
            states += [xs[:, j] for j in range(keep)]
            break
        times += list(P[0] + grid[1:])
        states += [xs[:, j] for j in range(m)]
        s = xs[:, -1]
        k0 += m
        if total_steps >= max_steps and k0 < n_int:
            success = False
            message = (f"step budget exhausted at t = {k0 * dt:.6g} s after {total_steps} "
                       f"steps (max_steps = {max_steps})")
    wall = _time.perf_counter() - wall

    time = np.asarray(times)
    S = np.ascontiguousarray(np.array(states).T)  # one copy (column_stack is slow here)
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
    out = loop.signals_on(time, S, P)
    sig = {nm: out[i].copy() for i, nm in enumerate(loop.signal_names)}
    for j, nm in enumerate(loop.law.state_names):
        sig.setdefault(nm, S[loop.plant.system.n + j].copy())
    return sig


def _cvodes_flag(text: str) -> str:
    m = re.search(r"CV_[A-Z_]+", text)
    return m.group(0) if m else text.strip().splitlines()[-1][:200]
