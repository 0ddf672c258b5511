"""python-control adapter: the controller as a ``control.NonlinearIOSystem``.

python-control is an optional extra (``pip install "rabc[control]"``). The system wraps the
same CasADi Functions every rabc simulation uses, in one of two forms.

Continuous time (the default): its states are the controller's raw adaptation states, its
output the command ``v``::

    inputs   x1 … xn            (and yd, yd_d1 … yd_dn when no reference is given)
    states   vartheta[0], kappa[0], …, eta[…]       (the law's state names)
    output   v

Sampled (``discretisation=`` given): a discrete-time system with ``dt = Ts`` whose update is
the stepping controller's sample (:class:`~rabc.ControllerRuntime`). With an ``estimator``
its inputs are the measured outputs, and its state holds the estimator's as well::

    inputs   the measured outputs (x1 …), or x1 … xn without an estimator  (then yd … as above)
    states   the law's states; with an estimator also its state (x_hat[0], P[0,0], …) and
             v_prev, the command of the last sample, which the estimator's model receives
    output   v

Connect it to a plant built in python-control with ``control.interconnect``: the controller's
input ``x1`` to the plant's output ``x1``, and so on, and the plant's input to ``v`` (a sampled
controller with a discrete-time plant of the same ``dt``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..design.discrete import Discretisation, step_function
from ..design.law import ControllerLaw
from ..errors import InputError, InputTypeError
from ..model.reference import Reference
from ..model.values import ParamValues
from .observer import DeployedEstimator
from .runtime import check_discretisation, check_law_and_reference

if TYPE_CHECKING:  # an optional dependency (rabc[control]), imported when used
    import control

__all__ = ["to_nlsys"]


def _control():
    try:
        import control
    except ImportError:  # pragma: no cover - depends on the environment
        raise ImportError("to_nlsys() needs python-control: pip install 'rabc[control]' "
                          "(or pip install 'control>=0.10')") from None
    return control


def to_nlsys(law: ControllerLaw, reference: Reference | None = None, *,
             params: ParamValues | None = None, name: str | None = None,
             input_names: list[str] | None = None,
             discretisation: Discretisation | None = None,
             estimator: DeployedEstimator | None = None) -> control.NonlinearIOSystem:
    """The controller as a ``control.NonlinearIOSystem``: continuous time, or sampled.

    Parameters
    ----------
    law : ControllerLaw
    reference : Reference, optional
        When given, ``y_d`` and its derivatives are computed from ``t`` inside the system and
        the inputs are the states (or the measured outputs) only. Otherwise the inputs also
        hold ``yd, yd_d1, …, yd_dn``.
    params : mapping, optional
        Overrides of the controller's parameters. Parameters passed at simulation time
        (``input_output_response(..., params=...)``) override these by the same names;
        names the controller does not have (e.g. the plant's) are ignored.
    name : str, optional
        The system's name (default: the controller's name).
    input_names : list of str, optional
        Names of the state inputs (default ``x1 … xn``), or with an estimator of the measured
        outputs (default: the estimator's output names), to match a plant's output names.
    discretisation : Discretisation, optional
        Make it the sampled controller: a discrete-time system with ``dt = Ts`` whose update
        is one sample of the stepping controller (:class:`~rabc.ControllerRuntime` with the
        same discretisation); time is the sample time ``t_k``.
    estimator : DeployedEstimator, optional
        Run inside the sampled controller (needs ``discretisation``, at the estimator's
        ``Ts``): the inputs are the measured outputs ``y``, each sample advances the estimator
        with them and with the command of the last sample, and the law runs on the estimate
        (see :mod:`rabc.deploy.observer`).

    Returns
    -------
    control.NonlinearIOSystem
        Its attribute ``xi0`` holds the initial state for ``X0`` of a simulation (the law's
        initial estimates; sampled with an estimator, then the estimator's ``s0`` and 0).

    Examples
    --------
    >>> import numpy as np
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> ctrl = to_nlsys(law, example2.reference())
    >>> ctrl.ninputs, ctrl.noutputs, ctrl.nstates
    (2, 1, 5)
    >>> float(ctrl.output(0.0, law.xi0, [0.0, 0.0])[0])
    0.0

    The sampled controller with an EKF on ``x1`` only, at 1 ms:

    >>> from rabc import Discretisation
    >>> from rabc.deploy.observer import deploy_estimator
    >>> from rabc.estimation import Measurement, build_estimator
    >>> ekf = deploy_estimator(build_estimator(law.system, Measurement(("x1",), 1e-4), 1e-3),
    ...                        law)
    >>> dctrl = to_nlsys(law, example2.reference(), discretisation=Discretisation(1e-3),
    ...                  estimator=ekf)
    >>> dctrl.dt, dctrl.input_labels, dctrl.nstates      # 5 law states, 18 EKF, v_prev
    (0.001, ['x1'], 24)
    """
    control = _control()
    check_law_and_reference(law, reference)
    n, nxi = law.system.n, law.n_states
    if estimator is not None:
        if not isinstance(estimator, DeployedEstimator):
            raise InputTypeError("estimator must be a DeployedEstimator (from "
                                 "deploy_estimator()) or None")
        if discretisation is None:
            raise InputError("an estimator runs at a sample time: give discretisation="
                             f"Discretisation(Ts={estimator.Ts:g}) with it")
    d = None if discretisation is None else check_discretisation(discretisation)
    if estimator is not None:
        estimator.check_for(law, d.Ts)
    ny = estimator.ny if estimator is not None else n  # the measured entries of the inputs
    nu = ny + (0 if reference is not None else n + 1)
    t = ca.SX.sym("t")
    u = ca.SX.sym("u", nu)
    p = ca.SX.sym("p", law.params.size)
    y, r = u[:ny], ([] if reference is not None else [u[ny:]])
    if d is None:  # continuous time: (t, ξ, u, p) -> (ξ̇, v)
        z = ca.SX.sym("xi", nxi)
        rr = ca.vertcat(*reference.expressions(n, t)) if reference is not None else u[n:]
        v, z_next, _ = law.function.expand()(t, y, z, rr, p)
        z0, states = law.xi0.copy(), list(law.state_names)
    else:  # one sample: (t_k, z_k, u_k, p) -> (z_{k+1}, v_k), as ControllerRuntime.step
        step = step_function(law, d.method, reference, guard=d.guard, signals=False)
        Ts = ca.SX(d.Ts)
        if estimator is None:
            z = ca.SX.sym("xi", nxi)
            v, z_next = step(t, y, z, *r, p, Ts)
            z0, states = law.xi0.copy(), list(law.state_names)
        else:  # z = [ξ; s; v_prev]: the estimator first, then the law on x̂
            ns = estimator.ns
            z = ca.SX.sym("z", nxi + ns + 1)
            xi, s, v_prev = z[:nxi], z[nxi:nxi + ns], z[nxi + ns]
            s_next, x_hat = estimator.function(t, s, y, v_prev, xi, p, Ts)
            v, xi_next = step(t, x_hat, xi, *r, p, Ts)
            z_next = ca.vertcat(xi_next, s_next, v)
            z0 = np.concatenate([law.xi0, estimator.s0, [0.0]])
            states = list(law.state_names) + list(estimator.state_names) + ["v_prev"]
    g = ca.Function(f"{law.name}_nlsys", [t, z, u, p], [z_next, v])
    updfcn, outfcn = _callbacks(g, law, params)

    default = (list(estimator.output_names) if estimator is not None
               else [f"x{i + 1}" for i in range(n)])
    xnames = list(input_names) if input_names is not None else default
    if len(xnames) != ny:
        what = "measured outputs" if estimator is not None else "entries"
        raise InputError(f"input_names must have {'' if estimator else 'n = '}{ny} "
                         f"{what}, got {len(xnames)}")
    inputs = xnames + ([] if reference is not None
                       else ["yd"] + [f"yd_d{k}" for k in range(1, n + 1)])
    sys_ = control.nlsys(updfcn, outfcn, inputs=inputs, outputs=["v"], states=states,
                         name=name or law.name, dt=0 if d is None else d.Ts)
    sys_.xi0 = z0  # the initial state, for X0 of a simulation
    sys_.casadi_function = g
    return sys_


def _callbacks(g: ca.Function, law: ControllerLaw, params: ParamValues | None):
    """``updfcn`` and ``outfcn`` of python-control evaluating ``g(t, z, u, p) -> (ż or
    z_next, v)`` through one CasADi buffer (written in place), with the parameters merged."""
    base = law.params.pack(params)
    tb, zb, ub, pb = (np.zeros(1), np.zeros(g.numel_in(1)), np.zeros(g.numel_in(2)),
                      base.copy())
    zdb, vb = np.zeros(g.numel_out(0)), np.zeros(1)
    buf, ev = g.buffer()
    for k, a in enumerate((tb, zb, ub, pb)):
        buf.set_arg(k, memoryview(a))
    for k, a in enumerate((zdb, vb)):
        buf.set_res(k, memoryview(a))
    known = set(law.params.names)
    last = {"params": None, "buffer": buf}  # the buffer must live as long as the system

    def load(tt, x, uu, prm) -> None:
        if prm is not last["params"]:  # python-control passes one dict per simulation
            own = {k: val for k, val in (prm or {}).items() if k in known}
            merged = dict(params or {})
            merged.update(own)
            pb[:] = law.params.pack(merged)
            last["params"] = prm
        tb[0] = tt
        zb[:] = x
        ub[:] = uu
        ev()

    def updfcn(tt, x, uu, prm):
        load(tt, x, uu, prm)
        return zdb.copy()

    def outfcn(tt, x, uu, prm):
        load(tt, x, uu, prm)
        return vb.copy()

    return updfcn, outfcn
