"""State estimation for sampled runs: the measurement model, the EKF, the high-gain observer.

:func:`build_estimator` builds the estimator a sampled run (or exported code) calls once per
sample; its interface is described in :mod:`rabc.estimation.estimator`.
"""

from __future__ import annotations

from .. import _validate as V
from ..errors import ParameterError
from ..model.system import StrictFeedbackSystem
from .ekf import build_ekf
from .estimator import Estimator, nominal_theta_d
from .highgain import build_high_gain, high_gain_gains
from .measurement import ESTIMATORS, EstimatorOptions, Measurement, check_observable

__all__ = ["ESTIMATORS", "Estimator", "EstimatorOptions", "Measurement", "build_estimator",
           "check_observable", "high_gain_gains", "nominal_theta_d"]


def build_estimator(system: StrictFeedbackSystem, measurement: Measurement, Ts: float,
                    options: EstimatorOptions | str = "ekf") -> Estimator:
    """The estimator of ``system`` from ``measurement``, discretised at the sample time ``Ts``.

    Parameters
    ----------
    system : StrictFeedbackSystem
        The known structure (the nominal model: ``f_i``, ``g_i``, ``φ_i``, the boxes); the
        estimator never sees the plant.
    measurement : Measurement
        The outputs, their noise and resolution.
    Ts : float or None
        The sample period (an estimator needs one).
    options : EstimatorOptions or {"ekf", "high-gain"}

    Returns
    -------
    Estimator
        Its ``step(x̂, P, y, t, v, θ̂, θ̂_d) -> (x̂⁺, P⁺, ν, S)`` and ``update(x̂⁻, P⁻, y)``
        Functions (the layout: :mod:`rabc.estimation.estimator`); ``x̂`` has ``na`` entries
        (``n``, or ``n + 1`` for an EKF with the lumped input state).

    Examples
    --------
    >>> import numpy as np
    >>> from rabc.study import example2
    >>> sys2 = example2.system()
    >>> est = build_estimator(sys2, Measurement(("x1",), 1e-4), 1e-3)
    >>> est.step.name_in()
    ['x_hat', 'P', 'y', 't', 'v', 'theta_hat', 'theta_d_hat']
    >>> est.na  # from x1 alone: x1, x2 and the lumped input d̂
    3
    >>> x, P, nu, S = est.step(np.zeros(est.na), est.P0.ravel(), [1e-4], 0.0, 0.0, [0.5],
    ...                        [1.0, 0.0, 1.0, 0.0])
    >>> x.shape, P.shape, nu.shape, S.shape
    ((3, 1), (9, 1), (1, 1), (1, 1))
    """
    opts = options if isinstance(options, EstimatorOptions) else EstimatorOptions(options)
    if not opts.active:
        raise ParameterError("type", "build_estimator builds an estimator: type must be "
                                     "'ekf' or 'high-gain'")
    if Ts is None:
        raise ParameterError("sample_time", "an estimator runs on the sampled controller: give "
                                            "a sample time (sample_time, Ts)")
    Ts = V.positive("Ts", Ts)
    check_observable(system, measurement)
    build = build_ekf if opts.type == "ekf" else build_high_gain
    return build(system, measurement, Ts, opts)
