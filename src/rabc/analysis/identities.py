"""The identities of a design's proof before any bounding, checked along a run.

The Lyapunov inequality of a design (:mod:`rabc.analysis.certificate`) is the end of a proof
that first states ``V̇`` exactly: the errors' part ``Σ c_i e_i ė_i``, each adaptation term
``x̃_m ẋ_m / r_m`` and, for a command-filtered design, the filters' and compensating signals'
energies. :func:`identities` builds each as ``(AD through the loop that ran − the proof's
expression, scale of its terms)``; the proof's side comes from the design's
:class:`~rabc.design.contract.CertificateSpec` and the true plant, never from the law's code.
A part that does not vanish, within rounding, says that the law does not implement the
design (``docs/certificate.md``, "Does the law implement the design?").

Examples
--------
>>> from rabc.study import example2
>>> identity_names(example2.loop("rabc"))[:2]
["the errors' part of V̇ (Σ c_i z_i dz_i/dt)", 'the θ̂ law [0] (vartheta[0])']
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from ..model.projection import project
from ..simulation.closedloop import ClosedLoop

__all__ = ["adapted", "identities", "identity_names", "judge"]


def adapted(law) -> list:
    """``(state block, what it estimates)`` of the adaptation states, in state order."""
    return [(law.states[name], kind) for name, kind in law.certificate.truths]


def judge(names: list[str], residual: np.ndarray, tol: np.ndarray,
          time: np.ndarray) -> list[str]:
    """Where each identity fails (``|residual| > tol``), in words: the part, the worst mismatch
    and its time, the first time and how often (empty when all hold)."""
    out = []
    with np.errstate(invalid="ignore"):
        bad = ~(np.abs(residual) <= tol)
    for r in np.flatnonzero(bad.any(axis=1)):
        cols = np.flatnonzero(bad[r])
        jw = cols[np.argmax(np.abs(residual[r, cols]) / np.maximum(tol[r, cols], 1e-300))]
        out.append(f"{names[r]} differs from the proof's by {residual[r, jw]:.3g} (tolerance "
                   f"{tol[r, jw]:.3g}) at t = {time[jw]:.4g} s; first at t = "
                   f"{time[cols[0]]:.4g} s, at {cols.size} of {time.size} points")
    return out


def identity_names(loop: ClosedLoop) -> list[str]:
    """What each identity of :func:`_identities` checks, in words, in their order."""
    law, n = loop.law, loop.plant.system.n
    spec = law.certificate
    names = [f"the errors' part of V̇ (Σ c_i {spec.error}_i d{spec.error}_i/dt)"]
    if not spec.cross:
        names += [f"the error dynamics of step {i + 1} ({spec.error}{i + 1})" for i in range(n)]
    labels = {"theta": "the θ̂ law", "bound": "the Θ̂ law of step", "deadzone": "the η̂ law"}
    for b, kind in adapted(law):
        for j in range(b.size):
            names.append(f"{labels[kind]} {j + 1}" if kind == "bound"
                         else f"{labels[kind]} [{j}] ({b.names[j]})")
    for b, _ in adapted(law):
        if b.box is not None:
            names += [f"the projection of {b.estimate}[{j}] ({b.names[j]})" for j in range(b.size)]
    f = spec.filters
    if f is not None:
        for i in range(n - 1):
            names.append(f"the command filter of step {i + 1} (x{i + 2}c)")
        for i in range(len(law.states[f.compensation].names)):
            names.append(f"the compensating signal ξ_{i + 1}")
    return names


def identities(loop: ClosedLoop, Theta, eta, err_dot, terms: list, err_scale) -> list[tuple]:
    """The identities of the proof before any bounding, each as ``(AD − proof, scale)``.

    The left-hand sides are derivatives along the loop that ran (``err_dot`` is
    ``Σ c_i e_i ė_i`` by forward AD, ``err_scale`` the magnitudes of its terms step by step,
    ``terms`` the adaptation terms ``x̃_m ẋ_m / r_m`` of ``V̇``); the right-hand sides are the
    proof's expressions, built from the design's description (its errors, gains, robust term,
    regressors, laws) and the true plant, never from the law's code:

    - errors: ``Σ c_i e_i ė_i = −Σ k_i c_i e_i² [+ Σ c_i g_i e_i e_{i+1}] + Σ c_i e_i (Δ_i +
      α_si) − θ̃ᵀτ − c_n g_n e_n η̃ᵀ Aᵀω̂``, ``τ = Σ c_i e_i w_i``, ``w_i = φ_i − Σ_j
      ∂α_{i−1}/∂x_j φ_j``, ``α_si = −k_si e_i Θ̂_i²/(k_si e_i tanh(e_i/δ_i) Θ̂_i + δ_i)``;
    - with cancelled cross terms, also each step's part: ``c_i e_i ė_i = c_i e_i (−k_i e_i
      − (c_{i−1}/c_i) g_{i−1} e_{i−1} + g_i e_{i+1} + Δ_i + α_si − θ̃ᵀw_i)`` (at step n,
      ``− g_n η̃ᵀAᵀω̂`` in place of ``g_n e_{n+1}``), so that a mismatch names its step;
    - each estimate: ``x̃_m ẋ_m / r_m = x̃_m (s_m L_m − b_m − ℓ_m (x̂_m − x̂⁰_m)) / r_m`` with
      the design's law ``L``: ``Γ τ``, ``γ_i c_i |e_i|`` (``e_i tanh(e_i/δ_i)`` on the smooth
      steps), ``c_n M Aᵀω̂ g_n e_n`` (``s = 1, b = ℓ = 0`` without modification);
    - each projected estimate: ``x̂_m = π_m(raw state)`` with its box (§4);
    - each command filter, on ``W_i = (ω_i² ẽ_i² + ẋ_{i+1,c}²)/2``, ``ẽ_i = x_{i+1,c} − α_i⁰``:
      ``Ẇ_i = −2ζ_i ω_i ẋ_{i+1,c}² − ω_i² ẽ_i α̇_i⁰``;
    - each compensating signal, on ``ξ_i²/2``: ``ξ_i ξ̇_i = ξ_i (−k_i ξ_i + g_i ξ_{i+1} +
      g_i ẽ_i)`` (``ẽ_n = û − u_d``).
    """
    sym, law, sysk = loop.symbols, loop.law, loop.plant.system
    spec = law.certificate
    n, q = sysk.n, sysk.deadzone.q
    t, s, ode = sym.t, sym.s, sym.ode
    ts, tdot = ca.vertcat(t, s), ca.vertcat(1, ode)
    c, k, k_s = sym.param(spec.weight), sym.param(spec.gain), sym.param(spec.robust_gain)
    e, delta = sym.signal(spec.error), sym.signal(spec.delta)
    Theta_hat = sym.signal(spec.bound_estimate)
    x = [s[i] for i in range(n)]
    g = [ca.SX(gi) for gi in sysk.couplings(x, t)]
    phi = sysk.regressors(x, t)
    th = sym.param("theta")
    p = len(th)
    mix = sym.signal(spec.mixing) if spec.mixing is not None else None

    def mixed(rows: list, i: int, row0: int):  # rows_i − Σ_{j<i} ∂α_{i−1}/∂x_j rows_j
        return rows[i] - (sum((mix[row0 + j] * rows[j] for j in range(i)), ca.SX(0))
                          if mix is not None else 0)

    d = sym.signal("d")
    eta_hat, omega = sym.signal(spec.deadzone_estimate), sym.signal(spec.deadzone_regressor)
    eta_err = sum(((eta_hat[j] - eta[j]) * omega[j] for j in range(q)), ca.SX(0))
    d_omega = sym.signal("u")[0] - sym.signal(spec.actuator)[0] + eta_err
    w, Delta, row0 = [], [], 0
    for i in range(n):
        w.append([ca.SX(0) + mixed([ca.SX(phi[j][m]) for j in range(n)], i, row0)
                  for m in range(p)])
        Delta.append(mixed(d, i, row0))
        row0 += i
    Delta[n - 1] = Delta[n - 1] + g[n - 1] * d_omega
    tau = [sum((c[i] * e[i] * w[i][m] for i in range(n)), ca.SX(0)) for m in range(p)]
    robust = [-k_s[i] * e[i] * Theta_hat[i] ** 2
              / (k_s[i] * e[i] * ca.tanh(e[i] / delta[i]) * Theta_hat[i] + delta[i])
              for i in range(n)]
    th_hat = None
    for b, kind in adapted(law):
        if kind == "theta":
            th_hat = sym.signal(b.estimate)
    err_terms = [-k[i] * c[i] * e[i] ** 2 for i in range(n)]
    if spec.cross:
        err_terms += [c[i] * g[i] * e[i] * e[i + 1] for i in range(n - 1)]
    err_terms += [c[i] * e[i] * (Delta[i] + robust[i]) for i in range(n)]
    err_terms += [-(th_hat[m] - th[m]) * tau[m] for m in range(p)]
    err_terms.append(-c[n - 1] * g[n - 1] * e[n - 1] * eta_err)
    out = [(err_dot - sum(err_terms, ca.SX(0)),
            sum(err_scale, ca.SX(0)) + sum((ca.fabs(tm) for tm in err_terms), ca.SX(0)))]
    if not spec.cross:  # cancelled cross terms: the proof states each step's error dynamics
        ts, tdot = ca.vertcat(t, s), ca.vertcat(1, ode)
        for i in range(n):
            step = [-k[i] * c[i] * e[i] ** 2, c[i] * e[i] * (Delta[i] + robust[i]),
                    -c[i] * e[i] * sum(((th_hat[m] - th[m]) * w[i][m] for m in range(p)),
                                       ca.SX(0))]
            if i:
                step.append(-c[i - 1] * g[i - 1] * e[i - 1] * e[i])
            step.append(c[i] * g[i] * e[i] * e[i + 1] if i + 1 < n
                        else -c[i] * g[i] * e[i] * eta_err)
            lhs = ca.jtimes(c[i] * e[i] ** 2 / 2, ts, tdot)
            out.append((lhs - sum(step, ca.SX(0)),
                        err_scale[i] + sum((ca.fabs(tm) for tm in step), ca.SX(0))))

    # the estimates: the design's unmodified laws L, the modification's s, b, ℓ
    laws = {"theta": [sym.param(b.rate)[m] * tau[m] for b, kd in adapted(law) if kd == "theta"
                      for m in range(p)],
            "bound": [sym.param(b.rate)[i] * c[i]
                      * (e[i] * ca.tanh(e[i] / delta[i]) if i < spec.smooth_steps
                         else ca.fabs(e[i]))
                      for b, kd in adapted(law) if kd == "bound" for i in range(n)],
            "deadzone": [c[n - 1] * sym.param(b.rate)[j] * omega[j] * g[n - 1] * e[n - 1]
                         for b, kd in adapted(law) if kd == "deadzone" for j in range(q)]}
    truth = {"theta": th, "bound": [Theta[i] for i in range(n)],
             "deadzone": [eta[j] for j in range(q)]}
    mod = spec.modification
    if mod is not None:
        _, gain, bias = (sym.signal(nm) for nm in mod)
        ell, nominal = sym.param("leakage"), sym.param("adapt_nominal")
    m = 0
    for b, kind in adapted(law):
        est, rate = sym.signal(b.estimate), sym.param(b.rate)
        for j in range(b.size):
            err = est[j] - truth[kind][j]
            rhs = laws[kind][j]
            if mod is not None:
                rhs = gain[m] * rhs - bias[m] - ell[m] * (est[j] - nominal[m])
            proof = err * rhs / rate[j]
            out.append((terms[m] - proof, ca.fabs(terms[m]) + ca.fabs(proof)))
            m += 1

    # each projected estimate is the projection π of its raw state into its box (§4), which
    # the projection integrals of V assume
    for b, _ in adapted(law):
        if b.box is None:
            continue
        est, (lo, hi, wd) = sym.signal(b.estimate), (sym.param(nm) for nm in b.box)
        for j, idx in enumerate(sym.state(b.name)):
            proj = project(s[idx], lo[j], hi[j], wd[j], spec.projection_order)
            out.append((est[j] - proj, ca.fabs(est[j]) + ca.fabs(proj) + ca.fabs(lo[j])
                        + ca.fabs(hi[j]) + wd[j]))  # the magnitudes π is computed from

    f = spec.filters
    if f is not None:
        om, ze, kf = sym.param(f.frequency), sym.param(f.damping), sym.param(f.gain)
        xc, xcd = sym.state(f.output), sym.state(f.rate)
        cmd = sym.signal(f.command)
        filt_err = [s[xc[i]] - cmd[i] for i in range(n - 1)]
        for i in range(n - 1):
            W = (om[i] ** 2 * filt_err[i] ** 2 + s[xcd[i]] ** 2) / 2
            W_dot = ca.jtimes(W, ts, tdot)
            cmd_dot = ca.jtimes(cmd[i], ts, tdot)
            cmd_mag = ca.mtimes(ca.fabs(ca.jacobian(cmd[i], ts)), ca.fabs(tdot))
            proof = [-2 * ze[i] * om[i] * s[xcd[i]] ** 2, -om[i] ** 2 * filt_err[i] * cmd_dot]
            mag = (om[i] ** 2 * ca.fabs(filt_err[i]) * (ca.fabs(ode[xc[i]]) + 2 * cmd_mag)
                   + ca.fabs(s[xcd[i]] * ode[xcd[i]]))
            out.append((W_dot - sum(proof, ca.SX(0)),
                        mag + sum((ca.fabs(tm) for tm in proof), ca.SX(0))))
        xi = sym.state(f.compensation)
        drive = list(filt_err)
        if f.last is not None:
            drive.append(sym.signal(f.last[0])[0] - sym.signal(f.last[1])[0])
        for i in range(len(xi)):
            nxt = s[xi[i + 1]] if i + 1 < len(xi) else ca.SX(0)
            proof = [-kf[i] * s[xi[i]] ** 2, g[i] * s[xi[i]] * nxt, g[i] * s[xi[i]] * drive[i]]
            lhs = s[xi[i]] * ode[xi[i]]
            out.append((lhs - sum(proof, ca.SX(0)),
                        ca.fabs(lhs) + sum((ca.fabs(tm) for tm in proof), ca.SX(0))))
    return out
