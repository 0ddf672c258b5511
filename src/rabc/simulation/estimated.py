"""The sampled-data period when the law reads an estimate: sensors, then the estimator.

The period of :mod:`rabc.simulation.sampled` with a :class:`~rabc.estimation.Measurement` and
an estimator (:func:`~rabc.estimation.build_estimator`): the readings ``y_k = h(x(t_k)) + w_k``
(rounded to the sensors' resolution), the estimator's step (its update alone at the first
sample), the law on ``x̂_k``, the hold and the plant. The settings of a run
(:func:`sensors`), the estimator's part of the period state (:func:`estimator_start`) and the
signals it adds to the Result (:func:`with_estimates`) are here too.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import ParameterError
from ..estimation import Estimator, EstimatorOptions, Measurement, nominal_theta_d
from . import compiled as _compiled
from .inverse import inverse_signals, noise_aware_inverse
from .options import SampledOptions
from .result import Result

__all__ = ["estimator_start", "period_estimated", "sensors", "with_estimates"]


def period_estimated(eng, o: SampledOptions, est: Estimator) -> ca.Function:
    """The period with sensors and an estimator: the law reads ``x̂``.

    ``s = [x; ξ; v_wait; v_last; x̂_{k−1}; vec P_{k−1}; v_{k−1}; θ̂_{k−1}; θ̂_d,{k−1};
    started]``, ``w = [t_k; w_k (m)]``, ``c`` as the state-feedback period's, ``y = [x̂_k;
    v_cmd; v_app; x(t); signals; y_k; ν_k; vec S_k; diag P_k; d̂_k]`` (``x̂`` of the
    estimator's ``na`` entries in ``s``, the law's ``n`` in ``y``; ``d̂`` the lumped input when
    the EKF carries it)."""
    n, nxi, m, p, na = eng.n, eng.law.n_states, est.m, est.p, est.na
    npp, npc = eng.pp.size, eng.law.params.size
    step = eng.step(o.discretisation)
    ne = na + na * na + 1 + p + 4
    s = ca.MX.sym("s", n + nxi + 2 + ne + 1)
    w = ca.MX.sym("w", 1 + m)
    c = ca.MX.sym("c", npp + npc + 2 * n + 2)  # [plant values; p; q; v_max; rate; σ]
    x, xi, v_wait, v_last = s[:n], s[n:n + nxi], s[n + nxi], s[n + nxi + 1]
    e0 = n + nxi + 2
    xh_prev, P_prev = s[e0:e0 + na], s[e0 + na:e0 + na + na * na]
    j = e0 + na + na * na
    v_prev, th_prev, thd_prev = s[j], s[j + 1:j + 1 + p], s[j + 1 + p:j + 5 + p]
    started = s[j + 5 + p]
    t = w[0]
    pp, pc = c[:npp], c[npp:npp + npc]
    v_max, rate = c[npp + npc + n], c[npp + npc + n + 1]
    hx = est.measurement.function(est.state_names)(x) if None in est.outputs else None
    y = ca.vertcat(*[x[i] if i is not None else hx[k]
                     for k, i in enumerate(est.outputs)]) + w[1:]   # y = h(x) + w
    qs = est.measurement.quantisation
    if any(qs):
        y = ca.vertcat(*[qj * ca.floor(y[k] / qj + 0.5) if qj > 0 else y[k]
                         for k, qj in enumerate(qs)])
    stepped = est.step(xh_prev, P_prev, y, t - o.Ts, v_prev, th_prev, thd_prev)
    first = est.update(xh_prev, P_prev, y)
    xa, Pk, nu, S = (ca.if_else(started, a, b) for a, b in zip(stepped, first, strict=True))
    xh = xa[:n]  # the law reads the states (not the lumped input)
    inv = inverse_signals(eng.law) if o.inverse_width > 0 else None
    if inv is None:
        v_cmd, xi_next, sig = step(t, xh, xi, pc, o.Ts)
    else:  # the inverse's width from the uncertainty of x̂: σ_ud² = J P Jᵀ, J = ∂u_d/∂x̂
        a = [ca.MX.sym(nm, k) for nm, k in (("t", 1), ("x", n), ("xi", nxi), ("p", npc))]
        res = step(a[0], a[1], a[2], a[3], o.Ts)
        Hud = ca.Function("step_ud", a, [*res, ca.jacobian(res[2][inv[0]], a[1])])
        v_cmd, xi_next, sig, J = Hud(t, xh, xi, pc)
        if est.kind == "ekf":
            Px = ca.reshape(Pk, na, na)[:n, :n]
        else:  # no covariance: the sensors' noise on the states they read
            Hm = est.measurement.H(list(est.state_names))
            Px = ca.DM(Hm.T @ est.measurement.R() @ Hm)
        eps = pc[eng.law.params.offset("eps")]
        v_cmd = noise_aware_inverse(sig, inv, eps, o.inverse_width * ca.sqrt(J @ Px @ J.T))
    v_app = v_wait if o.delay else v_cmd
    if o.rate_limit is not None:  # the slew limit, then the magnitude limit
        v_app = ca.fmin(ca.fmax(v_app, v_last - rate * o.Ts), v_last + rate * o.Ts)
    if o.saturation is not None:
        v_app = ca.fmin(ca.fmax(v_app, -v_max), v_max)
    lay = eng.law.signals
    th = sig[lay["theta_hat"].slice]
    thd = (sig[lay["theta_d_hat"].slice] if "theta_d_hat" in lay
           else ca.DM(nominal_theta_d(eng.law.system)))
    xs = eng.integrate(o, x, t, v_app, pp)
    s_next = ca.vertcat(xs[:, -1], xi_next, v_cmd, v_app, xa, Pk, v_app, th, thd, 1.0)
    out = ca.vertcat(xh, v_cmd, v_app, ca.vec(xs), sig, y, nu, S,
                     ca.diag(ca.reshape(Pk, na, na))[:n], xa[n:])
    G = ca.Function("sampled_period", [s, w, c], [s_next, out])
    if o.plant_integrator == "rk4":
        G = G.expand()
        lib = (_compiled.build([G], label=f"sampled-{eng.law.name}-{est.kind}",
                               required=bool(o.compiled))
               if o.compiled is not False else None)
        if lib is not None:
            G = lib.function("sampled_period")
    return G


def sensors(loop, o: SampledOptions, measurement: Measurement | None,
             estimator: EstimatorOptions | str | None
             ) -> tuple[SampledOptions, Measurement | None, EstimatorOptions | None]:
    """The run's options, sensors and estimator (``None``: the law reads the measurement).

    Without an estimator a ``measurement`` must list every state; it becomes the options'
    ``noise`` and ``quantisation``. With one, the options' ``noise`` and ``quantisation``
    (when no ``measurement`` is given) become a measurement of every state."""
    eopts = (estimator if isinstance(estimator, EstimatorOptions)
             else EstimatorOptions("none" if estimator is None else estimator))
    names = list(loop.law.system.state_names)
    if measurement is not None and not isinstance(measurement, Measurement):
        raise ParameterError("measurement", f"measurement must be a Measurement, got "
                                            f"{type(measurement).__name__}")
    if measurement is not None and (np.any(np.asarray(o.noise or 0.0) > 0)
                                    or o.quantisation is not None):
        raise ParameterError("measurement", "give the sensors' noise either as a measurement "
                                            "or as noise/quantisation (every state), not both")
    if measurement is not None:
        o = o.replace(noise=None)
    if not eopts.active:
        if measurement is None:
            return o, None, None
        if measurement.expressions:
            raise ParameterError("outputs", f"without an estimator the law reads the states "
                                            f"themselves, but {measurement.expressions[0][0]!r} "
                                            f"is an expression of them; measure the states or "
                                            f"choose an estimator (ekf)")
        if not measurement.every_state(names):
            missing = [nm for nm in names if nm not in measurement.outputs]
            raise ParameterError("outputs", f"without an estimator the law reads every state, "
                                            f"but {', '.join(missing)} is not measured; add "
                                            f"it to the outputs or choose an estimator (ekf, "
                                            f"high-gain)")
        idx = measurement.indices(names)
        std, q = np.zeros(len(names)), np.zeros(len(names))
        std[idx], q[idx] = measurement.noise, measurement.quantisation
        if np.any(q > 0) and not np.all(q > 0):
            raise ParameterError("quantisation", "without an estimator the quantisation must "
                                                 "be given for every state or for none")
        return (o.replace(noise=tuple(std.tolist()),
                          quantisation=tuple(q.tolist()) if np.all(q > 0) else None),
                None, None)
    if measurement is None:
        if o.noise is None:
            raise ParameterError("measurement", "an estimator needs the sensors' noise: give a "
                                                "measurement (outputs, noise) or noise")
        std = V.vector("noise", o.noise, len(names))
        q = (np.zeros(len(names)) if o.quantisation is None
             else V.vector("quantisation", o.quantisation, len(names)))
        measurement = Measurement(tuple(names), tuple(std.tolist()), tuple(q.tolist()))
    return o.replace(noise=None, quantisation=None), measurement, eopts


def estimator_start(loop, est: Estimator) -> np.ndarray:
    """The estimator's part of the period state: ``x̂_{-1}``, ``P_{-1}`` (the prior of the
    first update), the previous command, estimates (unused before the first sample) and the
    started flag 0."""
    system = loop.law.system
    theta = (np.asarray(system.theta_min) + np.asarray(system.theta_max)) / 2
    return np.concatenate([est.x0, est.P0.ravel(order="F"), [0.0], theta,
                           nominal_theta_d(system), [0.0]])


def with_estimates(res: Result, loop, est: Estimator, Y: np.ndarray, N: int) -> Result:
    """Add the estimator's signals to ``res``: ``x1_hat …``, ``x1_sd …`` (EKF), ``nis``
    (EKF), the readings ``<output>_meas`` of the measured states only (``y<k>_meas`` for the
    ``k``-th output when it is an expression of the states), ``d<n>_hat`` (the EKF's lumped
    input, when it carries one)."""
    n, m = est.n, est.m
    nsig = len(loop.law.signal_names)
    msub = res.options.substeps
    j = n + 2 + n * msub + nsig
    y, nu = Y[j:j + m], Y[j + m:j + 2 * m]
    S = Y[j + 2 * m:j + 2 * m + m * m]
    pdiag = Y[j + 2 * m + m * m:j + 2 * m + m * m + n]
    nis = np.full(N, np.nan)
    if est.kind == "ekf":  # NIS_k = ν_kᵀ S_k⁻¹ ν_k
        Sk = S[:, :N].T.reshape(N, m, m).transpose(0, 2, 1)
        nis = np.einsum("ki,ki->k", nu[:, :N].T,
                        np.linalg.solve(Sk, nu[:, :N].T[..., None])[..., 0])

    def held(a: np.ndarray) -> np.ndarray:
        if N == 0:
            return np.full(1, np.nan)
        return np.concatenate([np.repeat(a, msub), a[-1:]])

    sig = dict(res.signals)
    for i in range(n):
        sig.pop(f"x{i + 1}_meas", None)
        sig[f"x{i + 1}_hat"] = held(Y[i, :N])
        if est.kind == "ekf":
            sig[f"x{i + 1}_sd"] = held(np.sqrt(np.maximum(pdiag[i, :N], 0.0)))
    for k, i in enumerate(est.outputs):  # a state's reading; y<k+1>: an expression's
        sig[f"x{i + 1}_meas" if i is not None else f"y{k + 1}_meas"] = held(y[k, :N])
    if est.kind == "ekf":
        sig["nis"] = held(nis)
    if est.na > n:  # the lumped input acting on ẋ_n
        sig[f"d{n}_hat"] = held(Y[j + 2 * m + m * m + n, :N])
    extra = dict(res.extra)
    extra["estimation"] = {"kind": est.kind, "states": list(est.state_names),
                           "outputs": list(est.measurement.outputs),
                           "x_hat": Y[:n, :N].T.copy(), "y": y[:, :N].T.copy(),
                           "nu": nu[:, :N].T.copy(), "nis": nis}
    return dataclasses.replace(res, signals=sig, extra=extra)
