"""python-control adapter: the controller as a ``control.NonlinearIOSystem``.

python-control is an optional extra (``pip install "rabc[control]"``). The system wraps the
same CasADi Function every rabc simulation uses; its states are the controller's raw adaptation
states, its output the command ``v``::

    inputs   x1 … xn            (and yd, yd_d1 … yd_dn when no reference is given)
    states   vartheta[0], kappa[0], …, eta[…]       (the law's state names)
    output   v

Connect it to a plant built in python-control with ``control.interconnect``: the controller's
input ``x1`` to the plant's output ``x1``, and so on, and the plant's input to ``v``.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..design.law import ControllerLaw
from ..errors import InputError
from ..model.reference import Reference
from ..model.values import ParamValues
from .runtime import check_law_and_reference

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
             input_names: list[str] | None = None) -> control.NonlinearIOSystem:
    """The continuous-time controller as a ``control.NonlinearIOSystem``.

    Parameters
    ----------
    law : ControllerLaw
    reference : Reference, optional
        When given, ``y_d`` and its derivatives are computed from ``t`` inside the system and
        the inputs are the states only. Otherwise the inputs also hold
        ``yd, yd_d1, …, yd_dn``.
    params : mapping, optional
        Overrides of the controller's parameters. Parameters passed at simulation time
        (``input_output_response(..., params=...)``) override these by the same names;
        names the controller does not have (e.g. the plant's) are ignored.
    name : str, optional
        The system's name (default: the controller's name).
    input_names : list of str, optional
        Names of the state inputs (default ``x1 … xn``), to match a plant's output names.

    Returns
    -------
    control.NonlinearIOSystem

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
    """
    control = _control()
    check_law_and_reference(law, reference)
    n, nxi = law.system.n, law.n_states
    f = law.function.expand()
    t = ca.SX.sym("t")
    xi = ca.SX.sym("xi", nxi)
    nu = n if reference is not None else 2 * n + 1
    u = ca.SX.sym("u", nu)
    p = ca.SX.sym("p", law.params.size)
    r = ca.vertcat(*reference.expressions(n, t)) if reference is not None else u[n:]
    v, xi_dot, _ = f(t, u[:n], xi, r, p)
    g = ca.Function(f"{law.name}_nlsys", [t, xi, u, p], [xi_dot, v])

    base = law.params.pack(params)
    tb, xib, ub, pb = np.zeros(1), np.zeros(nxi), np.zeros(nu), base.copy()
    xdb, vb = np.zeros(nxi), np.zeros(1)
    buf, ev = g.buffer()
    for k, a in enumerate((tb, xib, ub, pb)):
        buf.set_arg(k, memoryview(a))
    for k, a in enumerate((xdb, vb)):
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
        xib[:] = x
        ub[:] = uu
        ev()

    def updfcn(tt, x, uu, prm):
        load(tt, x, uu, prm)
        return xdb.copy()

    def outfcn(tt, x, uu, prm):
        load(tt, x, uu, prm)
        return vb.copy()

    xnames = list(input_names) if input_names is not None else [f"x{i + 1}" for i in range(n)]
    if len(xnames) != n:
        raise InputError(f"input_names must have n = {n} entries, got {len(xnames)}")
    inputs = xnames + ([] if reference is not None
                       else ["yd"] + [f"yd_d{k}" for k in range(1, n + 1)])
    sys_ = control.nlsys(updfcn, outfcn, inputs=inputs, outputs=["v"],
                         states=list(law.state_names), name=name or law.name)
    sys_.xi0 = law.xi0.copy()  # the initial estimates, for X0 of a simulation
    sys_.casadi_function = g
    return sys_
