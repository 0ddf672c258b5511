"""Continuous-time simulation of a closed loop with CVODES."""

from __future__ import annotations

import math
import re
import time as _time
from collections.abc import Mapping

import numpy as np

from . import _validate as V
from .closedloop import ClosedLoop
from .design.gains import gain_condition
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
    state_bound: float | Mapping[str, float] = 1e8,
    chunks: int = 16,
    example: str = "",
    certificate: bool = True,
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
    state_bound : float or mapping of str to float
        A run stops when a state exceeds its bound in magnitude. A number bounds every state;
        a mapping bounds the states it names (e.g. ``{"x1": 5.0}``), the others keep
        ``1e8``.
    chunks : int
        Number of integration pieces (checks happen between them).
    certificate : bool
        Check Theorem 1 along the run when it applies (RABC): the result then carries
        ``extra["certificate"]`` and the columns ``certificate_ok``, … in its metrics (see
        :func:`rabc.certificate.certify`).

    Returns
    -------
    Result
    """
    V.no_extra("simulate()", kwargs)
    t_final = V.positive("t_final", t_final)
    dt = V.positive("dt", dt)
    rtol = V.positive("rtol", rtol)
    atol = V.positive("atol", atol)
    bound = _state_bounds(loop, state_bound)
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
    bad0 = _check_states(s0.reshape(-1, 1), names, bound)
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
            bad = _check_states(xs, names, bound)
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
        failure = None
        if err is not None:
            flag, stats = err
            failure = (P[0] + float(stats.get("tcur", 0.0)), flag, stats,
                       _step_limit(max_steps - total_steps, max_steps))
        t_part, s_part, total_steps, fail = _pinpoint(
            loop, s, P.copy(), k0, m, dt, rtol, atol, total_steps, max_steps, bound,
            failure)
        times += t_part
        states += s_part
        if fail is not None:
            success, message = False, fail
            break
        s = s_part[-1]  # the piece went through one step at a time (restarts change the steps)
        k0 += m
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
    extra = {}
    if "gain_condition" in loop.law.info:  # (53), with this run's gains
        gc = gain_condition(values["k"], values["c"])
        extra["gain_condition"] = gc
        extra["metrics"] = {"gain_lambda_min": gc.lambda_min}
    result = Result(
        time=time,
        signals=sig,
        success=success,
        message=message,
        stats={"nsteps": total_steps, "wall_s": wall, "rtol": rtol, "atol": atol,
               "dt": dt},
        params={k: v.tolist() for k, v in values.items()},
        controller=loop.law.name,
        example=example,
        extra=extra,
    )
    if certificate and time.size > 1:
        from .certificate import certify

        certify(loop, result)  # Theorem 1 along the run (or why it does not apply)
    return result


def _signals(loop: ClosedLoop, time: np.ndarray, S: np.ndarray, P: np.ndarray) -> dict:
    out = loop.signals_on(time, S, P)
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


def _state_bounds(loop: ClosedLoop, state_bound) -> np.ndarray:
    """One bound per state from a number or a name → bound mapping."""
    names = loop.state_names
    if isinstance(state_bound, Mapping):
        unknown = [k for k in state_bound if k not in names]
        if unknown:
            raise ValueError("state_bound names unknown state(s) "
                             f"{', '.join(map(repr, unknown))}; the states are "
                             f"{', '.join(names)}")
        out = np.full(len(names), 1e8)
        for k, v in state_bound.items():
            out[names.index(k)] = V.positive(f"state_bound[{k!r}]", v)
        return out
    return np.full(len(names), V.positive("state_bound", state_bound))


def _check_states(xs: np.ndarray, names, bound: np.ndarray):
    """``(column, description)`` of the first non-finite or out-of-bound state, or ``None``."""
    bad = ~np.isfinite(xs)
    with np.errstate(invalid="ignore"):
        big = np.abs(xs) > bound.reshape(-1, 1)
    hit = bad | big
    if not hit.any():
        return None
    col = int(np.min(np.flatnonzero(hit.any(axis=0))))
    row = int(np.flatnonzero(hit[:, col])[0])
    if bad[row, col]:
        return col, f"state {names[row]} became NaN or Inf"
    return col, (f"state {names[row]} left the bound ±{bound[row]:g} "
                 f"(state_bound; value {xs[row, col]:.4g})")


def _pinpoint(loop: ClosedLoop, s: np.ndarray, P: np.ndarray, k0: int, m: int, dt: float,
              rtol: float, atol: float, total_steps: int, max_steps: int, bound,
              failure=None):
    """Integrate one output step at a time from grid point ``k0`` until the run fails.

    ``failure = (t_fail, flag, stats, limit)`` is how the whole piece failed, if it did: the
    output step that contains ``t_fail`` is then not integrated again (it could cost the whole
    step budget a second time). Returns the times and states reached, the step count and the
    failure message (``None`` when the piece goes through this way).
    """
    names = loop.state_names
    limit = _step_limit(max_steps - total_steps, max_steps)
    F = loop.integrator(np.array([0.0, dt]), rtol, atol, limit)
    times: list[float] = []
    states: list[np.ndarray] = []
    t_last = k0 * dt
    for j in range(m):
        P[0] = (k0 + j) * dt
        if failure is not None and P[0] + dt > failure[0] + 1e-12 * max(1.0, failure[0]):
            t_fail, flag, stats, lim = failure
            msg, used = _failure(loop, t_fail, t_last, s, P, flag, stats, lim, total_steps,
                                 max_steps, dt)
            return times, states, used, msg
        xs, nst, err = _call(F, s, P)
        if err is not None:
            flag, stats = err
            t_fail = P[0] + float(stats.get("tcur", 0.0))
            msg, used = _failure(loop, t_fail, t_last, s, P, flag, stats, limit,
                                 total_steps + nst, max_steps, dt)
            return times, states, used, msg
        if total_steps + nst > max_steps:
            msg = (f"step budget exhausted at t = {P[0]:.6g} s: the next output step would "
                   f"bring the count to {total_steps + nst} (max_steps = {max_steps}); raise "
                   "max_steps, or the loop is too stiff for these gains")
            return times, states, total_steps, msg
        total_steps += nst
        bad = _check_states(xs, names, bound)
        if bad is not None:
            return times, states, total_steps, f"{bad[1]} at t = {P[0] + dt:.6g} s"
        s = xs[:, -1]
        t_last = P[0] + dt
        times.append(t_last)
        states.append(s)
    return times, states, total_steps, None


def _failure(loop: ClosedLoop, t_fail: float, t_last: float, s: np.ndarray, P: np.ndarray,
             flag: str, stats: dict, limit: int, total_steps: int, max_steps: int, dt: float):
    """The message for an integrator failure at ``t_fail`` (last good state ``s`` at
    ``t_last``, output step ``dt``), and the step count to report."""
    P0 = P.copy()
    P0[0] = 0.0

    def first_bad(t: float):
        sig = np.asarray(loop.signals_fn(t, s, P0)).ravel()
        bad = np.flatnonzero(~np.isfinite(sig))
        if bad.size:
            return f"signal {loop.signal_names[bad[0]]}"
        rhs = np.asarray(loop.rhs(t, s, P0)).ravel()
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
        return (f"{what} became NaN or Inf at t = {hi:.6g} s; the integrator stopped at "
                f"t = {t_fail:.6g} s ({flag})"), total_steps
    j = int(np.argmax(np.abs(s)))
    largest = (f"the largest state at t = {t_last:.6g} s was {loop.state_names[j]} = "
               f"{s[j]:.4g}")
    if "TOO_MUCH_WORK" in flag:
        # CVODES used its whole per-output-step allowance, i.e. the rest of the budget
        used = max(total_steps, min(max_steps, total_steps + limit))
        return (f"step budget exhausted at t = {t_fail:.6g} s: the remaining steps of "
                f"max_steps = {max_steps} did not reach the next output point after "
                f"t = {t_last:.6g} s; {largest}; the loop is likely unstable there, or too "
                "stiff for these gains (then raise max_steps)"), used
    if "RHSFUNC" in flag:
        return (f"the closed-loop right-hand side (or its Jacobian) became NaN or Inf at "
                f"t = {t_fail:.6g} s ({flag}); {largest}; the state may be escaping to "
                "infinity there"), total_steps
    h = float(stats.get("hcur", float("nan")))
    step = f", step size {h:.3g}" if math.isfinite(h) else ""
    return (f"integrator failed at t = {t_fail:.6g} s ({flag}{step}); {largest}; the closed "
            "loop is likely unstable or ill-conditioned there"), total_steps


def _cvodes_flag(text: str) -> str:
    m = re.search(r"CV_[A-Z_]+", text)
    return m.group(0) if m else text.strip().splitlines()[-1][:200]
