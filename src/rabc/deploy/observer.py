"""The estimator as the deployed controller runs it: measured outputs in, state estimate out.

With an estimator the controller a board runs reads the measured outputs ``y`` rather than the
state. Each sample it first advances its estimator, then runs the law on the estimate::

    (s_next, x_hat) = estimate(t, s, y, u, xi, p, Ts)     the estimator's sample
    (v, xi_next)    = step(t, x_hat, xi, p, Ts)           the law's step, as without one

``s`` is the estimator's whole state (the estimate and its covariance, packed as the
estimator lays them out), ``u`` the command sent at the previous sample and ``xi`` the law's
state at this sample (its estimates ``θ̂``, which the estimator's model uses). The stepping
controller (:class:`~rabc.ControllerRuntime`), the C export and the FMU evaluate this one
Function, :attr:`DeployedEstimator.function`, so that they agree to the bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputError, InputTypeError

__all__ = ["ESTIMATE_INPUTS", "ESTIMATE_OUTPUTS", "DeployedEstimator", "deploy_estimator"]

#: The inputs of :attr:`DeployedEstimator.function`, in order.
ESTIMATE_INPUTS = ("t", "s", "y", "u", "xi", "p", "Ts")
#: Its outputs, in order.
ESTIMATE_OUTPUTS = ("s_next", "x_hat")


@dataclass(frozen=True)
class DeployedEstimator:
    """An estimator in the form the deployed controller calls it (see the module docstring).

    Attributes
    ----------
    function : casadi.Function
        ``(t, s, y, u, xi, p, Ts) -> (s_next, x_hat)``, SX.
    s0 : tuple of float
        The estimator's state at the start (the initial estimate and covariance).
    output_names : tuple of str
        What each entry of ``y`` measures, in the plant's own names.
    state_names : tuple of str
        A name per entry of ``s`` (``x_hat[0]``, ``P[0,0]``, …), for headers and READMEs.
    kind : str
        The estimator's type in words (``"ekf"``, ``"high-gain"``).
    Ts : float or None
        The sample period the estimator is discretised at (``None``: any).
    """

    function: ca.Function
    s0: tuple[float, ...]
    output_names: tuple[str, ...]
    state_names: tuple[str, ...]
    kind: str = "estimator"
    Ts: float | None = None

    def __post_init__(self) -> None:
        fn = self.function
        if not isinstance(fn, ca.Function):
            raise InputTypeError("an estimator's function must be a casadi.Function")
        if (tuple(fn.name_in()) != ESTIMATE_INPUTS
                or tuple(fn.name_out()) != ESTIMATE_OUTPUTS):
            raise InputError(f"an estimator's function must map {ESTIMATE_INPUTS} to "
                             f"{ESTIMATE_OUTPUTS}, got {tuple(fn.name_in())} -> "
                             f"{tuple(fn.name_out())}")
        object.__setattr__(self, "s0", tuple(float(v) for v in self.s0))
        object.__setattr__(self, "output_names", tuple(self.output_names))
        object.__setattr__(self, "state_names", tuple(self.state_names))
        ns, ny = fn.numel_in(1), fn.numel_in(2)
        if fn.numel_out(0) != ns or len(self.s0) != ns or len(self.state_names) != ns:
            raise InputError(f"an estimator's state has {ns} entries: s_next, s0 and the "
                             "state names must have as many")
        if len(self.output_names) != ny:
            raise InputError(f"an estimator measures {ny} output(s): give as many names")
        if not np.isfinite(self.s0).all():
            raise InputError("an estimator's initial state must be finite")

    @property
    def ns(self) -> int:
        """Entries of the estimator's state ``s``."""
        return self.function.numel_in(1)

    @property
    def ny(self) -> int:
        """Measured outputs: entries of ``y``."""
        return self.function.numel_in(2)

    def check_for(self, law, Ts: float | None = None) -> None:
        """The sizes of ``x_hat``, ``xi`` and ``p`` are those of ``law``'s step, and the
        estimator is discretised at the sample period ``Ts``."""
        fn = self.function
        if Ts is not None and self.Ts is not None and Ts != self.Ts:
            raise InputError(f"the estimator is discretised at the sample time {self.Ts:g} s, "
                             f"the controller runs at {Ts:g} s: build it at the controller's")
        want = {"x_hat": (fn.numel_out(1), law.system.n), "xi": (fn.numel_in(4), law.n_states),
                "p": (fn.numel_in(5), law.params.size)}
        for nm, (got, n) in want.items():
            if got != n:
                raise InputError(f"the estimator's {nm} has {got} entries, the law's {n}: "
                                 "the estimator was built for another controller")


def _law_estimates(law, theta_d_default) -> ca.Function:
    """``(xi, p) -> (θ̂, θ̂_d)``: the law's projected estimates at its state ``xi``.

    From the law's signals ``theta_hat`` and ``theta_d_hat``; a law without one gives the
    middle of the parameter box (``θ̂``) or ``theta_d_default`` (``θ̂_d``), as constants.
    """
    sysm, n = law.system, law.system.n
    t, x = ca.SX.sym("t"), ca.SX.sym("x", n)
    xi, p, r = ca.SX.sym("xi", law.n_states), ca.SX.sym("p", law.params.size), \
        ca.SX.sym("r", n + 1)
    sig = law.function.expand()(t, x, xi, r, p)[2]

    def block(name, default):
        if name in law.signals:
            return ca.vertcat(*[sig[i] for i in law.signals[name].indices])
        return ca.SX(ca.DM(np.asarray(default, dtype=float)))

    mid = (np.asarray(sysm.theta_min) + np.asarray(sysm.theta_max)) / 2
    th, thd = block("theta_hat", mid), block("theta_d_hat", theta_d_default)
    if ca.depends_on(ca.vertcat(th, thd), ca.vertcat(t, x, r)):  # pragma: no cover
        raise InputError(f"the {law.name} law's estimates depend on the state or the time; "
                         "an estimator cannot be exported with it")
    return ca.Function("law_estimates", [xi, p], [th, thd], ["xi", "p"],
                       ["theta_hat", "theta_d_hat"])


def deploy_estimator(estimator, law, *, saturation: float | None = None, x0=None,
                     P0=None) -> DeployedEstimator:
    """An estimator of :func:`rabc.estimation.build_estimator`, in the deployed form.

    The deployed state packs what the estimator's step needs from the last sample::

        s = [x̂ (na); vec P (na², column-major); θ̂_prev (p); θ̂_d,prev (4); started]

    (``na`` = ``n``, or ``n + 1`` for an EKF with the lumped input state; the law reads
    ``x̂[:n]``.)

    At the first sample (``started = 0``) the estimate is the estimator's ``update`` of
    ``(x0, P0)`` with ``y``; at the next ones its ``step`` from the last sample (at
    ``t − Ts``) with the command ``u`` sent then and the law's estimates at the last sample's
    ``xi``, as the sampled-data simulation runs it.

    Parameters
    ----------
    estimator : rabc.estimation.Estimator
    law : ControllerLaw
        The law the estimate feeds (its estimates ``θ̂``, ``θ̂_d`` drive the estimator's model).
    saturation : float, optional
        The actuator's limit ``|v| ≤ v_max``: the estimator's model then receives the command
        clipped to it, as the plant does.
    x0, P0 : array_like, optional
        The estimate and covariance before the first sample (default: the estimator's).

    Examples
    --------
    >>> from rabc.estimation import Measurement, build_estimator
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> ekf = build_estimator(law.system, Measurement(("x1",), 1e-4), 1e-3)
    >>> dep = deploy_estimator(ekf, law)
    >>> dep.ns, dep.ny, dep.state_names[:4]  # x̂ = [x1, x2, d̂]: from x1, the lumped input
    (18, 1, ('x_hat[0]', 'x_hat[1]', 'x_hat[2]', 'P[0,0]'))
    """
    n, pz = law.system.n, law.system.p
    if estimator.n != n or estimator.p != pz:
        raise InputError(f"the estimator is for a plant of order {estimator.n} with "
                         f"{estimator.p} parameter(s), the law's has {n} and {pz}")
    from ..estimation import nominal_theta_d  # the estimator's own default dead-zone
    est = _law_estimates(law, nominal_theta_d(law.system))
    m, na = estimator.m, estimator.na
    ns = na + na * na + pz + 4 + 1
    t, s, y, u = ca.SX.sym("t"), ca.SX.sym("s", ns), ca.SX.sym("y", m), ca.SX.sym("u")
    xi, p, Ts = ca.SX.sym("xi", law.n_states), ca.SX.sym("p", law.params.size), ca.SX.sym("Ts")
    xh, Pv = s[:na], s[na:na + na * na]
    th_prev, thd_prev = s[na + na * na:na + na * na + pz], s[ns - 5:ns - 1]
    started = s[ns - 1]
    u_app = u
    if saturation is not None:  # the command the plant received
        v_max = V.positive("saturation", saturation)
        u_app = ca.fmin(ca.fmax(u, -v_max), v_max)
    x_step, P_step = estimator.step(xh, Pv, y, t - Ts, u_app, th_prev, thd_prev)[:2]
    x_first, P_first = estimator.update(xh, Pv, y)[:2]
    x_new = ca.if_else(started, x_step, x_first)
    P_new = ca.if_else(started, P_step, P_first)
    th, thd = est(xi, p)
    s_next = ca.vertcat(x_new, P_new, th, thd, ca.SX(1.0))
    fn = ca.Function("estimate", [t, s, y, u, xi, p, Ts], [s_next, x_new[:n]],
                     list(ESTIMATE_INPUTS), list(ESTIMATE_OUTPUTS))
    x0 = np.asarray(estimator.x0 if x0 is None else x0, dtype=float).ravel()
    P0 = np.asarray(estimator.P0 if P0 is None else P0, dtype=float).reshape(na, na)
    mid = (np.asarray(law.system.theta_min) + np.asarray(law.system.theta_max)) / 2
    s0 = np.concatenate([x0, P0.ravel(order="F"), mid, nominal_theta_d(law.system), [0.0]])
    names = ([f"x_hat[{i}]" for i in range(na)]
             + [f"P[{i},{j}]" for j in range(na) for i in range(na)]
             + [f"theta_hat_prev[{j}]" for j in range(pz)]
             + [f"theta_d_hat_prev[{j}]" for j in range(4)] + ["started"])
    outputs = tuple(estimator.measurement.outputs)
    return DeployedEstimator(fn, tuple(s0), outputs, tuple(names), estimator.kind,
                             float(estimator.Ts))
