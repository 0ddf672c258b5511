"""Sampled-data simulation: the stepping controller on a continuously integrated plant.

At each sample ``t_k = k Ts`` the controller reads the measured state, computes ``v_k`` and
advances its adaptation states (the one-sample step of :mod:`rabc.design.discrete`, the same
Function as the stepping controller and the C export). A zero-order hold keeps the command
constant over ``[t_k, t_{k+1})`` while the plant alone (its own ODE,
:meth:`~rabc.model.plant.Plant.function`) is integrated, with ``v`` as an input. Optional, and
seeded:

- Gaussian measurement noise on ``x`` (standard deviation per state),
- quantisation of the measured ``x`` (round to the nearest multiple of a step),
- actuator saturation ``|v| ≤ v_max``,
- with noise or quantisation, a dead-zone inverse whose switching width follows the noise
  on ``u_d`` (:func:`~rabc.simulation.inverse.noise_aware_inverse`; ``inverse_width``),
- an actuator rate limit ``|v_k − v_{k−1}| ≤ r Ts`` (slew ``r`` per second),
- a one-sample computation delay (``v_k`` is applied over ``[t_{k+1}, t_{k+2})``; the command
  before the first one arrives is 0),
- output feedback: sensors on some states only (a :class:`~rabc.estimation.Measurement`) and
  an estimator (:class:`~rabc.estimation.EstimatorOptions`: an EKF or a high-gain observer)
  whose estimate ``x̂`` the law reads in place of the state.

One period (measure → step → hold → integrate) is one CasADi Function; it is built once per
setting, wrapped in ``mapaccum`` and called on pieces of the run, so no integrator is created
per sample and the loop over samples runs in compiled code. The run is checked between pieces.
"""

from __future__ import annotations

import dataclasses
import math
import time as _time
import weakref
from collections.abc import Hashable

import casadi as ca
import numpy as np

from .. import _validate as V
from ..design.discrete import Discretisation, step_function
from ..errors import ParameterError
from ..estimation import (
    Estimator,
    EstimatorOptions,
    Measurement,
    build_estimator,
)
from ..model.values import ParamValues
from . import compiled as _compiled
from .budget import Budget
from .buffers import Evaluator
from .closedloop import PLANT_SIGNALS, ClosedLoop
from .estimated import estimator_start, period_estimated, sensors, with_estimates
from .failures import TRY, cvodes_flag, largest_state, quiet, user_names
from .health import health_inputs
from .inverse import inverse_signals as _inverse_signals
from .inverse import noise_aware_inverse as _noise_aware_inverse
from .options import T_FINAL, SampledOptions
from .result import IntegratorStats, Result, Status
from .sizes import check_points

__all__ = ["prepare_sampled", "simulate_sampled"]

#: Pieces of a sampled run (the run is checked between them).
PIECES = 16

_ENGINES: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

#: Settings of a sampled run that do not shape its period Function: the noise draws are an
#: input, and the rest is read between calls. Every other field of :class:`SampledOptions` is
#: part of the Function's cache key (:func:`_key`), a field added later included.
NOT_IN_PERIOD = frozenset({"seed", "truncate", "state_bound", "timeout"})
#: Settings whose values are inputs of the period Function but whose presence shapes it.
PRESENCE_IN_PERIOD = frozenset({"noise", "quantisation", "saturation", "rate_limit"})
#: Mapped Functions over a grid size kept per loop (the last few sizes).
_MAPS_KEPT = 4


class _Engine:
    """What one loop needs for sampled runs, built lazily and kept in one cache by key."""

    def __init__(self, loop: ClosedLoop) -> None:
        self.loop = loop
        self.law = loop.law
        self.plant = loop.plant
        self.n = loop.plant.system.n
        self.pp = loop.plant.params
        self._ode = loop.plant.function()
        t, x, v = ca.SX.sym("t"), ca.SX.sym("x", self.n), ca.SX.sym("v")
        P = ca.SX.sym("pp", self.pp.size)
        _, u, d = self._ode(t, x, v, P)
        r = loop.reference.expressions(self.n, t)
        plant = loop.plant_signal_values(ca.vertsplit(x), r, v, u, ca.vertsplit(d))
        #: the plant's signals on the logging grid, by the loop's plant blocks (PLANT_SIGNALS)
        self.signal_names = [nm for b in PLANT_SIGNALS for nm in loop.signals[b].names]
        self.signals_fn = ca.Function("plant_signals", [t, x, v, P],
                                      [ca.vertcat(*[e for b in PLANT_SIGNALS for e in plant[b]])])
        self._cache: dict[Hashable, ca.Function | Evaluator] = {}
        self._maps: list[Hashable] = []  # the grid sizes mapped, oldest first

    def _cached(self, key: Hashable, build):
        F = self._cache.get(key)
        if F is None:
            F = self._cache[key] = build()
        return F

    def plant_signals(self, time: np.ndarray, X: np.ndarray, v: np.ndarray,
                      pp: np.ndarray) -> np.ndarray:
        """The plant's signals at every logged point, ``(n_signals, N)``, in one mapped call."""
        nt = time.size
        key = ("plant_signals", nt)
        if key not in self._cache:
            self._maps.append(key)
            if len(self._maps) > _MAPS_KEPT:
                del self._cache[self._maps.pop(0)]
        F = self._cached(key, lambda: Evaluator(
            self.signals_fn.map(nt, [False, False, False, True], [False])))
        out = np.empty((self.signals_fn.size1_out(0), nt), order="F")
        F([np.ascontiguousarray(time, dtype=float), np.asfortranarray(X).ravel(order="F"),
                 np.ascontiguousarray(v, dtype=float), np.ascontiguousarray(pp, dtype=float)],
             [out.reshape(-1, order="F")])
        return out

    def step(self, d: Discretisation) -> ca.Function:
        return self._cached(("step", d.method, d.guard),
                            lambda: step_function(self.law, d.method, self.loop.reference,
                                                  guard=d.guard))

    def plant_integrator(self, o: SampledOptions) -> ca.Function:
        s, tau = ca.SX.sym("x", self.n), ca.SX.sym("tau")
        P = ca.SX.sym("p", 2 + self.pp.size)  # [t_k; v; plant values]
        ode = self._ode(P[0] + tau, s, P[1], P[2:])[0]
        dae = {"x": s, "t": tau, "p": P, "ode": ode}
        if o.plant_integrator == "cvodes":  # the logged points of a period as its output grid
            grid = [o.Ts * j / o.substeps for j in range(1, o.substeps + 1)]
            opts = {"abstol": o.atol, "reltol": o.rtol, "max_num_steps": o.max_steps,
                    # a failure is described in the Result's message instead
                    "disable_internal_warnings": True, "show_eval_warnings": False}
            return ca.integrator("plant", "cvodes", dae, 0.0, grid, opts)
        # one logged interval, called `substeps` times: it expands to plain SX (compilable)
        opts = {"number_of_finite_elements": o.rk_steps, "simplify": True}
        return ca.integrator("plant", "rk", dae, 0.0, [o.Ts / o.substeps], opts)

    def period(self, o: SampledOptions, est: Estimator | None = None) -> ca.Function:
        """``(s_k, w_k, c) -> (s_{k+1}, y_k)`` for one sample period."""
        if est is not None:
            return self._cached(("period", _key(o), _est_key(est)),
                                lambda: period_estimated(self, o, est))
        return self._cached(("period", _key(o)), lambda: self._period(o))

    def estimator(self, measurement: Measurement, o: SampledOptions,
                  options: EstimatorOptions) -> Estimator:
        """The estimator of this loop's system (built once per setting)."""
        return self._cached(("estimator", measurement, o.Ts, options),
                            lambda: build_estimator(self.law.system, measurement, o.Ts,
                                                    options))

    def integrate(self, o: SampledOptions, x, t, v_app, pp):
        """The plant over one period with the command held: ``(n, substeps)``."""
        F = self.plant_integrator(o)
        if o.plant_integrator == "cvodes":
            return F(x0=x, p=ca.vertcat(t, v_app, pp))["xf"]  # (n, substeps)
        h, cols, xj = o.Ts / o.substeps, [], x
        for j in range(o.substeps):
            xj = F(x0=xj, p=ca.vertcat(t + j * h, v_app, pp))["xf"]
            cols.append(xj)
        return ca.horzcat(*cols)

    def _period(self, o: SampledOptions) -> ca.Function:
        n, nxi = self.n, self.law.n_states
        npp, npc = self.pp.size, self.law.params.size
        F = self.plant_integrator(o)
        step = self.step(o.discretisation)
        # [x; ξ; command waiting to be applied; command applied over the last period]
        s = ca.MX.sym("s", n + nxi + 2)
        w = ca.MX.sym("w", 1 + n)              # [t_k; noise_k]
        # [plant values; controller p; q; v_max; r; σ]
        c = ca.MX.sym("c", npp + npc + 2 * n + 2)
        x, xi, v_wait, v_last = s[:n], s[n:n + nxi], s[n + nxi], s[n + nxi + 1]
        t = w[0]
        pp, pc = c[:npp], c[npp:npp + npc]
        q, v_max, rate = c[npp + npc:npp + npc + n], c[npp + npc + n], c[npp + npc + n + 1]
        sigma = c[npp + npc + n + 2:]
        x_meas = x + w[1:]
        if o.quantisation is not None:
            x_meas = q * ca.floor(x_meas / q + 0.5)
        inv = _inverse_signals(self.law) if o.inverse_width > 0 and (
            o.noise is not None or o.quantisation is not None) else None
        if inv is None:
            v_cmd, xi_next, sig = step(t, x_meas, xi, pc, o.Ts)
        else:
            a = [ca.MX.sym(nm, k) for nm, k in (("t", 1), ("x", n), ("xi", nxi), ("p", npc))]
            out = step(a[0], a[1], a[2], a[3], o.Ts)
            H = ca.Function("step_ud", a, [*out, ca.jacobian(out[2][inv[0]], a[1])])
            v_cmd, xi_next, sig, J = H(t, x_meas, xi, pc)
            var = ca.dot(J.T ** 2, sigma ** 2) + (
                ca.dot(J.T ** 2, q ** 2) / 12 if o.quantisation is not None else 0)
            eps = pc[self.law.params.offset("eps")]
            v_cmd = _noise_aware_inverse(sig, inv, eps, o.inverse_width * ca.sqrt(var))
        v_app = v_wait if o.delay else v_cmd
        if o.rate_limit is not None:  # the slew limit, then the magnitude limit
            v_app = ca.fmin(ca.fmax(v_app, v_last - rate * o.Ts), v_last + rate * o.Ts)
        if o.saturation is not None:
            v_app = ca.fmin(ca.fmax(v_app, -v_max), v_max)
        if o.plant_integrator == "cvodes":
            xs = F(x0=x, p=ca.vertcat(t, v_app, pp))["xf"]  # (n, substeps)
        else:
            h, cols, xj = o.Ts / o.substeps, [], x
            for j in range(o.substeps):
                xj = F(x0=xj, p=ca.vertcat(t + j * h, v_app, pp))["xf"]
                cols.append(xj)
            xs = ca.horzcat(*cols)
        s_next = ca.vertcat(xs[:, -1], xi_next, v_cmd, v_app)
        y = ca.vertcat(x_meas, v_cmd, v_app, ca.vec(xs), sig)
        G = ca.Function("sampled_period", [s, w, c], [s_next, y])
        if o.plant_integrator == "rk4":  # all SX: compiled where a compiler is found
            G = G.expand()
            lib = (_compiled.build([G], label=f"sampled-{self.law.name}",
                                   required=bool(o.compiled))
                   if o.compiled is not False else None)
            if lib is not None:
                G = lib.function("sampled_period")
        return G

    def accumulated(self, o: SampledOptions, K: int, est: Estimator | None = None
                    ) -> Evaluator:
        """``K`` periods in one call: ``(s_k, [w_k … w_{k+K-1}], c) -> (states, outputs)``."""
        def build() -> Evaluator:
            G = self.period(o, est)
            acc = G.mapaccum("sampled_periods", K)
            s, w, c = (ca.MX.sym(nm, G.size1_in(i), 1 if i != 1 else K)
                       for i, nm in enumerate(("s", "w", "c")))
            return Evaluator(ca.Function("sampled_chunk", [s, w, c],
                                         acc(s, w, ca.repmat(c, 1, K))))
        key = ("accumulated", _key(o), K) + ((_est_key(est),) if est is not None else ())
        return self._cached(key, build)


def _est_key(est: Estimator) -> tuple:
    return (est.kind, est.measurement, est.options, est.Ts)


def _key(o: SampledOptions) -> tuple:
    """What the period Function depends on: every setting of ``o`` but :data:`NOT_IN_PERIOD`
    (only whether they are set for :data:`PRESENCE_IN_PERIOD`)."""
    return tuple((f.name, getattr(o, f.name) is not None if f.name in PRESENCE_IN_PERIOD
                  else getattr(o, f.name))
                 for f in dataclasses.fields(o) if f.name not in NOT_IN_PERIOD)


def _engine(loop: ClosedLoop) -> _Engine:
    eng = _ENGINES.get(loop)
    if eng is None:
        eng = _ENGINES[loop] = _Engine(loop)
    return eng


def _samples(Ts: float, t_final: float, truncate: bool) -> int:
    ratio = t_final / Ts
    N = round(ratio)
    if abs(ratio - N) <= 1e-9 * max(1.0, ratio) and N >= 1:
        return int(N)
    N = math.floor(ratio + 1e-9)
    if not truncate:
        raise ParameterError(
            "Ts",
            f"Ts = {Ts:g} does not divide t_final = {t_final:g} (t_final/Ts = {ratio:.6g}); "
            f"choose a Ts that divides t_final, or pass truncate=True (--truncate) to end the "
            f"run at the last whole sample, t = {N * Ts:.6g} s")
    if N < 1:
        raise ParameterError("Ts", f"Ts = {Ts:g} must be <= t_final = {t_final:g}")
    return int(N)


def prepare_sampled(loop, options: SampledOptions, *, measurement: Measurement | None = None,
                    estimator: EstimatorOptions | str | None = None) -> None:
    """Build (and compile, where it applies) the one-period Function of ``loop`` now."""
    o, meas, eopts = sensors(loop, options, measurement, estimator)
    eng = _engine(loop)
    eng.period(o, None if eopts is None else eng.estimator(meas, o, eopts))


def simulate_sampled(loop, t_final: float = T_FINAL, *, params: ParamValues | None = None,
                     x0=None, xi0=None, options: SampledOptions | None = None,
                     measurement: Measurement | None = None,
                     estimator: EstimatorOptions | str | None = None, **kwargs) -> Result:
    """Simulate ``loop`` with its controller sampled every ``Ts`` and a zero-order hold.

    Parameters
    ----------
    loop : ClosedLoop
    t_final : float
        Horizon, > 0; ``Ts`` must divide it unless ``truncate``.
    params, x0, xi0
        Overrides by name, initial plant and controller states (as in :func:`rabc.simulate`).
    options : SampledOptions, optional
        Settings of the run; keyword arguments (``Ts``, ``method``, ``noise``,
        ``quantisation``, ``saturation``, ``rate_limit``, ``delay``, ``seed``, …) override
        them one by one.
    measurement : Measurement, optional
        The sensors: which states are measured, their noise and resolution (in place of
        ``noise`` and ``quantisation``, which measure every state). Without an estimator every
        state must be measured.
    estimator : EstimatorOptions or {"none", "ekf", "high-gain"}, optional
        The estimator whose ``x̂`` the law reads (default ``"none"``: the law reads the
        measurement). With an estimator and no ``measurement``, every state is measured with
        ``noise`` (and ``quantisation``).

    Returns
    -------
    Result
        Signals on the grid ``t_k + j Ts/substeps``, named as in the continuous run where the
        meaning is the same: ``x1 …`` (true plant state), ``yd …``, ``v`` (the command the plant
        receives, after delay, rate limit and saturation), ``u``, ``d1 …``, ``z1`` (true
        tracking error ``x1 − y_d``), the controller's signals and states (held between
        samples; computed from the measurement), and ``x1_meas …``, ``v_cmd`` (the
        controller's output), ``z1_meas`` (the controller's own ``z1``). ``extra["samples"]``
        holds the sequence at the sample instants: ``t``, ``x_meas`` (N, n), ``v_cmd`` (N),
        ``xi`` (N + 1, n_xi).
        With an estimator: ``x1_hat …`` (the estimate the law reads), ``x1_sd …`` (its standard
        deviation, EKF), ``nis`` (the normalised innovation squared, EKF) and ``<output>_meas``
        (the readings) for the measured states only; ``extra["estimation"]`` holds the
        samples' ``x_hat`` (N, n), ``y`` (N, m), ``nu`` (N, m), ``nis`` (N).

    Examples
    --------
    >>> from rabc.study import example2
    >>> res = simulate_sampled(example2.loop("rabc"), 2.0, Ts=1e-2)
    >>> res.success, res.extra["samples"]["t"].size, res["v"].shape
    (True, 200, (201,))
    """
    o = SampledOptions.of(options, **kwargs)
    t_final = V.positive("t_final", t_final)
    n = loop.plant.system.n
    o, meas, eopts = sensors(loop, o, measurement, estimator)
    std = np.zeros(n) if o.noise is None else V.vector("noise", o.noise, n)
    q = np.ones(n) if o.quantisation is None else V.vector("quantisation", o.quantisation, n)
    v_max = 1.0 if o.saturation is None else o.saturation
    rate = 1.0 if o.rate_limit is None else o.rate_limit
    check_points(t_final, o.Ts, columns=len(loop.signal_names) + len(loop.state_names) + n + 2,
                 name="Ts", substeps=o.substeps, sampled=True)  # before any allocation
    N = _samples(o.Ts, t_final, o.truncate)

    eng = _engine(loop)
    P = loop.pack(params)
    npp = loop.plant.params.size
    pp, pc = P[:npp], P[npp:]
    c = np.concatenate([pp, pc, q, [v_max, rate], std])
    s0 = np.concatenate([loop.initial_state(x0, xi0, P), [0.0, 0.0]])
    rng = np.random.default_rng(o.seed)
    noise_k = (rng.standard_normal((n, N)) * std[:, None] if o.noise is not None
               else np.zeros((n, N)))
    est = None
    if eopts is not None:  # output feedback: m readings, the estimator's state in s
        est = eng.estimator(meas, o, eopts)
        s0 = np.concatenate([s0, estimator_start(loop, est)])
        noise_k = rng.standard_normal((est.m, N)) * np.asarray(meas.noise)[:, None]

    nxi = loop.law.n_states
    per = max(1, math.ceil(N / PIECES))
    S_cols, Y_cols = [], []
    status, message = Status.SUCCESS, "ok"
    wall = _time.perf_counter()
    k0, s = 0, s0
    names = user_names(loop, loop.state_names)  # the plant's own state names
    clock = Budget(0, o.timeout, N * o.Ts)
    while k0 < N:
        if clock.expired():
            status, message = Status.TIMEOUT, clock.timeout_message(k0 * o.Ts)
            break
        K = min(per, N - k0)
        Fk = eng.accumulated(o, K, est)
        W = np.vstack([(k0 + np.arange(K)) * o.Ts, noise_k[:, k0:k0 + K]])
        Sk = np.empty((s0.size, K), order="F")
        Yk = np.empty((Fk.function.size1_out(1), K), order="F")
        try:
            with quiet():
                Fk([s, W.ravel(order="F"), c],
                   [Sk.reshape(-1, order="F"), Yk.reshape(-1, order="F")])
        except RuntimeError as exc:
            status = Status.INTEGRATOR_FAILURE
            message, Sj, Yj = _failed_period(loop, eng.period(o, est), s, W, c, k0, o, n + nxi,
                                             cvodes_flag(str(exc)))
            S_cols.append(Sj)  # the periods before it are kept
            Y_cols.append(Yj)
            k0 += Sj.shape[1]
            break
        bad = ~np.isfinite(Sk[:n + nxi]) | (np.abs(Sk[:n + nxi]) > o.state_bound)
        if bad.any():
            col = int(np.min(np.flatnonzero(bad.any(axis=0))))
            row = int(np.flatnonzero(bad[:, col])[0])
            val = Sk[row, col]
            finite = bool(np.isfinite(val))
            status = Status.STATE_BOUND if finite else Status.NONFINITE
            what = (f"left the bound ±{o.state_bound:g} (value {val:.4g})" if finite
                    else "became NaN or Inf")
            message = (f"state {names[row]} {what} at t = {(k0 + col + 1) * o.Ts:.6g} s; the "
                       f"sampled loop is unstable at this Ts (try a smaller Ts, {TRY})")
            S_cols.append(Sk[:, :col])
            Y_cols.append(Yk[:, :col])
            k0 += col
            break
        S_cols.append(Sk)
        Y_cols.append(Yk)
        s = Sk[:, -1].copy()
        k0 += K
        clock.reached(k0 * o.Ts)
    wall = _time.perf_counter() - wall

    done = k0  # periods completed
    S = np.hstack(S_cols) if S_cols else np.zeros((s0.size, 0))
    Y = np.hstack(Y_cols) if Y_cols else np.zeros((0, 0))
    stats = IntegratorStats(nsteps=done * o.rk_steps if o.plant_integrator == "rk4" else 0,
                            samples=done, wall_s=wall)
    res = _assemble(loop, eng, done, o, s0, S, Y, pp, P, n, nxi, status, message, stats)
    return res if est is None else with_estimates(res, loop, est, Y, done)


def _failed_period(loop, G: ca.Function, s: np.ndarray, W: np.ndarray, c: np.ndarray, k0: int,
                   o: SampledOptions, ns: int, flag: str) -> tuple[str, np.ndarray, np.ndarray]:
    """A plant integration that failed in the periods from ``k0`` on (state ``s`` at ``k0``):
    the period in which it fails, found one period at a time, as ``(message, states,
    outputs)``, the message naming that period and the largest state at its start, the
    states and outputs those of the periods before it."""
    S, Y = [], []
    for j in range(W.shape[1]):
        try:
            with quiet():
                s_next, y = (np.asarray(v).ravel() for v in G(s, W[:, j], c))
        except RuntimeError:
            break
        s = s_next
        S.append(s_next)
        Y.append(y)
    k = k0 + len(S)
    message = (f"plant integrator failed in the sample period from t = {k * o.Ts:.6g} s to "
               f"{(k + 1) * o.Ts:.6g} s ({flag}); {largest_state(loop, k * o.Ts, s[:ns])}; "
               f"the sampled loop is likely unstable there (try a smaller Ts, {TRY})")
    ny = G.size1_out(1)
    return (message, np.array(S).T.reshape(s.size, len(S)),
            np.array(Y).T.reshape(ny, len(Y)))


def _assemble(loop, eng: _Engine, N: int, o: SampledOptions, s0, S, Y, pp, P, n,
              nxi, status: Status, message: str, stats: IntegratorStats) -> Result:
    """The Result: signals on the logging grid from the per-period outputs (a run that
    reached ``t_final`` with a signal that is not finite is ``NONFINITE``)."""
    law = loop.law
    m, Ts = o.substeps, o.Ts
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
    plant_sig = eng.plant_signals(time, X, v_grid, pp)
    signals = {nm: plant_sig[i].copy() for i, nm in enumerate(eng.signal_names)}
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
    if status == Status.SUCCESS:
        for nm, arr in signals.items():
            if not np.all(np.isfinite(arr)):
                j = int(np.flatnonzero(~np.isfinite(arr))[0])
                status = Status.NONFINITE
                message = f"signal {nm} became NaN or Inf at t = {time[j]:.6g} s"
                break
    return Result(
        time=time,
        signals=signals,
        status=status,
        message=message,
        stats=stats,
        options=o,
        params=loop.values(P),
        controller=law.name,
        state_labels=tuple(loop.state_names),
        extra={"samples": {"t": np.arange(N) * Ts, "x_meas": x_meas.T.copy(),
                           "v_cmd": np.asarray(v_cmd).copy(), "xi": xi_k.T.copy()}},
        health=health_inputs(loop, time, signals, P, slice(0, N * m, m), o.compiled),
    )
