"""The high-gain observer of the strict-feedback chain from ``y = x1`` (Khalil and Praly, 2014).

Over one sample, with ``y`` held::

    dx̂_i/dt = f_i(x̂) + g_i(x̂) x̂_{i+1} + θ̂ᵀφ_i(x̂) + (a_i / ε^i)(y − x̂_1)   (x̂_{n+1} := û)

integrated by fixed-step RK4, then each ``x̂_i`` is saturated at ``±bound_i`` (against the
peaking of the first samples). The gains are binomial, ``a_i = C(n, i)``, so
``s^n + a_1 s^{n−1} + … + a_n = (s + 1)^n`` is Hurwitz and the linear error dynamics have
every pole at ``−1/ε``. ``ε`` (default ``20 Ts``) must be small against the loop's time
constants but large against ``Ts`` (RK4 over ``Ts`` is stable for ``Ts/ε`` below about 2.7);
the noise on ``y`` reaches ``x̂_i`` amplified by about ``ε^{−(i−1)}``: the observer's known
trade-off. It needs no covariance: ``P`` is passed through and ``S`` is zero.
"""

from __future__ import annotations

from math import comb

import casadi as ca
import numpy as np

from ..errors import ParameterError
from ..model.system import StrictFeedbackSystem
from .estimator import Estimator, nominal_rhs, rk4
from .measurement import EstimatorOptions, Measurement

__all__ = ["build_high_gain", "high_gain_gains"]


def high_gain_gains(n: int, epsilon: float) -> np.ndarray:
    """The observer's gains ``a_i / ε^i`` with binomial ``a_i = C(n, i)``.

    >>> high_gain_gains(2, 0.5).tolist()
    [4.0, 4.0]
    """
    return np.array([comb(n, i) / epsilon ** i for i in range(1, n + 1)])


def build_high_gain(system: StrictFeedbackSystem, measurement: Measurement, Ts: float,
                    options: EstimatorOptions) -> Estimator:
    """The high-gain observer of ``system`` from its first state."""
    n, p = system.n, system.p
    names = list(system.state_names)
    if measurement.outputs != (names[0],) or measurement.expressions:
        raise ParameterError("outputs", f"the high-gain observer reads the first state only: "
                                        f"outputs must be [{names[0]!r}], got "
                                        f"{list(measurement.outputs)}; use the EKF for other "
                                        f"outputs")
    eps = options.epsilon if options.epsilon is not None else 20 * Ts
    L = high_gain_gains(n, eps)
    bound = options.per_state("bound", n)
    if bound is None and system.region is not None:
        bound = np.array([max(abs(r[0]), abs(r[1])) if r else np.inf for r in system.region])
    x, Pv, y = ca.SX.sym("x_hat", n), ca.SX.sym("P", n * n), ca.SX.sym("y", 1)
    t, v = ca.SX.sym("t"), ca.SX.sym("v")
    th, thd = ca.SX.sym("theta_hat", p), ca.SX.sym("theta_d_hat", 4)

    def rhs(xx, tt):
        return nominal_rhs(system, xx, tt, v, th, thd) + ca.DM(L) * (y - xx[0])

    xn = rk4(rhs, x, t, Ts, options.substeps)
    if bound is not None:
        b = ca.DM(np.where(np.isfinite(bound), bound, 1e300))
        xn = ca.fmin(ca.fmax(xn, -b), b)  # saturation against peaking
    nu = y - x[0]
    S = ca.SX.zeros(1)
    step = ca.Function("high_gain_step", [x, Pv, y, t, v, th, thd], [xn, Pv, nu, S],
                       list(Estimator.STEP_IN), list(Estimator.STEP_OUT))
    xm, Pm = ca.SX.sym("x_prior", n), ca.SX.sym("P_prior", n * n)
    first = ca.vertcat(y, xm[1:])  # the first reading replaces x̂_1
    update = ca.Function("high_gain_update", [xm, Pm, y], [first, Pm, y - xm[0], S],
                         ["x_prior", "P_prior", "y"], list(Estimator.STEP_OUT))
    zero = np.zeros((n, n))
    return Estimator("high-gain", n, 1, p, Ts, tuple(names), (0,), step, update, np.zeros(n),
                     zero, zero, np.zeros((1, 1)), measurement, options)
