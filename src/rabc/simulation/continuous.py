"""Continuous-time simulation of a closed loop: one CVODES session per ordinary run.

The session runs in rabc's native driver of the system's SUNDIALS where it is available
(:mod:`rabc.simulation.native`), or in CasADi's CVODES interface; both are a *runner*
``run(t0, tout, s, P, max_steps, out) -> (stats, flag)`` (:func:`runner`), and the budget,
the clock and the failure locating on top of them are shared.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Callable, Mapping

import numpy as np

from .. import _validate as V
from ..model.values import ParamValues
from .budget import Budget
from .buffers import EvaluationError
from .failures import check_states, cvodes_flag, describe_failure, largest_state, user_names
from .health import health_inputs
from .options import MIN_STEP_SIZE, T_FINAL, SimOptions
from .result import IntegratorStats, Result, Status
from .sizes import check_points

__all__ = ["simulate"]


def simulate(loop, t_final: float = T_FINAL, *, params: ParamValues | None = None,
             x0=None, xi0=None, options: SimOptions | None = None, **kwargs) -> Result:
    """Simulate ``loop`` on ``[0, t_final]`` and log every signal on a grid of step ``dt``.

    The horizon is integrated by CVODES (BDF, Newton iterations on the exact Jacobian from
    AD), which writes the states on the output grid straight into a NumPy array; the signals
    are then evaluated on the whole grid at once. An ordinary run is one CVODES session; a
    stiff one is integrated in sessions that keep its total of steps within ``max_steps``
    and stop it at its ``timeout`` (:mod:`rabc.simulation.budget`). The run stops with
    ``success=False``, a :class:`~rabc.simulation.result.Status` and a message naming the time
    and the signal when a value becomes NaN or Inf, a state leaves ``±state_bound``, the
    integrator fails, ``max_steps`` steps are used up, or the wall time runs out; the partial
    result up to that point is kept. The run only integrates: check Theorem 1 on it with
    :func:`rabc.certify`.

    Parameters
    ----------
    loop : ClosedLoop
    t_final : float
        Horizon, > 0.
    params : mapping, optional
        Overrides of any plant or controller parameter by name.
    x0, xi0 : array_like, optional
        Initial plant and controller states.
    options : SimOptions, optional
        Settings of the run; keyword arguments (``dt``, ``rtol``, ``atol``, ``max_steps``,
        ``state_bound``, ``compiled``, ``integrator``, ``timeout``) override them one by one.

    Returns
    -------
    Result

    Examples
    --------
    >>> from rabc.study import example2
    >>> res = simulate(example2.loop("rabc"), 5.0, dt=0.05, params={"br": 4.0})
    >>> res.success, res.time.size, res.stats.nsteps > 0
    (True, 101, True)
    """
    opts = SimOptions.of(options, **kwargs)
    t_final = V.positive("t_final", t_final)
    check_points(t_final, opts.dt, columns=len(loop.signal_names) + len(loop.state_names))
    N = max(1, math.ceil(t_final / opts.dt - 1e-9))
    grid = np.linspace(0.0, t_final, N + 1)
    P = loop.pack(params)
    s0 = loop.initial_state(x0, xi0, P)
    names = loop.state_names
    bound = opts.bounds(names)

    wall = _time.perf_counter()
    X, stats, status, message = _integrate(loop, grid, s0, P, opts, bound)
    time = grid[:X.shape[1]]
    stats = stats.replace(wall_s=_time.perf_counter() - wall)
    S = loop.signals_on(time, X, P, opts.compiled)
    if status == Status.SUCCESS and not np.isfinite(S).all():
        bad = ~np.isfinite(S)
        j = int(np.flatnonzero(bad.any(axis=0))[0])
        status = Status.NONFINITE
        which = user_names(loop, loop.signal_names)[int(np.flatnonzero(bad[:, j])[0])]
        message = (f"signal {which} became NaN "
                   f"or Inf at t = {time[j]:.6g} s")
    signals = {nm: S[i] for i, nm in enumerate(loop.signal_names)}
    for j, nm in enumerate(names):
        signals.setdefault(nm, X[j])
    return Result(time=time, signals=signals, status=status, message=message, stats=stats,
                  params=loop.values(P), controller=loop.law.name, state_labels=tuple(names),
                  options=opts,
                  health=health_inputs(loop, time, signals, P, slice(0, time.size),
                                       opts.compiled))


def _integrate(loop, grid: np.ndarray, s0: np.ndarray, P: np.ndarray, opts: SimOptions,
               bound: np.ndarray):
    """``(states (n_s, K), stats, status, message)``: the states on ``grid[:K]``.

    The grid is integrated in sessions planned by a :class:`~.budget.Budget` (one session for
    an ordinary run); the budget and the clock are checked between sessions.
    """
    names = user_names(loop, loop.state_names)  # in messages: the plant's own state names
    bad = check_states(s0.reshape(-1, 1), names, bound)
    if bad is not None:
        return s0.reshape(-1, 1), IntegratorStats(), bad[1], f"{bad[2]} at t = 0 s (the " \
                                                             "initial state)"
    ns, N = s0.size, grid.size - 1
    run = runner(loop, opts)  # (compiled, if it is, before the clock starts)
    budget = Budget(opts.max_steps, opts.timeout, grid[-1])
    X = np.full((ns, N + 1), np.nan, order="F")
    X[:, 0] = s0
    stats, j = IntegratorStats(), 0  # outputs up to grid[j] are done

    def ended(status, message):
        stats_ = stats.replace(nsteps=budget.used)
        return X[:, :j + 1], stats_, status, message

    while j < N:
        if budget.expired():
            return ended(Status.TIMEOUT, budget.timeout_message(grid[j]))
        m, cap = budget.plan(N - j)
        X[:, j + 1:j + m + 1] = np.nan
        st, flag = run(grid[j], grid[j + 1:j + m + 1], np.ascontiguousarray(X[:, j]), P, cap,
                       X[:, j + 1:j + m + 1])
        done = m
        if flag is not None:  # the outputs written before the failure
            nan_cols = np.flatnonzero(np.isnan(X[:, j + 1:j + m + 1]).all(axis=0))
            done = int(nan_cols[0]) if nan_cols.size else m
        out_of_work = flag is not None and "TOO_MUCH_WORK" in flag
        before = budget.used
        budget.spend(int(st.get("nsteps", 0)))
        if budget.overrun(before):  # past max_steps: this session again, in strict pieces
            continue
        stats = stats + IntegratorStats.from_cvodes(st)
        bad = check_states(X[:, j + 1:j + done + 1], names, bound)
        if bad is not None:
            col, status, what = bad
            j += col
            return ended(status, f"{what} at t = {grid[j + 1]:.6g} s")
        j += done
        budget.reached(grid[j])
        if flag is None:
            budget.settle(int(st.get("nsteps", 0)), m)
        elif out_of_work:
            if budget.hit_cap(cap):
                largest = largest_state(loop, grid[j], X[:, j])
                return ended(Status.STEP_BUDGET, budget.budget_message(grid[j], largest))
        else:
            status, msg = describe_failure(loop, float(st.get("tcur", grid[j])), grid[j],
                                           X[:, j], P, flag, st, grid[1] - grid[0])
            return ended(status, msg)
    return ended(Status.SUCCESS, "ok")


def runner(loop, opts: SimOptions) -> Callable[..., tuple[Mapping[str, float], str | None]]:
    """``run(t0, tout, s, P, max_steps, out) -> (stats, flag)``: one CVODES session of ``loop``
    from ``(t0, s)`` writing the states at ``tout`` into ``out`` (Fortran-ordered, one column
    per output time), with the statistics (CasADi's names) and ``None`` or the failure's
    ``CV_...`` flag; ``max_steps`` is the budget per output interval, and ``nsteps`` counts every
    step of the session (an interval that ran out of work included). The native driver where
    ``opts.integrator`` allows and it is available, else CasADi's CVODES."""
    native = loop.native(opts.integrator, opts.compiled)
    if native is not None:
        def run(t0, tout, s, P, max_steps, out):
            return native(t0, tout, s, P, opts.rtol, opts.atol, max_steps, out,
                          min_step=MIN_STEP_SIZE)
        return run

    def run_casadi(t0, tout, s, P, max_steps, out):
        F = loop.integrator(t0, tout, opts.rtol, opts.atol, max_steps, opts.compiled)
        try:
            buf = F([np.ascontiguousarray(s), None, np.ascontiguousarray(P)],
                    [out.reshape(-1, order="F")])
        except EvaluationError as exc:
            flag = cvodes_flag(str(exc))
            st = exc.buffer.stats()
            if "TOO_MUCH_WORK" in flag:  # CasADi counts the steps of the intervals completed;
                # the one that ran out took max_steps more (the native driver counts them all)
                st = {**st, "nsteps": int(st.get("nsteps", 0)) + int(max_steps)}
            return st, flag
        return buf.stats(), None
    return run_casadi
