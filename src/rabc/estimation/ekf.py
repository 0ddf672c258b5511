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

**The lumped input state** (``EstimatorOptions.lumped``; by default when not every state is
measured). The filter's state is ``[x̂; d̂]`` with ``ẋ_n = … + d̂`` and ``d̂`` a random walk:
the bias state of an augmented Kalman filter for an unknown input (Friedland, IEEE TAC 14(4),
1969) and the extended state of an extended-state observer (Han, IEEE TIE 56(3), 2009;
Gao, ACC 2003). What the nominal model misses on ``ẋ_n`` (the dead-zone estimate's error,
the parameters', the disturbance) is estimated rather than trusted: ``Q_nn = 0`` and the
walk's variance over one sample is ``(ḋ̄ Ts)² + (Σ_j Δθ_j |dφ_nj/dt| Ts)²``, ``ḋ̄`` a bound on
the disturbance's rate (``lumped_rate``) and ``dφ_nj/dt = ∂φ_nj/∂x · ẋ̂`` along the model (AD).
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
    lumped = options.lumped_state(measurement.every_state(names))
    na = n + 1 if lumped else n
    h = measurement.function(names)
    R = measurement.R()
    x, Pv, y, t, v, th, thd = _syms(na, m, p)
    xs = [x[i] for i in range(n)]

    def rhs(xx, tt):
        f = nominal_rhs(system, xx[:n], tt, v, th, thd)
        if not lumped:
            return f
        # the lumped input d̂ (the ESO's total disturbance) acts on ẋ_n and is constant
        return ca.vertcat(f[:n - 1], f[n - 1] + xx[n], ca.SX(0.0))

    phi = rk4(rhs, x, t, Ts, options.substeps)
    F = ca.jacobian(phi, x)  # ∂Φ/∂x̂ by AD
    q_user = options.per_state("q", n)
    width = np.asarray(system.theta_max) - np.asarray(system.theta_min)
    rows = system.regressors(xs, t)
    if q_user is not None:
        diag, const = [ca.SX(qi ** 2) for qi in q_user], list(q_user ** 2)
    else:
        dbar = options.per_state("disturbance", n)
        dbar = np.zeros(n) if dbar is None else dbar
        par = [sum(ca.fabs(rows[i][j]) * float(width[j]) for j in range(p)) * Ts
               for i in range(n)]
        diag = [(float(dbar[i]) * Ts) ** 2 + ca.SX(par[i]) ** 2 for i in range(n)]
        const = list((dbar * Ts) ** 2)
        if lumped:  # what the model misses on ẋ_n is the lumped state's, not white noise
            diag[n - 1], const[n - 1] = ca.SX(0.0), 0.0
    if lumped:  # d̂ a random walk: its step over one sample from the lumped input's rate
        walk = (float(options.lumped_rate or 0.0) * Ts) ** 2
        const.append(walk)
        if q_user is None:  # + Δθ_j |dφ_nj/dt| along the nominal model (the box's share)
            xdot = rhs(x, t)[:n]
            dphi = [ca.dot(ca.jacobian(ca.SX(rows[n - 1][j]), x)[:n].T, xdot)
                    for j in range(p)]
            walk = walk + (sum(ca.fabs(dphi[j]) * float(width[j]) for j in range(p))
                           * Ts) ** 2
        diag.append(ca.SX(walk))
    Q = ca.diag(ca.vertcat(*diag))
    Q_const = np.diag(const)
    P = ca.reshape(Pv, na, na)
    P_pred = F @ P @ F.T + Q                                  # P⁻ = F P Fᵀ + Q
    predict = ca.Function("ekf_predict", [x, Pv, t, v, th, thd],
                          [phi, ca.vec((P_pred + P_pred.T) / 2)])

    xm, Pm = ca.SX.sym("x_prior", na), ca.SX.sym("P_prior", na * na)
    Pm_ = ca.reshape(Pm, na, na)
    Rs = ca.DM(R)
    hx = h(xm[:n])
    Hs = ca.jacobian(hx, xm)                                  # H = ∂h/∂x̂⁻ by AD
    if ca.depends_on(Hs, xm):                                 # a nonlinear output
        nu = y - hx                                           # innovation
    else:                                                     # y = H x: H a constant matrix
        Hs = ca.DM(np.array(ca.evalf(Hs), dtype=float))
        nu = y - Hs @ xm
    S = Hs @ Pm_ @ Hs.T + Rs
    K = ca.solve(S, Hs @ Pm_).T                               # K = P⁻ Hᵀ S⁻¹ (S, P⁻ symmetric)
    IKH = ca.DM.eye(na) - K @ Hs
    P_new = IKH @ Pm_ @ IKH.T + K @ Rs @ K.T                  # Joseph form
    update = ca.Function("ekf_update", [xm, Pm, y],
                         [xm + K @ nu, ca.vec(P_new), nu, ca.vec(S)],
                         ["x_prior", "P_prior", "y"], list(Estimator.STEP_OUT))

    xp, Pp = predict(x, Pv, t, v, th, thd)
    step = ca.Function("ekf_step", [x, Pv, y, t, v, th, thd], update(xp, Pp, y),
                       list(Estimator.STEP_IN), list(Estimator.STEP_OUT))
    return Estimator("ekf", n, m, p, Ts, tuple(names), tuple(measurement.state_indices(names)),
                     step, update, np.zeros(na), _P0(options, measurement, names, na),
                     Q_const, R, measurement, options, na)


def _P0(options: EstimatorOptions, measurement: Measurement, names, na: int) -> np.ndarray:
    """The initial covariance: ``options.P0`` (standard deviations of the states), else
    ``10 σ`` (at least the resolution) for a measured state and 1 for the others; 1 for the
    lumped input."""
    n = len(names)
    sd = np.ones(na)
    given = options.per_state("P0", n)
    if given is not None:
        sd[:n] = given
    else:
        for j, i in enumerate(measurement.state_indices(names)):
            if i is not None:
                sd[i] = max(10 * measurement.noise[j], measurement.quantisation[j])
    return np.diag(sd ** 2)
