"""The extended Kalman filter on the nominal model, as CasADi Functions built once.

Predict over one sample (RK4 of the nominal model, :mod:`~rabc.estimation.estimator`)::

    x̂⁻ = Φ(x̂, v),   F = ∂Φ/∂x̂ (CasADi AD),   P⁻ = F P Fᵀ + Q(x̂)

and update with the readings ``y = h(x) + w`` (Joseph form, which keeps ``P`` symmetric
positive definite in floating point)::

    ν = y − h(x̂⁻),   H = ∂h/∂x̂⁻ (CasADi AD),   S = H P⁻ Hᵀ + R,   K = P⁻ Hᵀ S⁻¹
    x̂ = x̂⁻ + K ν,   P = (I − K H) P⁻ (I − K H)ᵀ + K R Kᵀ

``R = diag(σ_j² + q_j²/12)`` from the sensors. The default ``Q`` is diagonal, from what the
user declares: a bound ``d̄_i`` on each state's disturbance and the parameter box's width
``Δθ = θ_max − θ_min``, each over one sample,
``Q_ii = (d̄_i Ts)² + (Σ_j |φ_ij(x̂)| Δθ_j Ts)²``; ``EstimatorOptions.q`` replaces it by
``diag(q²)``.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model.system import StrictFeedbackSystem
from .estimator import Estimator, nominal_rhs, rk4
from .measurement import EstimatorOptions, Measurement

__all__ = ["build_ekf"]


def _syms(n: int, m: int, p: int):
    return (ca.SX.sym("x_hat", n), ca.SX.sym("P", n * n), ca.SX.sym("y", m), ca.SX.sym("t"),
            ca.SX.sym("v"), ca.SX.sym("theta_hat", p), ca.SX.sym("theta_d_hat", 4))


def build_ekf(system: StrictFeedbackSystem, measurement: Measurement, Ts: float,
              options: EstimatorOptions) -> Estimator:
    """The EKF of ``system`` read through ``measurement`` at the sample time ``Ts``."""
    n, p, m = system.n, system.p, measurement.m
    names = list(system.state_names)
    h = measurement.function(names)
    R = measurement.R()
    x, Pv, y, t, v, th, thd = _syms(n, m, p)
    xs = [x[i] for i in range(n)]

    def rhs(xx, tt):
        return nominal_rhs(system, xx, tt, v, th, thd)

    phi = rk4(rhs, x, t, Ts, options.substeps)
    F = ca.jacobian(phi, x)  # ∂Φ/∂x̂ by AD
    q_user = options.per_state("q", n)
    if q_user is not None:
        Q = ca.SX(np.diag(q_user ** 2))
        Q_const = np.diag(q_user ** 2)
    else:
        dbar = options.per_state("disturbance", n)
        dbar = np.zeros(n) if dbar is None else dbar
        width = np.asarray(system.theta_max) - np.asarray(system.theta_min)
        rows = system.regressors(xs, t)
        par = [sum(ca.fabs(rows[i][j]) * float(width[j]) for j in range(p)) * Ts
               for i in range(n)]
        Q = ca.diag(ca.vertcat(*[(float(dbar[i]) * Ts) ** 2 + ca.SX(par[i]) ** 2
                                 for i in range(n)]))
        Q_const = np.diag((dbar * Ts) ** 2)
    P = ca.reshape(Pv, n, n)
    P_pred = F @ P @ F.T + Q                                  # P⁻ = F P Fᵀ + Q
    predict = ca.Function("ekf_predict", [x, Pv, t, v, th, thd],
                          [phi, ca.vec((P_pred + P_pred.T) / 2)])

    xm, Pm = ca.SX.sym("x_prior", n), ca.SX.sym("P_prior", n * n)
    Pm_ = ca.reshape(Pm, n, n)
    Rs = ca.DM(R)
    hx = h(xm)
    Hs = ca.jacobian(hx, xm)                                  # H = ∂h/∂x̂⁻ by AD
    if ca.depends_on(Hs, xm):                                 # a nonlinear output
        nu = y - hx                                           # innovation
    else:                                                     # y = H x: H a constant matrix
        Hs = ca.DM(np.array(ca.evalf(Hs), dtype=float))
        nu = y - Hs @ xm
    S = Hs @ Pm_ @ Hs.T + Rs
    K = ca.solve(S, Hs @ Pm_).T                               # K = P⁻ Hᵀ S⁻¹ (S, P⁻ symmetric)
    IKH = ca.DM.eye(n) - K @ Hs
    P_new = IKH @ Pm_ @ IKH.T + K @ Rs @ K.T                  # Joseph form
    update = ca.Function("ekf_update", [xm, Pm, y],
                         [xm + K @ nu, ca.vec(P_new), nu, ca.vec(S)],
                         ["x_prior", "P_prior", "y"], list(Estimator.STEP_OUT))

    xp, Pp = predict(x, Pv, t, v, th, thd)
    step = ca.Function("ekf_step", [x, Pv, y, t, v, th, thd], update(xp, Pp, y),
                       list(Estimator.STEP_IN), list(Estimator.STEP_OUT))
    return Estimator("ekf", n, m, p, Ts, tuple(names), tuple(measurement.state_indices(names)),
                     step, update, np.zeros(n), _P0(options, measurement, names, Q_const),
                     Q_const, R, measurement, options)


def _P0(options: EstimatorOptions, measurement: Measurement, names, Q) -> np.ndarray:
    """The initial covariance: ``options.P0`` (standard deviations), else ``10 σ`` (at least
    the resolution) for a measured state and 1 for the others."""
    n = len(names)
    sd = options.per_state("P0", n)
    if sd is None:
        sd = np.ones(n)
        for j, i in enumerate(measurement.state_indices(names)):
            if i is not None:
                sd[i] = max(10 * measurement.noise[j], measurement.quantisation[j])
    return np.diag(sd ** 2)
