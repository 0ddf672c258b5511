"""The controller law discretised over one sample: the step every digital run shares.

On a rig the controller is called once per sample with the measured state. It returns the
command ``v`` and advances its own state (the raw adaptation states ``ϑ``, ``κ``, ``η``) over
one period ``Ts``, with the measurement held over that period. The step is one CasADi Function
built from the :class:`~rabc.design.law.ControllerLaw`::

    (v, ξ_next, signals) = step(t, x, ξ, p, Ts)            reference inside, as a function of t
    (v, ξ_next, signals) = step(t, x, ξ, r, p, Ts)         reference derivatives as an input

``ξ_next`` comes from ``ξ̇ = f(t, x, ξ, r(t), p)`` (the law's ``xi_dot``) by one explicit
Euler or classical Runge–Kutta step, followed by the guards: each raw estimate of a state block
with a projection box is clipped to its projection set ``[min − width, max + width]`` (the
bounds are read from the law's parameters, so they follow any override). The sampled-data
simulation, the stepping controller and the C export all use this Function.

What a digital run, the stepping controller, the C export and the FMU need to know about the
sampling is one :class:`Discretisation` (``Ts``, ``method``, ``guard``), with its defaults here.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from ..model.reference import Reference
from .law import ControllerLaw

__all__ = ["METHODS", "Discretisation", "check_method", "guard_bounds", "step_function"]

#: Discretisations of the adaptation laws over one sample.
METHODS = ("euler", "rk4")


def check_method(method: str) -> str:
    """``method`` if it is one of :data:`METHODS`."""
    if method not in METHODS:
        raise ParameterError("method", f"method must be one of {', '.join(METHODS)}, got "
                                       f"{method!r}")
    return method


@dataclass(frozen=True)
class Discretisation:
    """How the controller runs digitally: the sample period, the step's method, the guards.

    One object shared by the sampled-data simulation (:class:`~rabc.SampledOptions`), the
    stepping controller (:class:`~rabc.ControllerRuntime`), the C export
    (:func:`~rabc.export_c`) and the FMU (:func:`~rabc.export_fmu`).

    Parameters
    ----------
    Ts : float
        Sample period in seconds, > 0.
    method : {"euler", "rk4"}
        Discretisation of the adaptation laws over one sample (see :func:`step_function`).
    guard : bool
        Clip the raw estimates to their projection sets after every step.

    Examples
    --------
    >>> Discretisation(Ts=2e-3, method="rk4")
    Discretisation(Ts=0.002, method='rk4', guard=True)
    >>> Discretisation(method="heun")
    Traceback (most recent call last):
    ...
    rabc.errors.ParameterError: method must be one of euler, rk4, got 'heun'
    """

    Ts: float = 1e-3
    method: str = "euler"
    guard: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "Ts", V.positive("Ts", self.Ts))
        object.__setattr__(self, "method", check_method(self.method))
        if not isinstance(self.guard, (bool, np.bool_)):
            raise InputTypeError(f"guard must be true or false, got {self.guard!r}")
        object.__setattr__(self, "guard", bool(self.guard))


def guard_bounds(law: ControllerLaw) -> list[tuple[int, str, str, str, int]]:
    """The controller states that have a projection set, and where its bounds are in ``p``.

    Returns one ``(state index, min name, max name, width name, entry)`` per guarded state,
    from the law's state blocks: the state is kept in
    ``[p[min][entry] − p[width][entry], p[max][entry] + p[width][entry]]``. States of a block
    without a box (e.g. ``η`` when the dead-zone model has none) are not guarded.

    Examples
    --------
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> [g[0] for g in guard_bounds(law)]     # ϑ, κ1, κ2; η has no box in Example 2
    [0, 1, 2]
    """
    return [(b.offset + j, *b.box, j) for b in law.states if b.box is not None
            for j in range(b.size)]


def step_function(law: ControllerLaw, method: str = "euler", reference: Reference | None = None,
                  *, guard: bool = True, signals: bool = True) -> ca.Function:
    """The controller step as one SX Function (see the module docstring for its signature).

    Parameters
    ----------
    law : ControllerLaw
    method : {"euler", "rk4"}
        Discretisation of ``ξ̇`` over one sample. Every input of the law is held at its
        sample value (``t``, ``x`` and ``r``): Euler takes one step of the law's ``xi_dot``,
        RK4 integrates the frozen-input adaptation dynamics ``ξ̇ = f(t_k, x_k, ξ, r_k)`` with
        four stages.
    reference : Reference, optional
        When given, ``r = [y_d, …, y_d^(n)]`` is computed from ``t`` inside the step. When
        ``None``, ``r`` is an input.
    guard : bool
        Clip the raw estimates to their projection sets after the step.
    signals : bool
        Also return the law's signals at ``(t, x, ξ)`` (leave out for C export).

    Returns
    -------
    casadi.Function
        Inputs ``t, x (n), xi, [r (n+1),] p, Ts``; outputs ``v, xi_next[, signals]``.
    """
    check_method(method)
    if not isinstance(law, ControllerLaw):
        raise InputTypeError("law must be a ControllerLaw (from a controller's synthesize())")
    if reference is not None and not isinstance(reference, Reference):
        raise InputTypeError("reference must be a Reference or None")
    n, nxi = law.system.n, law.n_states
    f = law.function.expand()
    t, Ts = ca.SX.sym("t"), ca.SX.sym("Ts")
    x, xi = ca.SX.sym("x", n), ca.SX.sym("xi", nxi)
    p = ca.SX.sym("p", law.params.size)
    if reference is None:
        r_in = r = ca.SX.sym("r", n + 1)
    else:
        r_in, r = None, ca.vertcat(*reference.expressions(n, t))

    def xi_dot(s):  # every input held at the sample: t, x and r; only ξ evolves
        return f(t, x, s, r, p)[1]

    v, k1, sig = f(t, x, xi, r, p)
    if method == "euler":
        xi_next = xi + Ts * k1
    else:  # classical RK4 of the frozen-input adaptation dynamics
        k2 = xi_dot(xi + Ts / 2 * k1)
        k3 = xi_dot(xi + Ts / 2 * k2)
        k4 = xi_dot(xi + Ts * k3)
        xi_next = xi + Ts / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    if guard:
        pr = law.params.split(p)
        parts = [xi_next[i] for i in range(nxi)]
        for i, lo, hi, w, j in guard_bounds(law):
            parts[i] = ca.fmin(ca.fmax(parts[i], pr[lo][j] - pr[w][j]), pr[hi][j] + pr[w][j])
        xi_next = ca.vertcat(*parts) if parts else xi_next
    ins = [t, x, xi] + ([r_in] if r_in is not None else []) + [p, Ts]
    names = ["t", "x", "xi"] + (["r"] if r_in is not None else []) + ["p", "Ts"]
    outs, onames = [v, xi_next], ["v", "xi_next"]
    if signals:
        outs.append(sig)
        onames.append("signals")
    return ca.Function(f"{law.name}_step", ins, outs, names, onames)
