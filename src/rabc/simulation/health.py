"""What a run's health metrics read beside its signals, taken from the loop after the run.

The estimates' gates (the dead-band factors ``adapt_gain``) and projection boxes come from the
law's structured description (:class:`~rabc.design.law.Block`: ``estimate``, ``rate``, ``box``)
and the run's parameter values; the unknown parameters' terms from the plant at the sample
instants: ``θ_m φ_im(x)`` and ``ẋ_i`` (the plant's own ODE, with its true values), and
``η_j ω_j(v)`` and the plant input ``u``. The metrics themselves are
:mod:`rabc.simulation.metrics`.
"""

from __future__ import annotations

import weakref
from collections.abc import Mapping

import casadi as ca
import numpy as np

from ..model.deadzone import DeadZone
from . import compiled as _compiled
from .buffers import GridFunction, block
from .metrics import EstimateTrace, ExcitationTrace, HealthInputs

__all__ = ["health_inputs", "per_estimate_names"]

#: per loop and compile setting: the terms' grid function and the (parameter, row) of each
_TERMS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _terms_function(loop, compiled: bool | None) -> tuple[GridFunction, list[tuple[int, int]]]:
    """``(t, [x; v], pp) -> [θ_m φ_im …; ẋ]`` on a grid (compiled where it can be), and the
    ``(m, i)`` of each term."""
    kept = _TERMS.setdefault(loop, {})
    key = compiled is not False
    if key in kept:
        return kept[key]
    plant, system = loop.plant, loop.plant.system
    n = system.n
    t, s = ca.SX.sym("t"), ca.SX.sym("s", n + 1)  # s = [x; v]
    x = [s[i] for i in range(n)]
    P = ca.SX.sym("pp", plant.params.size)
    theta = plant.params.split(P)["theta"]
    where, terms = [], []
    for i, row in enumerate(system.regressors(x, t)):
        for m, f in enumerate(row):
            if not ca.SX(f).is_zero():
                where.append((m, i))
                terms.append(theta[m] * f)
    xdot = plant.function()(t, s[:n], s[n], P)[0]
    F = ca.Function("parameter_terms", [t, s, P], [ca.vertcat(*terms, xdot)])
    # compiled where a compiler is found (without one, the loop's own notice says so)
    can = key and _compiled.enabled() and _compiled.compiler() is not None
    lib = _compiled.build([F, block(F)], label=f"health-{loop.law.name}") if can else None
    g = (GridFunction(lib.function(F.name()), lib.function(f"{F.name()}_block"))
         if lib is not None else GridFunction(F))
    kept[key] = (g, where)
    return kept[key]


def per_estimate_names(loop) -> tuple[str, ...]:
    """The names of the per-estimate metrics every run of ``loop`` has, in the order of
    ``metrics.csv`` (before any run: e.g. to check a name a user wrote).

    Examples
    --------
    >>> from rabc.study import example1
    >>> per_estimate_names(example1.loop("rabc"))[-2:]
    ('excitation[a]', 'excitation[eta[0]]')
    """
    law, system = loop.law, loop.plant.system
    est = [(law.signals[b.estimate].names[j], b.box is not None)
           for b in law.states if b.rate is not None and b.estimate is not None
           for j in range(b.size)]
    out = [f"adaptation_active_share[{nm}]" for nm, _ in est]
    out += [f"at_bound_share[{nm}]" for nm, boxed in est if boxed]
    if "theta_hat" in law.signals:
        out += [f"excitation[{nm}]" for nm in system.theta_names]
    if "omega_reg" in law.signals and "eta_hat" in law.signals:
        out += [f"excitation[eta[{j}]]" for j in range(law.signals["omega_reg"].size)]
    return tuple(out)


def health_inputs(loop, time: np.ndarray, signals: Mapping[str, np.ndarray],
                  P: np.ndarray, points: slice, compiled: bool | None = None
                  ) -> HealthInputs:
    """The :class:`~rabc.simulation.metrics.HealthInputs` of a run of ``loop``: its
    ``signals`` on ``time``, its flat parameter vector ``P`` (:meth:`ClosedLoop.pack`) and
    its sample ``points`` (a slice of ``time``); ``compiled`` as the run's (the plant's
    terms are evaluated in compiled code where a compiler is found, unless ``False``)."""
    law = loop.law
    values = loop.values(P)
    estimates = []
    gates = law.signals["adapt_gain"].names if "adapt_gain" in law.signals else None
    k = 0  # position among the adaptation states (the order of adapt_gain)
    for b in law.states:
        if b.rate is None:
            continue
        for j in range(b.size):
            if b.estimate is not None:
                box = (None if b.box is None
                       else (float(values[b.box[0]][j]), float(values[b.box[1]][j])))
                estimates.append(EstimateTrace(law.signals[b.estimate].names[j],
                                               gates[k] if gates is not None else None, box))
            k += 1
    return HealthInputs(tuple(estimates),
                        _excitation(loop, time, signals, P, values, points, compiled))


def _excitation(loop, time, signals, P, values, points, compiled) -> tuple[ExcitationTrace, ...]:
    law, system = loop.law, loop.plant.system
    out = []
    K = len(range(time.size)[points])
    if "theta_hat" in law.signals and K:
        F, where = _terms_function(loop, compiled)
        n = system.n
        S = np.empty((n + 1, K), order="F")
        for i, nm in enumerate((*loop.signals["x"].names, "v")):
            S[i] = signals[nm][points]
        Y = F(time[points], S, np.asarray(P[:loop.plant.params.size], dtype=float))
        T, D = Y[:len(where)], Y[len(where):len(where) + n]
        for m, name in enumerate(system.theta_names):
            rows = [r for r, (mm, _) in enumerate(where) if mm == m]
            out.append(ExcitationTrace(name, T[rows], D[[where[r][1] for r in rows]]))
    if "omega_reg" in law.signals and "eta_hat" in law.signals and K:
        dzm = system.deadzone
        theta_d = DeadZone(mr=values["mr"][0], ml=values["ml"][0], br=values["br"][0],
                           bl=values["bl"][0]).theta_d
        eta = np.linalg.lstsq(np.atleast_2d(dzm.A), theta_d - dzm.a, rcond=None)[0]
        u = np.asarray(signals["u"])[points][None, :]
        for j, nm in enumerate(law.signals["omega_reg"].names):
            term = eta[j] * np.asarray(signals[nm])[points][None, :]
            out.append(ExcitationTrace(f"eta[{j}]", term, u))
    return tuple(out)
