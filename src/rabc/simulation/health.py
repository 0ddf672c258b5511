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
from .metrics import EstimateTrace, ExcitationTrace, HealthInputs

__all__ = ["health_inputs"]

#: per loop: ``(t, x, v, pp) -> (terms θ_m φ_im, ẋ)`` and the (parameter, row) of each term
_TERMS: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _terms_function(loop) -> tuple[ca.Function, list[tuple[int, int]]]:
    got = _TERMS.get(loop)
    if got is not None:
        return got
    plant, system = loop.plant, loop.plant.system
    n = system.n
    t, x, v = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("v")
    P = ca.SX.sym("pp", plant.params.size)
    theta = plant.params.split(P)["theta"]
    phi = system.regressors([x[i] for i in range(n)], t)
    where, terms = [], []
    for i, row in enumerate(phi):
        for m, f in enumerate(row):
            if not ca.SX(f).is_zero():
                where.append((m, i))
                terms.append(theta[m] * f)
    xdot = plant.function()(t, x, v, P)[0]
    F = ca.Function("parameter_terms", [t, x, v, P],
                    [ca.vertcat(*terms) if terms else ca.SX(0, 1), xdot])
    got = _TERMS[loop] = (F, where)
    return got


def health_inputs(loop, time: np.ndarray, signals: Mapping[str, np.ndarray],
                  P: np.ndarray, points: np.ndarray) -> HealthInputs:
    """The :class:`~rabc.simulation.metrics.HealthInputs` of a run of ``loop``: its
    ``signals`` on ``time``, its flat parameter vector ``P`` (:meth:`ClosedLoop.pack`) and
    its sample ``points`` (indices of ``time``)."""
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
    return HealthInputs(tuple(estimates), _excitation(loop, time, signals, P, values, points))


def _excitation(loop, time, signals, P, values, points) -> tuple[ExcitationTrace, ...]:
    law, system = loop.law, loop.plant.system
    out = []
    if "theta_hat" in law.signals and points.size:
        F, where = _terms_function(loop)
        n, K = system.n, points.size
        X = np.vstack([np.asarray(signals[nm])[points] for nm in loop.signals["x"].names])
        pp = np.asarray(P[:loop.plant.params.size], dtype=float)
        T, D = F.map(K)(time[points], X, np.asarray(signals["v"])[points], pp)
        T, D = np.asarray(T).reshape(-1, K), np.asarray(D).reshape(n, K)
        for m, name in enumerate(system.theta_names):
            rows = [r for r, (mm, _) in enumerate(where) if mm == m]
            out.append(ExcitationTrace(name, T[rows], D[[where[r][1] for r in rows]]))
    if "omega_reg" in law.signals and "eta_hat" in law.signals and points.size:
        dzm = system.deadzone
        theta_d = DeadZone(mr=values["mr"][0], ml=values["ml"][0], br=values["br"][0],
                           bl=values["bl"][0]).theta_d
        eta = np.linalg.lstsq(np.atleast_2d(dzm.A), theta_d - dzm.a, rcond=None)[0]
        u = np.asarray(signals["u"])[points][None, :]
        for j, nm in enumerate(law.signals["omega_reg"].names):
            term = eta[j] * np.asarray(signals[nm])[points][None, :]
            out.append(ExcitationTrace(f"eta[{j}]", term, u))
    return tuple(out)
