"""A state estimator as one CasADi Function: its inputs, its state layout, its nominal model.

Both estimators (:mod:`~rabc.estimation.ekf`, :mod:`~rabc.estimation.highgain`) are built
once, like a law, and called once per sample by the sampled-data simulation (and by exported
code) with the same interface::

    (x̂_k, P_k, ν_k, S_k) = step(x̂_{k−1}, P_{k−1}, y_k, t_{k−1}, v_{k−1}, θ̂_{k−1}, θ̂_d,{k−1})
    (x̂_0, P_0, ν_0, S_0) = update(x̂⁻_0, P⁻_0, y_0)                      the first sample

``x̂`` (n) is the estimate the law reads, ``P`` (n², column-major) its covariance, ``y`` (m)
the sensor readings, ``v_{k−1}`` the command the plant received over the last period (after
saturation and delay), ``θ̂`` (p) and ``θ̂_d`` (4) the law's projected estimates over that
period; ``ν`` (m) is the innovation and ``S`` (m², column-major) its covariance.

The model the estimator sees is the nominal one (it never sees the plant)::

    ẋ_i = f_i(x) + g_i(x) x_{i+1} + θ̂ᵀφ_i(x)        (i < n)
    ẋ_n = f_n(x) + g_n(x) û + θ̂ᵀφ_n(x),   û = m̂_r max(v − b̂_r, 0) + m̂_l min(v − b̂_l, 0)

with ``m̂_r = θ̂_d1``, ``b̂_r = θ̂_d2/θ̂_d1`` (and the left side alike): the estimated
dead-zone applied to the command sent. It is integrated over one sample by fixed-step RK4.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..model.system import StrictFeedbackSystem
from .measurement import EstimatorOptions, Measurement

__all__ = ["Estimator", "nominal_rhs", "nominal_theta_d", "rk4"]


@dataclass(frozen=True)
class Estimator:
    """A built estimator: its Functions and the layout of their inputs (module docstring).

    Attributes
    ----------
    kind : {"ekf", "high-gain"}
    n, m, p : int
        States, outputs, unknown parameters.
    Ts : float
        The sample period the Functions are discretised at.
    state_names : tuple of str
        The states ``x̂`` estimates, in order.
    outputs : tuple of int or None
        The state each output measures (``None`` for an output that is an expression of the
        states: ``measurement.function`` gives every output, ``y = h(x)``).
    step, update : casadi.Function
        The per-sample step and the first sample's update (module docstring).
    x0, P0 : ndarray
        The default initial estimate (``(n,)``) and covariance (``(n, n)``).
    Q, R : ndarray
        The EKF's constant process noise (``na × na``, without the state-dependent parameter
        term) and measurement noise (``m × m``); zeros for the high-gain observer.
    na : int
        The size of the estimator's own estimate ``x̂``: ``n``, or ``n + 1`` for an EKF with
        the lumped input state (``x̂_{n+1} = d̂``, after the states); the law reads
        ``x̂[:n]``. ``0`` when built: ``n``.
    """

    kind: str
    n: int
    m: int
    p: int
    Ts: float
    state_names: tuple[str, ...]
    outputs: tuple[int | None, ...]
    step: ca.Function
    update: ca.Function
    x0: np.ndarray
    P0: np.ndarray
    Q: np.ndarray
    R: np.ndarray
    measurement: Measurement
    options: EstimatorOptions
    na: int = 0

    def __post_init__(self) -> None:
        if not self.na:
            object.__setattr__(self, "na", self.n)

    #: the names of ``step``'s inputs and outputs, in order (the layout exported code follows)
    STEP_IN = ("x_hat", "P", "y", "t", "v", "theta_hat", "theta_d_hat")
    STEP_OUT = ("x_hat_next", "P_next", "nu", "S")

    @property
    def state_size(self) -> int:
        """Entries of the estimator's state ``[x̂; vec(P)]``."""
        return self.na + self.na * self.na


def nominal_theta_d(system: StrictFeedbackSystem) -> np.ndarray:
    """The dead-zone parameters ``θ_d`` the estimator assumes when the law has no estimate of
    them: the middle of the dead-zone model's box, or ``A·0 + a`` without a box (a law with
    no dead-zone estimate and no box: ``[1, 0, 1, 0]``, no dead-zone)."""
    dz = system.deadzone
    if dz.eta_min is not None:
        eta = (np.asarray(dz.eta_min) + np.asarray(dz.eta_max)) / 2
        out = np.asarray(dz.theta_d(list(eta)), dtype=float)
    else:
        out = np.asarray(dz.a, dtype=float)
    if not (out[0] > 0 and out[2] > 0):
        return np.array([1.0, 0.0, 1.0, 0.0])
    return out


def nominal_rhs(system: StrictFeedbackSystem, x, t, v, theta_hat, theta_d_hat) -> ca.SX:
    """The right-hand side of the nominal model (module docstring), symbolic."""
    n = system.n
    xs = [x[i] for i in range(n)]
    f = system.known(xs, t) or [0.0] * n
    g = system.couplings(xs, t)
    phi = system.regressors(xs, t)
    mr, ml = theta_d_hat[0], theta_d_hat[2]
    br, bl = theta_d_hat[1] / mr, theta_d_hat[3] / ml
    u_hat = mr * ca.fmax(v - br, 0) + ml * ca.fmin(v - bl, 0)  # (2) with the estimates
    rows = []
    for i in range(n):
        drive = xs[i + 1] if i < n - 1 else u_hat
        rows.append(f[i] + g[i] * drive
                    + sum(theta_hat[j] * phi[i][j] for j in range(system.p)))
    return ca.vertcat(*map(ca.SX, rows))


def rk4(rhs, x: ca.SX, t: ca.SX, h: float, steps: int) -> ca.SX:
    """``steps`` classical Runge–Kutta steps of ``ẋ = rhs(x, t)`` over ``h`` (symbolic)."""
    dt = h / steps
    for k in range(steps):
        tk = t + k * dt
        k1 = rhs(x, tk)
        k2 = rhs(x + dt / 2 * k1, tk + dt / 2)
        k3 = rhs(x + dt / 2 * k2, tk + dt / 2)
        k4 = rhs(x + dt * k3, tk + dt)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x
