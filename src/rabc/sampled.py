"""Sampled-data simulation: the stepping controller on a continuously integrated plant.

At each sample ``t_k = k Ts`` the controller reads the measured state, computes ``v_k`` and
advances its adaptation states (the same step Function as :class:`rabc.runtime.ControllerRuntime`
and the C export). A zero-order hold keeps the command constant over ``[t_k, t_{k+1})`` while the
plant alone is integrated, with ``v`` as a parameter. Optional, and seeded:

- Gaussian measurement noise on ``x`` (standard deviation per state),
- quantisation of the measured ``x`` (round to the nearest multiple of a step),
- actuator saturation ``|v| ≤ v_max``,
- a one-sample computation delay (``v_k`` is applied over ``[t_{k+1}, t_{k+2})``; the command
  before the first one arrives is 0).

One period (measure → step → hold → integrate) is one CasADi Function; it is built once per
setting, wrapped in ``mapaccum`` and called on chunks of samples, so no integrator is created
per sample and the loop over samples runs in compiled code.
"""

from __future__ import annotations

import argparse
import math
import time as _time
import weakref
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from . import _validate as V
from .closedloop import ClosedLoop
from .law import ControllerLaw
from .params import ParamLayout
from .result import Result
from .runtime import _method, step_function

__all__ = [
    "simulate_sampled",
    "ts_sweep",
    "TsSweep",
    "SWEEP_TS",
    "PLANT_INTEGRATORS",
    "add_sampled_arguments",
    "sampled_options",
    "simulate_from_args",
]

#: How the plant is integrated between samples.
PLANT_INTEGRATORS = ("cvodes", "rk4")
#: The default sweep of sample periods (each divides the paper's 80 s horizon).
SWEEP_TS = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 2.5e-3, 4e-3, 5e-3, 1e-2)

_HOLD = "v_zoh"  # the held command: the only "controller" parameter of the plant-only loop
_ENGINES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


# -- the plant alone, driven by a held command ---------------------------------------------
def _hold_loop(loop: ClosedLoop) -> ClosedLoop:
    """The loop's plant closed with a "controller" that outputs the parameter ``v_zoh``.

    This reuses :class:`ClosedLoop`'s plant assembly (dead-zone, regressors, disturbances,
    every true value an input), so the plant is described exactly once.
    """
    sysk = loop.plant.system
    n = sysk.n
    t, x = ca.MX.sym("t"), ca.MX.sym("x", n)
    xi, r, p = ca.MX.sym("xi", 0), ca.MX.sym("r", n + 1), ca.MX.sym("p", 1)
    fn = ca.Function("hold", [t, x, xi, r, p], [p[0], ca.MX(0, 1), ca.MX(0, 1)],
                     ["t", "x", "xi", "r", "p"], ["v", "xi_dot", "signals"])
    lay = ParamLayout()
    lay.add(_HOLD, 0.0)
    law = ControllerLaw("hold", sysk, fn, [], np.zeros(0), lay, [])
    return ClosedLoop(loop.plant, law, loop.reference)


class _Engine:
    """What one loop needs for sampled runs, built lazily and cached per setting."""

    def __init__(self, loop: ClosedLoop) -> None:
        self.hold = _hold_loop(loop)
        self.law = loop.law
        self.reference = loop.reference
        self.n = loop.plant.system.n
        self._steps: dict = {}
        self._periods: dict = {}
        self._accs: dict = {}

    def step(self, method: str, guard: bool) -> ca.Function:
        key = (method, guard)
        if key not in self._steps:
            self._steps[key] = step_function(self.law, method, self.reference, guard=guard)
        return self._steps[key]

    def plant_integrator(self, Ts: float, substeps: int, kind: str, rtol: float, atol: float,
                         max_steps: int, rk_steps: int) -> ca.Function:
        hl = self.hold
        s = ca.SX.sym("x", self.n)
        tau = ca.SX.sym("tau")
        P = ca.SX.sym("p", hl.n_params)
        dae = {"x": s, "t": tau, "p": P, "ode": hl.rhs(tau, s, P)}
        grid = [Ts * j / substeps for j in range(1, substeps + 1)]
        if kind == "cvodes":
            opts = {"abstol": atol, "reltol": rtol, "max_num_steps": int(max_steps)}
            return ca.integrator("plant", "cvodes", dae, 0.0, grid, opts)
        opts = {"number_of_finite_elements": int(rk_steps), "simplify": True}
        return ca.integrator("plant", "rk", dae, 0.0, grid, opts)

    def period(self, key: tuple) -> ca.Function:
        """``(s_k, w_k, c) -> (s_{k+1}, y_k)`` for one sample period."""
        if key in self._periods:
            return self._periods[key]
        (Ts, substeps, method, guard, delay, quant, sat, kind, rtol, atol, max_steps,
         rk_steps) = key
        n, nxi = self.n, self.law.n_states
        npp, npc = self.hold.plant_params.size, self.law.params.size
        F = self.plant_integrator(Ts, substeps, kind, rtol, atol, max_steps, rk_steps)
        step = self.step(method, guard)
        s = ca.MX.sym("s", n + nxi + 1)        # [x; ξ; command waiting to be applied]
        w = ca.MX.sym("w", 1 + n)              # [t_k; noise_k]
        c = ca.MX.sym("c", npp + npc + n + 1)  # [plant values; controller p; q; v_max]
        x, xi, v_wait = s[:n], s[n:n + nxi], s[n + nxi]
        t = w[0]
        pp, pc = c[:npp], c[npp:npp + npc]
        q, v_max = c[npp + npc:npp + npc + n], c[npp + npc + n]
        x_meas = x + w[1:]
        if quant:
            x_meas = q * ca.floor(x_meas / q + 0.5)
        v_cmd, xi_next, sig = step(t, x_meas, xi, pc, Ts)
        v_app = v_wait if delay else v_cmd
        if sat:
            v_app = ca.fmin(ca.fmax(v_app, -v_max), v_max)
        xs = F(x0=x, p=ca.vertcat(t, pp, v_app))["xf"]  # (n, substeps)
        s_next = ca.vertcat(xs[:, -1], xi_next, v_cmd)
        y = ca.vertcat(x_meas, v_cmd, v_app, ca.vec(xs), sig)
        G = ca.Function("sampled_period", [s, w, c], [s_next, y])
        if kind == "rk4":
            G = G.expand()
        self._periods[key] = G
        return G

    def accumulated(self, key: tuple, K: int) -> ca.Function:
        if (key, K) not in self._accs:
            self._accs[(key, K)] = self.period(key).mapaccum("sampled_chunk", K)
        return self._accs[(key, K)]


def _engine(loop: ClosedLoop) -> _Engine:
    eng = _ENGINES.get(loop)
    if eng is None:
        eng = _ENGINES[loop] = _Engine(loop)
    return eng


# -- validation -------------------------------------------------------------------------
def _samples(Ts: float, t_final: float, truncate: bool) -> int:
    ratio = t_final / Ts
    N = round(ratio)
    if abs(ratio - N) <= 1e-9 * max(1.0, ratio) and N >= 1:
        return int(N)
    N = math.floor(ratio + 1e-9)
    if not truncate:
        raise ValueError(
            f"Ts = {Ts:g} does not divide t_final = {t_final:g} (t_final/Ts = {ratio:.6g}); "
            f"choose a Ts that divides t_final, or pass truncate=True (--truncate) to end the "
            f"run at the last whole sample, t = {N * Ts:.6g} s"
        )
    if N < 1:
        raise ValueError(f"Ts = {Ts:g} must be <= t_final = {t_final:g}")
    return int(N)


def _nonneg_std(value, n: int) -> np.ndarray:
    try:
        arr = V.vector("noise", value, n)
    except ValueError as exc:
        raise ValueError(f"{exc} (noise is the standard deviation of the measurement noise, "
                         "one per state or one for all)") from None
    bad = np.flatnonzero(arr < 0)
    if bad.size:
        raise ValueError(f"noise (the measurement-noise standard deviation) must be >= 0, "
                         f"got {arr[bad[0]]:g} for x{bad[0] + 1}")
    return arr


# -- the simulation -------------------------------------------------------------------------
def simulate_sampled(
    loop: ClosedLoop,
    t_final: float = 80.0,
    *,
    Ts: float = 1e-3,
    method: str = "euler",
    noise=None,
    quantisation=None,
    saturation: float | None = None,
    delay: bool = False,
    seed: int | None = 0,
    truncate: bool = False,
    substeps: int = 1,
    plant_integrator: str = "cvodes",
    rtol: float = 1e-10,
    atol: float = 1e-12,
    rk_steps: int = 4,
    max_steps: int = 100_000,
    params: Mapping[str, object] | None = None,
    x0=None,
    xi0=None,
    guard: bool = True,
    chunks: int = 16,
    state_bound: float = 1e8,
    example: str = "",
    **kwargs,
) -> Result:
    """Simulate ``loop`` with its controller sampled every ``Ts`` and a zero-order hold.

    Parameters
    ----------
    loop : ClosedLoop
    t_final : float
        Horizon, > 0; ``Ts`` must divide it unless ``truncate``.
    Ts : float
        Sample period, > 0.
    method : {"euler", "rk4"}
        Discretisation of the adaptation laws over one sample (see :mod:`rabc.runtime`).
    noise : float or array_like (n), optional
        Standard deviation of Gaussian noise added to each measured state (>= 0).
    quantisation : float or array_like (n), optional
        Quantisation step of each measured state (> 0): ``x̃ = q·round(x/q)``, after noise.
    saturation : float, optional
        Actuator limit ``v_max > 0``: the plant receives ``clip(v, −v_max, v_max)``.
    delay : bool
        One-sample computation delay.
    seed : int or None
        Seed of the noise draws (``numpy.random.default_rng``); runs with one seed repeat.
    truncate : bool
        Allow a ``Ts`` that does not divide ``t_final``: the run ends at the last whole sample.
    substeps : int
        Points logged per period (>= 1); the true plant state is recorded inside the periods,
        the controller's signals are held.
    plant_integrator : {"cvodes", "rk4"}
        CVODES (BDF, any plant) or a fixed-step RK4 with ``rk_steps`` steps per logged interval
        (explicit: only for plants that are not stiff at that step; much faster).
    rtol, atol : float
        CVODES tolerances. CVODES restarts every period, so the local error of each period
        accumulates over the run: the defaults are tighter than :func:`rabc.simulate`'s.
    rk_steps : int
        RK4 steps per logged interval (``plant_integrator="rk4"``).
    max_steps : int
        CVODES step budget per period.
    params, x0, xi0
        Overrides by name, initial plant and controller states (as in :func:`rabc.simulate`).
    guard : bool
        Clip the raw estimates to their projection sets after every step.
    chunks : int
        The run is integrated in this many pieces; it is checked between them.
    state_bound : float
        A run stops (``success=False``) when a state exceeds this in magnitude.

    Returns
    -------
    Result
        Signals on the grid ``t_k + j Ts/substeps``, named as in the continuous run where the
        meaning is the same: ``x1 …`` (true plant state), ``yd …``, ``v`` (the command the plant
        receives, after delay and saturation), ``u``, ``d1 …``, ``z1`` (true tracking error
        ``x1 − y_d``), the controller's signals and states (held between samples; computed
        from the measurement), and ``x1_meas …``, ``v_cmd`` (the controller's output),
        ``z1_meas`` (the controller's own ``z1``). ``extra["samples"]`` holds the sequence at
        the sample instants: ``t``, ``x_meas`` (N, n), ``v_cmd`` (N), ``xi`` (N + 1, n_xi).

    Examples
    --------
    >>> from rabc.paper import example2
    >>> res = simulate_sampled(example2.loop("rabc"), 2.0, Ts=1e-2)
    >>> res.success, res.stats["samples"], res["v"].shape
    (True, 200, (201,))
    """
    V.no_extra("simulate_sampled()", kwargs)
    if not isinstance(loop, ClosedLoop):
        raise ValueError("loop must be a ClosedLoop")
    t_final = V.positive("t_final", t_final)
    Ts = V.positive("Ts", Ts)
    method = _method(method)
    if plant_integrator not in PLANT_INTEGRATORS:
        raise ValueError(f"plant_integrator must be one of {', '.join(PLANT_INTEGRATORS)}, "
                         f"got {plant_integrator!r}")
    n = loop.plant.system.n
    std = np.zeros(n) if noise is None else _nonneg_std(noise, n)
    quant = quantisation is not None
    q = (V.positive_vector("quantisation", quantisation, n) if quant else np.ones(n))
    sat = saturation is not None
    v_max = V.positive("saturation", saturation) if sat else 1.0
    if seed is not None and (isinstance(seed, bool) or int(seed) != seed or seed < 0):
        raise ValueError(f"seed must be a non-negative integer or None, got {seed!r}")
    for nm, val in (("substeps", substeps), ("rk_steps", rk_steps), ("max_steps", max_steps),
                    ("chunks", chunks)):
        if isinstance(val, bool) or int(val) != val or val < 1:
            raise ValueError(f"{nm} must be an integer >= 1, got {val!r}")
    rtol, atol = V.positive("rtol", rtol), V.positive("atol", atol)
    state_bound = V.positive("state_bound", state_bound)
    N = _samples(Ts, t_final, truncate)
    substeps = int(substeps)

    eng = _engine(loop)
    hl = eng.hold
    P = loop.pack(params)
    npp = loop.plant_params.size
    pp, pc = P[1:1 + npp], P[1 + npp:]
    c = np.concatenate([pp, pc, q, [v_max]])
    s0 = np.concatenate([loop.initial_state(x0, xi0), [0.0]])
    rng = np.random.default_rng(seed)
    noise_k = rng.standard_normal((n, N)) * std[:, None] if noise is not None else np.zeros((n, N))
    key = (Ts, substeps, method, bool(guard), bool(delay), quant, sat, plant_integrator,
           rtol, atol, int(max_steps), int(rk_steps))

    nxi = loop.law.n_states
    per = max(1, math.ceil(N / int(chunks)))
    S_cols, Y_cols = [], []
    success, message = True, "ok"
    wall = _time.perf_counter()
    k0, s = 0, s0
    names = loop.state_names
    while k0 < N:
        K = min(per, N - k0)
        Fk = eng.accumulated(key, K)
        W = np.vstack([(k0 + np.arange(K)) * Ts, noise_k[:, k0:k0 + K]])
        try:
            Sk, Yk = Fk(s, W, c)
        except RuntimeError as exc:
            success = False
            message = (f"plant integrator failed between t = {k0 * Ts:.6g} s and "
                       f"{(k0 + K) * Ts:.6g} s ({_flag(str(exc))}); the sampled loop is likely "
                       "unstable there (try a smaller Ts)")
            break
        Sk, Yk = np.asarray(Sk), np.asarray(Yk)
        bad = ~np.isfinite(Sk[:n + nxi]) | (np.abs(Sk[:n + nxi]) > state_bound)
        if bad.any():
            col = int(np.min(np.flatnonzero(bad.any(axis=0))))
            row = int(np.flatnonzero(bad[:, col])[0])
            val = Sk[row, col]
            what = ("became NaN or Inf" if not np.isfinite(val)
                    else f"left the bound ±{state_bound:g} (value {val:.4g})")
            success = False
            message = (f"state {names[row]} {what} at t = {(k0 + col + 1) * Ts:.6g} s; the "
                       "sampled loop is unstable at this Ts")
            S_cols.append(Sk[:, :col])
            Y_cols.append(Yk[:, :col])
            k0 += col
            break
        S_cols.append(Sk)
        Y_cols.append(Yk)
        s = Sk[:, -1]
        k0 += K
    wall = _time.perf_counter() - wall

    done = k0  # periods completed
    S = np.hstack(S_cols) if S_cols else np.zeros((s0.size, 0))
    Y = np.hstack(Y_cols) if Y_cols else np.zeros((0, 0))
    result = _assemble(loop, hl, done, Ts, substeps, s0, S, Y, pp, P, n, nxi)
    result.success, result.message = success, message
    result.stats = {"samples": done, "Ts": Ts, "method": method, "wall_s": wall,
                    "plant_integrator": plant_integrator, "rtol": rtol, "atol": atol,
                    "substeps": substeps}
    result.example = example
    result.extra["sampled"] = {
        "Ts": Ts, "method": method, "noise": std.tolist() if noise is not None else None,
        "quantisation": q.tolist() if quant else None,
        "saturation": v_max if sat else None, "delay": bool(delay), "seed": seed,
        "guard": bool(guard),
    }
    if success:
        for nm, arr in result.signals.items():
            if not np.all(np.isfinite(arr)):
                j = int(np.flatnonzero(~np.isfinite(arr))[0])
                result.success = False
                result.message = f"signal {nm} became NaN or Inf at t = {result.time[j]:.6g} s"
                break
    return result


def _assemble(loop, hl, N, Ts, m, s0, S, Y, pp, P, n, nxi) -> Result:
    """Signals on the logging grid from the per-period outputs."""
    law = loop.law
    nsig = len(law.signal_names)
    x_meas, v_cmd, v_app = Y[:n], Y[n] if N else np.zeros(0), Y[n + 1] if N else np.zeros(0)
    xs = Y[n + 2:n + 2 + n * m] if N else np.zeros((n * m, 0))
    sig = Y[n + 2 + n * m:n + 2 + n * m + nsig] if N else np.zeros((nsig, 0))
    # true plant state: x_0, then the m logged points of every period
    X = np.hstack([s0[:n, None], xs.T.reshape(N * m, n).T]) if N else s0[:n, None]
    time = np.concatenate([[0.0], ((np.arange(N)[:, None] + np.arange(1, m + 1) / m) * Ts)
                           .ravel()])

    def held(a: np.ndarray) -> np.ndarray:  # one value per period → per logged point
        if a.shape[-1] == 0:
            return np.full(a.shape[:-1] + (1,), np.nan)
        rep = np.repeat(a, m, axis=-1)
        return np.concatenate([rep, a[..., -1:]], axis=-1)

    v_grid = held(v_app[None, :])[0] if N else np.zeros(1)
    Ph = np.concatenate([[0.0], pp, [0.0]])
    nt = time.size
    Pgrid = np.tile(Ph[:, None], (1, nt))
    Pgrid[-1] = v_grid
    plant_sig = np.asarray(hl.signals_fn.map(nt)(time[None, :], X, Pgrid))
    signals = {nm: plant_sig[i].copy() for i, nm in enumerate(hl.signal_names)}
    signals["z1"] = X[0] - signals["yd"]  # the true tracking error
    ctrl = held(sig) if N else np.full((nsig, 1), np.nan)
    for i, nm in enumerate(law.signal_names):
        signals[nm if nm != "z1" else "z1_meas"] = ctrl[i]
    xi_k = np.hstack([s0[n:n + nxi, None], S[n:n + nxi]]) if N else s0[n:n + nxi, None]
    xi_grid = np.concatenate([np.repeat(xi_k[:, :-1], m, axis=1), xi_k[:, -1:]], axis=1)
    for j, nm in enumerate(law.state_names):
        signals.setdefault(nm, xi_grid[j])
    for i in range(n):
        signals[f"x{i + 1}_meas"] = held(x_meas[i:i + 1])[0] if N else np.full(1, np.nan)
    signals["v_cmd"] = held(v_cmd[None, :])[0] if N else np.full(1, np.nan)
    values = loop.plant_params.unpack(pp)
    values.update(loop.ctrl_params.unpack(P[1 + pp.size:]))
    return Result(
        time=time,
        signals=signals,
        params={k: v.tolist() for k, v in values.items()},
        controller=law.name,
        extra={"samples": {"t": np.arange(N) * Ts, "x_meas": x_meas.T.copy(),
                           "v_cmd": np.asarray(v_cmd).copy(), "xi": xi_k.T.copy()}},
    )


def _flag(text: str) -> str:
    import re

    m = re.search(r"CV_[A-Z_]+", text)
    return m.group(0) if m else text.strip().splitlines()[-1][:200]


# -- the Ts sweep ---------------------------------------------------------------------------
@dataclass
class TsSweep:
    """Tracking of one loop against the sample period.

    Attributes
    ----------
    Ts : ndarray
        The sample periods.
    max_abs_error, rms_error : ndarray
        ``max |e|`` over :attr:`window` and the RMS error over the run, per ``Ts`` (NaN where
        the run failed).
    max_abs_v : ndarray
        ``max |v|`` over :attr:`window` (NaN where the run failed).
    max_abs_deviation : ndarray
        ``max |e_sampled(t) − e_continuous(t)|`` over :attr:`window`, at the times the two
        grids share (NaN where the run failed or no time is shared).
    success : list of bool
    messages : list of str
    continuous : float
        ``max |e|`` over the window of the continuous-time run.
    window : tuple of float
    results : list of Result
        The runs (kept when ``keep_results``).
    """

    Ts: np.ndarray
    max_abs_error: np.ndarray
    rms_error: np.ndarray
    max_abs_v: np.ndarray
    max_abs_deviation: np.ndarray
    success: list[bool]
    messages: list[str]
    continuous: float
    window: tuple[float, float]
    label: str = ""
    results: list[Result] = field(default_factory=list)

    def rows(self) -> list[dict]:
        """One row per ``Ts`` (for tables and CSV)."""
        return [{"Ts": float(T), "max_abs_error": float(e), "rms_error": float(r),
                 "max_abs_v": float(vm), "max_abs_deviation": float(dv),
                 "ratio_to_continuous": float(e / self.continuous), "success": ok}
                for T, e, r, vm, dv, ok in zip(self.Ts, self.max_abs_error, self.rms_error,
                                               self.max_abs_v, self.max_abs_deviation,
                                               self.success)]


def ts_sweep(loop: ClosedLoop, Ts: Sequence[float] = SWEEP_TS, t_final: float = 80.0, *,
             window: tuple[float, float] = (50.0, 80.0), continuous: Result | None = None,
             keep_results: bool = False, progress=None, label: str = "",
             **kwargs) -> TsSweep:
    """Run :func:`simulate_sampled` for each sample period and measure the tracking.

    ``kwargs`` go to every sampled run (``method``, ``noise``, ``delay``, …). ``continuous``
    is the continuous-time run to compare with (simulated when not given). ``progress`` is
    called with a short message after each run.

    Examples
    --------
    >>> from rabc.paper import example2
    >>> sw = ts_sweep(example2.loop("rabc"), [1e-2, 5e-3], t_final=1.0, window=(0.5, 1.0))
    >>> sw.Ts.tolist(), all(sw.success)
    ([0.01, 0.005], True)
    """
    Ts = [V.positive("Ts", T) for T in Ts]
    if not Ts:
        raise ValueError("Ts must hold at least one sample period")
    cont = continuous if continuous is not None else loop.simulate(t_final)
    e_c = cont.max_abs_error(*window)
    errs, rms, vmax, dev, oks, msgs, kept = [], [], [], [], [], [], []
    for T in Ts:
        r = simulate_sampled(loop, t_final, Ts=T, **kwargs)
        errs.append(r.max_abs_error(*window) if r.success else np.nan)
        rms.append(r.rms_error() if r.success else np.nan)
        vmax.append(float(np.max(np.abs(r["v"][r.window(*window)]))) if r.success else np.nan)
        dev.append(_deviation(r, cont, window) if r.success else np.nan)
        oks.append(r.success)
        msgs.append(r.message)
        if keep_results:
            kept.append(r)
        if progress:
            progress(f"Ts = {T:g}: max|e|{list(window)} = {errs[-1]:.4g} "
                     f"({r.stats['wall_s']:.1f} s{'' if r.success else ', ' + r.message})")
    return TsSweep(np.asarray(Ts), np.asarray(errs), np.asarray(rms), np.asarray(vmax),
                   np.asarray(dev), oks, msgs, e_c,
                   tuple(window), label or loop.law.name, kept)


def _deviation(sampled: Result, continuous: Result, window: tuple[float, float]) -> float:
    """``max |e_s − e_c|`` over ``window`` at the times both grids hold (no interpolation)."""
    tc = continuous.time
    j = np.clip(np.searchsorted(sampled.time, tc), 0, sampled.time.size - 1)
    same = (np.abs(sampled.time[j] - tc) <= 1e-9 * max(1.0, tc[-1])) & continuous.window(*window)
    if not same.any():
        return float("nan")
    return float(np.max(np.abs(sampled.error[j[same]] - continuous.error[same])))


# -- command-line helpers -------------------------------------------------------------------
def add_sampled_arguments(parser: argparse.ArgumentParser) -> None:
    """Add the sampled-data options to a sub-command's parser.

    ``--sample-time TS`` switches a run to sampled data; the other options need it.

    Examples
    --------
    >>> import argparse
    >>> p = argparse.ArgumentParser()
    >>> add_sampled_arguments(p)
    >>> a = p.parse_args(["--sample-time", "1e-3", "--noise", "1e-5", "--delay"])
    >>> sorted(sampled_options(a).items())[:3]
    [('Ts', 0.001), ('delay', True), ('method', 'euler')]
    """
    g = parser.add_argument_group("sampled data (a digital controller on a continuous plant)")
    g.add_argument("--sample-time", type=float, metavar="TS", default=None,
                   help="run the controller every TS seconds with a zero-order hold")
    g.add_argument("--method", choices=("euler", "rk4"), default=None,
                   help="discretisation of the adaptation laws over one sample (default euler)")
    g.add_argument("--noise", type=float, metavar="STD", default=None,
                   help="standard deviation of Gaussian noise on every measured state")
    g.add_argument("--quantisation", type=float, metavar="Q", default=None,
                   help="quantisation step of the measured states")
    g.add_argument("--saturation", type=float, metavar="VMAX", default=None,
                   help="actuator limit |v| <= VMAX")
    g.add_argument("--delay", action="store_true", help="one-sample computation delay")
    g.add_argument("--seed", type=int, default=None, help="seed of the noise (default 0)")
    g.add_argument("--truncate", action="store_true",
                   help="allow a sample time that does not divide t_final (the run ends at "
                        "the last whole sample)")


def sampled_options(args: argparse.Namespace) -> dict | None:
    """The keyword arguments of :func:`simulate_sampled` from parsed options.

    ``None`` when ``--sample-time`` is not given (a continuous run). A sampled-only option
    without ``--sample-time`` is a ``ValueError``.
    """
    Ts = getattr(args, "sample_time", None)
    given = [flag for flag, val in (("--noise", args.noise), ("--quantisation", args.quantisation),
                                    ("--saturation", args.saturation), ("--method", args.method),
                                    ("--seed", args.seed))
             if val is not None]
    given += [flag for flag, val in (("--delay", args.delay), ("--truncate", args.truncate))
              if val]
    if Ts is None:
        if given:
            raise ValueError(f"{', '.join(given)} need(s) --sample-time (a sampled-data run)")
        return None
    opts: dict = {"Ts": V.positive("--sample-time", Ts), "method": args.method or "euler",
                  "delay": bool(args.delay), "truncate": bool(args.truncate)}
    if args.noise is not None:
        if args.noise < 0:
            raise ValueError(f"--noise (the measurement-noise standard deviation) must be "
                             f">= 0, got {args.noise:g}")
        opts["noise"] = args.noise
    if args.quantisation is not None:
        opts["quantisation"] = V.positive("--quantisation", args.quantisation)
    if args.saturation is not None:
        opts["saturation"] = V.positive("--saturation", args.saturation)
    if args.seed is not None:
        if args.seed < 0:
            raise ValueError(f"--seed must be >= 0, got {args.seed}")
        opts["seed"] = args.seed
    return opts


def simulate_from_args(args: argparse.Namespace, loop: ClosedLoop, t_final: float,
                       **kwargs) -> Result | None:
    """A sampled-data run of ``loop`` from parsed options; ``None`` without ``--sample-time``.

    ``kwargs`` (e.g. ``params``, ``rtol``) are passed to :func:`simulate_sampled`.
    """
    opts = sampled_options(args)
    if opts is None:
        return None
    opts.update(kwargs)
    return simulate_sampled(loop, t_final, **opts)
