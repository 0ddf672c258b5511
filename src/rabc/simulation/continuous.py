"""Continuous-time simulation of a closed loop: one CVODES session per run.

The session runs in rabc's native driver of the system's SUNDIALS where it is available
(:mod:`rabc.simulation.native`), or in CasADi's CVODES interface; both are a *runner*
``run(t0, tout, s, P, max_steps, out) -> (stats, flag)`` (:func:`runner`), and the failure
locating on top of them is shared.
"""

from __future__ import annotations

import math
import time as _time
from collections.abc import Mapping

import numpy as np

from .. import _validate as V
from .buffers import call
from .failures import check_states, cvodes_flag, describe_failure, locate_budget
from .options import MIN_STEP_SIZE, SimOptions
from .result import IntegratorStats, Result, Status

__all__ = ["simulate"]


def simulate(loop, t_final: float = 80.0, *, params: Mapping[str, object] | None = None,
             x0=None, xi0=None, options: SimOptions | None = None, **kwargs) -> Result:
    """Simulate ``loop`` on ``[0, t_final]`` and log every signal on a grid of step ``dt``.

    The horizon is integrated in one CVODES session (BDF, Newton iterations on the exact
    Jacobian from AD), which writes the states on the output grid straight into a NumPy
    array; the signals are then evaluated on the whole grid at once. The run stops with
    ``success=False``, a :class:`~rabc.simulation.result.Status` and a message naming the time
    and the signal when a value becomes NaN or Inf, a state leaves ``±state_bound``, the
    integrator fails, or ``max_steps`` steps are used up; the partial result up to that point
    is kept. The run only integrates: check Theorem 1 on it with :func:`rabc.certify`.

    CVODES runs in rabc's native driver where SUNDIALS is found (``integrator="auto"``, see
    :class:`SimOptions`), or in CasADi's interface; the two agree to the tolerance.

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
        ``state_bound``, ``compiled``, ``integrator``) override them one by one.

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
    N = max(1, math.ceil(t_final / opts.dt - 1e-9))
    grid = np.linspace(0.0, t_final, N + 1)
    P = loop.pack(params)
    s0 = loop.initial_state(x0, xi0)
    names = loop.state_names
    bound = opts.bounds(names)

    wall = _time.perf_counter()
    X, stats, status, message = _integrate(loop, grid, s0, P, opts, bound)
    time = grid[:X.shape[1]]
    stats = IntegratorStats(**{**stats.as_dict(), "wall_s": _time.perf_counter() - wall})
    S = loop.signals_on(time, X, P, opts.compiled)
    if status == Status.SUCCESS and not np.isfinite(S).all():
        bad = ~np.isfinite(S)
        j = int(np.flatnonzero(bad.any(axis=0))[0])
        status = Status.NONFINITE
        message = (f"signal {loop.signal_names[int(np.flatnonzero(bad[:, j])[0])]} became NaN "
                   f"or Inf at t = {time[j]:.6g} s")
    signals = {nm: S[i] for i, nm in enumerate(loop.signal_names)}
    for j, nm in enumerate(names):
        signals.setdefault(nm, X[j])
    return Result(time=time, signals=signals, status=status, message=message, stats=stats,
                  params=loop.values(P), controller=loop.law.name, state_labels=tuple(names),
                  options=opts)


def _integrate(loop, grid: np.ndarray, s0: np.ndarray, P: np.ndarray, opts: SimOptions,
               bound: np.ndarray):
    """``(states (n_s, K), stats, status, message)``: the states on ``grid[:K]``."""
    names = loop.state_names
    bad = check_states(s0.reshape(-1, 1), names, bound)
    if bad is not None:
        return s0.reshape(-1, 1), IntegratorStats(), bad[1], f"{bad[2]} at t = 0 s (the " \
                                                             "initial state)"
    ns, N = s0.size, grid.size - 1
    run = runner(loop, opts)
    X = np.full((ns, N + 1), np.nan, order="F")
    X[:, 0] = s0
    st, flag = run(0.0, grid[1:], s0, P, opts.max_steps, X[:, 1:])
    stats = IntegratorStats.from_cvodes(st)
    done = N  # output points written
    if flag is not None:
        done = int(np.searchsorted(grid[1:], float(st.get("tcur", 0.0)), side="right"))
        nan_cols = np.flatnonzero(np.isnan(X[:, 1:done + 1]).all(axis=0))
        done = int(nan_cols[0]) if nan_cols.size else done
    X = X[:, :done + 1]
    bad = check_states(X, names, bound)
    if bad is not None:
        col, status, what = bad
        return X[:, :col], stats, status, f"{what} at t = {grid[col]:.6g} s"
    out_of_work = flag is not None and "TOO_MUCH_WORK" in flag
    if (flag is None or out_of_work) and stats.nsteps > opts.max_steps:
        # over budget before the end (or the failure): integrate again to say where
        return locate_budget(run, names, grid, s0, P, opts, bound)
    if flag is not None:
        if out_of_work:  # the interval used what was left of the budget, and more
            stats = IntegratorStats(**{**stats.as_dict(), "nsteps": opts.max_steps})
        status, msg = describe_failure(loop, float(st.get("tcur", grid[done])), grid[done],
                                       X[:, done], P, flag, st, stats.nsteps, opts.max_steps,
                                       grid[1] - grid[0])
        return X, stats, status, msg
    return X, stats, Status.SUCCESS, "ok"


def runner(loop, opts: SimOptions):
    """``run(t0, tout, s, P, max_steps, out) -> (stats, flag)``: one CVODES session of ``loop``
    from ``(t0, s)`` writing the states at ``tout`` into ``out`` (Fortran-ordered, one column
    per output time), with the statistics (CasADi's names) and ``None`` or the failure's
    ``CV_...`` flag; ``max_steps`` is the budget per output interval. The native driver where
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
            buf = call(F, [np.ascontiguousarray(s), None, np.ascontiguousarray(P)],
                       [out.reshape(-1, order="F")])
        except RuntimeError as exc:
            return exc.buffer.stats(), cvodes_flag(str(exc))
        return buf.stats(), None
    return run_casadi
