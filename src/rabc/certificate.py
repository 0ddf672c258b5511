"""Theorem 1 as a runtime check: the Lyapunov function ``V_n`` and the bounds (57), (58).

In simulation every true value is known: ``θ``, the dead-zone ``θ_d = A η + a`` and the
disturbances. Along a finished run :func:`certify` computes

- the lumped uncertainty of each step, ``Δ_i = d_i - Σ_{j<i} ∂α_{i-1}/∂x_j d_j`` (15), with
  ``d_n`` replaced by ``d_n + d_ω`` and ``d_ω = u - u_d + θ̃_dᵀ ω̂`` (10); ``Θ_i`` is taken as
  its supremum along the run (or ``Θ_min,i`` if that is larger: any bound in the box will do);
- ``V_n`` of (54): ``Σ c_i z_i²/2 + V_θ + V_Θ + V_η``, with the projection integrals (22), (26)
  and, for the dead-zone, ``η̃ᵀ M⁻¹ η̃ / 2`` (or its projection integral when ``η̂`` is
  projected);
- ``V̇_n`` by the chain rule on the closed-loop right-hand side: ``∂V/∂t + ∂V/∂s · ṡ`` is built
  symbolically from the loop's CasADi graph (forward-mode AD for the quadratic part; the
  projection integrals have the exact gradient ``Γ⁻¹ θ̃`` (23), (27)). ``V`` is never
  differenced.

Then it checks the pointwise bound (57),
``V̇_n <= -Zᵀ Λ Z + Σ c_i δ_i/k_si + Σ_{j<=n-2} c_j |Θ̃_j| (|z_j| - z_j tanh(z_j/δ_j))``,
and the cumulative bound (58), ``V_n(t) <= V_n(0) + Σ (c_i/k_si) ∫_0^t δ_i + ∫_0^t (residual)``.

Tolerances
----------
At a grid point (57) is an *algebraic* inequality in the logged state: it holds at any state
for which ``|Δ_i| <= Θ_i``, and ``Θ_i`` is the supremum of ``|Δ_i|`` over those very points. The
integrator's error therefore does not enter (57); only rounding does. ``V̇`` is a sum of large
terms that cancel (``ẋ_i`` against ``α̇_{i-1}``, ``θ̃ᵀτ_n`` against ``θ̃ᵀΓ⁻¹ϑ̇``, the tuning
functions), so its rounding error scales with ``S(t)``, the sum of the magnitudes of those
terms. The check allows ``tol_57 = sqrt(eps_machine) · S(t)`` (about ``1.5e-8 S``), half the
digits of a double: far above the rounding error measured on the paper's examples and far
below any genuine violation (a missing term of the design changes ``V̇`` by a fraction of
``S`` of order one).

(58) compares ``V_n`` at the logged state with its value on the exact trajectory, so there the
integrator's error does enter: ``|V(s_k) - V(s(t_k))| <= |∂V/∂s| · |s_k - s(t_k)|``. CVODES
keeps each local error below ``rtol |s| + atol``; the global error is a modest multiple of
that. The check allows ``tol_58 = 100 · Σ_m |∂V/∂s_m| (rtol |s_m| + atol)``.

Examples
--------
>>> from rabc.paper import example1
>>> loop = example1.loop("rabc")
>>> cert = certify(loop, loop.simulate(2.0))
>>> cert.ok, cert.applies
(True, True)
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .closedloop import ClosedLoop
from .deadzone import DeadZone
from .delta import Delta
from .design.gains import gain_condition
from .projection import projection_integral, smoothness_order
from .result import Result

__all__ = ["INTEGRATOR_SAFETY", "ROUNDING_TOLERANCE", "Certificate", "certify"]

#: Relative tolerance of the pointwise bound (57), in units of the scale ``S(t)``.
ROUNDING_TOLERANCE = math.sqrt(np.finfo(float).eps)
#: Factor from the integrator's local tolerance to its global error, for (58).
INTEGRATOR_SAFETY = 100.0


@dataclass
class Certificate:
    """Theorem 1 evaluated along one run.

    Attributes
    ----------
    applies : bool
        ``False`` for controllers Theorem 1 does not cover (ABC, RABC1, baselines); then only
        :attr:`message` is meaningful.
    ok : bool or None
        Both bounds hold within their tolerances, the run finished and no assumption is
        violated. ``None`` when no certificate applies.
    message : str
        A one-line verdict in words.
    bounds_hold : bool
        (57) and (58) hold within their tolerances (whatever the assumptions).
    time : ndarray (N)
    V, V_dot : ndarray (N)
        ``V_n`` of (54) and its derivative along the closed loop.
    bound_57 : ndarray (N)
        Right-hand side of (57) (with the smooth-law residual where it applies).
    margin_57, tol_57 : ndarray (N)
        ``bound_57 - V_dot`` and the allowed rounding error; (57) holds where
        ``margin_57 >= -tol_57``.
    bound_58, margin_58, tol_58 : ndarray (N)
        The same for the cumulative bound (58).
    scale : ndarray (N)
        ``S(t)``: the sum of the magnitudes of the terms of ``V̇`` and of the bound.
    residual : ndarray (N)
        The smooth-law residual of steps ``j <= n - 2`` (zero for ``n <= 2``).
    Delta : ndarray (n, N)
        Lumped uncertainty ``Δ_i(t)`` of each step.
    Theta : ndarray (n)
        The ``Θ_i`` used: ``max(sup_t |Δ_i|, Θ_min,i)``.
    Delta_sup : ndarray (n)
        ``sup_t |Δ_i|``.
    parts : dict of str to ndarray
        The terms of ``V_n``: ``"z"`` (``Σ c z²/2``), ``"theta"``, ``"Theta"``, ``"eta"``.
    violations : list of str
        Assumptions of Theorem 1 that the run violates.
    worst_margin, worst_time : float
        Smallest ``margin_57`` and when it occurs.
    worst_margin_58, worst_time_58 : float
        Smallest ``margin_58`` and when it occurs.
    lambda_min : float
        ``λ_min(Λ)`` of the gain condition (53) with the run's gains.
    """

    applies: bool
    ok: bool | None
    message: str
    controller: str = ""
    bounds_hold: bool = False
    time: np.ndarray = field(default_factory=lambda: np.zeros(0))
    V: np.ndarray = field(default_factory=lambda: np.zeros(0))
    V_dot: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_57: np.ndarray = field(default_factory=lambda: np.zeros(0))
    margin_57: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tol_57: np.ndarray = field(default_factory=lambda: np.zeros(0))
    bound_58: np.ndarray = field(default_factory=lambda: np.zeros(0))
    margin_58: np.ndarray = field(default_factory=lambda: np.zeros(0))
    tol_58: np.ndarray = field(default_factory=lambda: np.zeros(0))
    scale: np.ndarray = field(default_factory=lambda: np.zeros(0))
    residual: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Delta: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    Theta: np.ndarray = field(default_factory=lambda: np.zeros(0))
    Delta_sup: np.ndarray = field(default_factory=lambda: np.zeros(0))
    parts: dict = field(default_factory=dict)
    violations: list = field(default_factory=list)
    worst_margin: float = float("nan")
    worst_time: float = float("nan")
    worst_margin_58: float = float("nan")
    worst_time_58: float = float("nan")
    lambda_min: float = float("nan")

    def metrics(self) -> dict[str, object]:
        """The certificate's columns of ``metrics.csv``."""
        if not self.applies:
            return {"certificate_ok": "n/a", "certificate_worst_margin": "",
                    "certificate_worst_time": "", "certificate_worst_margin_58": "",
                    "assumption_violations": ""}
        return {
            "certificate_ok": bool(self.ok),
            "certificate_worst_margin": float(self.worst_margin),
            "certificate_worst_time": float(self.worst_time),
            "certificate_worst_margin_58": float(self.worst_margin_58),
            "assumption_violations": "; ".join(self.violations),
        }

    def __repr__(self) -> str:
        return f"Certificate({self.controller}: {self.message})"


# the symbolic part depends only on the loop: build it once per loop
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def _not_applicable(loop: ClosedLoop) -> str:
    law = loop.law
    spec = law.spec
    reason = law.info.get("certificate")
    if isinstance(reason, str) and reason:  # the controller explains itself
        return f"no certificate applies to controller {law.name!r}: {reason}"
    why = "it is not a robust adaptive backstepping design"
    if spec is not None and hasattr(spec, "robust"):
        if not spec.robust:
            why = "it has no robust terms and no Θ̂ (the ABC variant)"
        elif not spec.compensate_deadzone:
            why = "it does not compensate the dead-zone (the RABC1 variant)"
        elif not getattr(spec, "tuning_correction", True):
            why = "it leaves out the tuning-function correction ρ_i"
    return (f"no certificate applies to controller {law.name!r}: Theorem 1 covers RABC with "
            f"robust terms, dead-zone compensation and tuning functions, and {why}")


def _symbolic(loop: ClosedLoop) -> dict:
    """CasADi Functions of ``(τ, s, P[, Θ])`` for ``Δ``, ``V̇``, the bounds and the scales."""
    if loop in _CACHE:
        return _CACHE[loop]
    law, sysk = loop.law, loop.plant.system
    n, p = sysk.n, sysk.p
    dzm = sysk.deadzone
    q = dzm.q
    tau, s, P, ode = loop._tau, loop._s, loop._P, loop._ode
    sig = loop.signals_fn(tau, s, P)
    S = {nm: sig[i] for i, nm in enumerate(loop.signal_names)}
    npp = loop.plant_params.size
    pp = loop.plant_params.split(P[1:1 + npp])
    pc = law.params.split(P[1 + npp:])
    idx = {nm: i for i, nm in enumerate(loop.state_names)}
    Theta = ca.SX.sym("Theta", n)

    # true values
    theta = pp["theta"]
    mr, ml, br, bl = pp["mr"][0], pp["ml"][0], pp["br"][0], pp["bl"][0]
    thd = [mr, mr * br, ml, ml * bl]
    Apinv = np.linalg.pinv(dzm.A)
    eta = [sum(float(Apinv[j, r]) * (thd[r] - float(dzm.a[r])) for r in range(4))
           for j in range(q)]

    c, k, k_s = pc["c"], pc["k"], pc["k_s"]
    z = [S[f"z{i + 1}"] for i in range(n)]
    delta = [S[f"delta{i + 1}"] for i in range(n)]
    Theta_hat = [S[f"Theta_hat[{i}]"] for i in range(n)]
    theta_hat = [S[f"theta_hat[{j}]"] for j in range(p)]
    eta_hat = [S[f"eta_hat[{j}]"] for j in range(q)]
    d = [S[f"d{i + 1}"] for i in range(n)]

    # lumped uncertainty (15), with d_ω = u - u_d + θ̃_dᵀ ω̂ at step n (10)
    d_omega = S["u"] - S["u_d"] + sum(
        ((eta_hat[j] - eta[j]) * S[f"omega_reg[{j}]"] for j in range(q)), ca.SX(0))
    Delta = []
    for i in range(n):
        Di = d[i] - sum((S[f"dalpha{i}_dx{j + 1}"] * d[j] for j in range(i)), ca.SX(0))
        if i == n - 1:
            Di += d_omega
        Delta.append(Di)

    # V̇ by the chain rule along [1; ode]
    ts = ca.vertcat(tau, s)
    tdot = ca.vertcat(1, ode)
    Vz = sum((c[i] * z[i] ** 2 / 2 for i in range(n)), ca.SX(0))
    Vz_dot = ca.jtimes(Vz, ts, tdot)
    terms = []  # terms of V̇ from the projection integrals and the dead-zone part
    for j in range(p):  # (23): ∂V_θ/∂ϑ = Γ⁻¹ θ̃
        terms.append((theta_hat[j] - theta[j]) / pc["Gamma"][j] * ode[idx[f"vartheta[{j}]"]])
    for i in range(n):  # (27)
        terms.append((Theta_hat[i] - Theta[i]) / pc["gamma"][i] * ode[idx[f"kappa[{i}]"]])
    for j in range(q):  # η̃ᵀ M⁻¹ η̇̂ (or the projection integral's gradient)
        terms.append((eta_hat[j] - eta[j]) / pc["M"][j] * ode[idx[f"eta[{j}]"]])
    V_dot = Vz_dot + sum(terms, ca.SX(0))

    # right-hand side of (57)
    ZLZ = sum((k[i] * c[i] * z[i] ** 2 for i in range(n)), ca.SX(0)) - sum(
        (c[i] * z[i] * z[i + 1] for i in range(n - 1)), ca.SX(0))
    robust = sum((c[i] * delta[i] / k_s[i] for i in range(n)), ca.SX(0))
    residual = sum((c[j] * ca.fabs(Theta_hat[j] - Theta[j])
                    * (ca.fabs(z[j]) - z[j] * ca.tanh(z[j] / delta[j]))
                    for j in range(n - 2)), ca.SX(0))
    bound = -ZLZ + robust + residual

    # scale of the cancelling terms, for the rounding tolerance
    J = ca.jacobian(ca.vertcat(*z), ts)
    zdot_mag = ca.mtimes(ca.fabs(J), ca.fabs(tdot))
    scale = sum((c[i] * ca.fabs(z[i]) * zdot_mag[i] for i in range(n)), ca.SX(0))
    scale += sum((ca.fabs(tm) for tm in terms), ca.SX(0))
    scale += sum((k[i] * c[i] * z[i] ** 2 for i in range(n)), ca.SX(0))
    scale += sum((c[i] * ca.fabs(z[i] * z[i + 1]) for i in range(n - 1)), ca.SX(0))
    scale += robust + residual

    # |∂V/∂s| for the integrator tolerance of (58): quadratic part by AD, the rest (23), (27)
    gV = ca.gradient(Vz, s)
    gV_abs = [ca.fabs(gV[m]) for m in range(s.numel())]
    for j in range(p):
        gV_abs[idx[f"vartheta[{j}]"]] += ca.fabs(theta_hat[j] - theta[j]) / pc["Gamma"][j]
    for i in range(n):
        gV_abs[idx[f"kappa[{i}]"]] += ca.fabs(Theta_hat[i] - Theta[i]) / pc["gamma"][i]
    for j in range(q):
        gV_abs[idx[f"eta[{j}]"]] += ca.fabs(eta_hat[j] - eta[j]) / pc["M"][j]
    gV_abs = ca.vertcat(*gV_abs)

    fns = {
        "Delta": ca.Function("cert_Delta", [tau, s, P], [ca.vertcat(*Delta)]),
        "main": ca.Function(
            "cert_main", [tau, s, P, Theta],
            [Vz, V_dot, bound, residual, scale, gV_abs, ca.vertcat(*eta)],
        ),
    }
    _CACHE[loop] = fns
    return fns


def _eval_map(fn: ca.Function, time: np.ndarray, S: np.ndarray, P: np.ndarray,
              *extra: np.ndarray) -> list[np.ndarray]:
    N = time.size
    args = [time.reshape(1, -1), S, np.tile(P.reshape(-1, 1), (1, N))]
    args += [np.tile(np.asarray(e, dtype=float).reshape(-1, 1), (1, N)) for e in extra]
    out = fn.map(N)(*args)
    out = out if isinstance(out, (list, tuple)) else [out]
    return [np.asarray(o) for o in out]


def certify(loop: ClosedLoop, result: Result, *, attach: bool = True) -> Certificate:
    """Evaluate Theorem 1 along ``result``, a run of ``loop``.

    Parameters
    ----------
    loop : ClosedLoop
        The loop that produced ``result`` (its symbolic graph gives ``V̇``).
    result : Result
        A run of ``loop`` (the true values and overrides it used are read from
        ``result.params``).
    attach : bool
        Store the certificate in ``result.extra["certificate"]`` and its columns in
        ``result.extra["metrics"]`` (so that ``result.metrics()`` and ``metrics.csv`` carry
        ``certificate_ok``, ``certificate_worst_margin``, ``certificate_worst_time`` and
        ``assumption_violations``).

    Returns
    -------
    Certificate
        With ``applies=False`` and a message saying why, for a controller Theorem 1 does not
        cover (ABC, RABC1, the baselines).

    Examples
    --------
    >>> from rabc.paper import example2
    >>> loop = example2.loop("rabc1")
    >>> certify(loop, loop.simulate(0.5)).message[:45]
    "no certificate applies to controller 'rabc1':"
    """
    if not isinstance(loop, ClosedLoop):
        raise ValueError("certify() takes the ClosedLoop that produced the result")
    if not isinstance(result, Result):
        raise ValueError("certify() takes a Result of that loop")
    if not loop.law.certificate:
        cert = Certificate(applies=False, ok=None, message=_not_applicable(loop),
                           controller=loop.law.name)
    else:
        cert = _certify(loop, result)
    if attach:
        result.extra["certificate"] = cert
        result.extra.setdefault("metrics", {}).update(cert.metrics())
    return cert


def _certify(loop: ClosedLoop, result: Result) -> Certificate:
    law, sysk = loop.law, loop.plant.system
    n, p = sysk.n, sysk.p
    dzm = sysk.deadzone
    q = dzm.q
    missing = [nm for nm in loop.state_names if nm not in result.signals]
    if missing:
        raise ValueError(f"the result does not come from this loop: it has no signal "
                         f"{missing[0]!r}")
    known = set(loop.plant_params.names) | set(law.params.names)
    P = loop.pack({k: v for k, v in result.params.items() if k in known})
    P[0] = 0.0  # signals are evaluated at absolute time τ = t
    prm = loop.plant_params.unpack(P[1:1 + loop.plant_params.size])
    prm.update(law.params.unpack(P[1 + loop.plant_params.size:]))
    time = np.asarray(result.time, dtype=float)
    S = np.vstack([np.asarray(result.signals[nm], dtype=float) for nm in loop.state_names])
    fns = _symbolic(loop)
    K = smoothness_order(n)

    violations: list[str] = []
    # Θ_i: the smallest admissible bound, sup |Δ_i| (15), raised to Θ_min if below it
    (lumped,) = _eval_map(fns["Delta"], time, S, P)
    lumped = lumped.reshape(n, -1)
    Delta_sup = np.max(np.abs(lumped), axis=1)
    Th_lo, Th_hi = prm["Theta_min"], prm["Theta_max"]
    Theta = np.maximum(Delta_sup, Th_lo)
    for i in np.flatnonzero(Delta_sup > Th_hi):
        j = int(np.argmax(np.abs(lumped[i])))
        violations.append(
            f"Θ_{i + 1} = sup|Δ_{i + 1}| = {Delta_sup[i]:.4g} (at t = {time[j]:.4g} s) exceeds "
            f"Theta_max[{i}] = {Th_hi[i]:g}")
    th = prm["theta"]
    for j in np.flatnonzero((th < prm["theta_min"]) | (th > prm["theta_max"])):
        violations.append(f"θ[{j}] = {th[j]:g} lies outside its box "
                          f"[{prm['theta_min'][j]:g}, {prm['theta_max'][j]:g}]")
    try:
        dzm.eta_of(DeadZone(prm["mr"][0], prm["ml"][0], prm["br"][0], prm["bl"][0]))
    except ValueError as exc:
        violations.append(str(exc))
    gc = gain_condition(prm["k"], prm["c"])
    if not gc.ok:
        violations.append(gc.message())

    Vz, V_dot, bound, residual, scale, gV_abs, eta = _eval_map(fns["main"], time, S, P, Theta)
    Vz, V_dot, bound, residual, scale = (a.ravel() for a in (Vz, V_dot, bound, residual, scale))
    eta = eta[:, 0] if q else np.zeros(0)
    if dzm.eta_min is not None:
        for j in np.flatnonzero((eta < dzm.eta_min) | (eta > dzm.eta_max)):
            violations.append(f"η[{j}] = {eta[j]:g} lies outside its box "
                              f"[{dzm.eta_min[j]:g}, {dzm.eta_max[j]:g}]")

    # V_n (54): projection integrals (22), (26) and the dead-zone term
    idx = {nm: i for i, nm in enumerate(loop.state_names)}
    V_theta = sum((projection_integral(S[idx[f"vartheta[{j}]"]], th[j], prm["theta_min"][j],
                                       prm["theta_max"][j], prm["width_theta"][j], K)
                   / prm["Gamma"][j] for j in range(p)), np.zeros_like(time))
    V_Theta = sum((projection_integral(S[idx[f"kappa[{i}]"]], Theta[i], Th_lo[i], Th_hi[i],
                                       prm["width_Theta"][i], K) / prm["gamma"][i]
                   for i in range(n)), np.zeros_like(time))
    if dzm.eta_min is not None:
        V_eta = sum((projection_integral(S[idx[f"eta[{j}]"]], eta[j], dzm.eta_min[j],
                                         dzm.eta_max[j], prm["width_eta"][j], K) / prm["M"][j]
                     for j in range(q)), np.zeros_like(time))
    else:
        V_eta = sum(((S[idx[f"eta[{j}]"]] - eta[j]) ** 2 / (2 * prm["M"][j]) for j in range(q)),
                    np.zeros_like(time))
    V = Vz + V_theta + V_Theta + V_eta

    # (57), pointwise
    margin_57 = bound - V_dot
    tol_57 = ROUNDING_TOLERANCE * scale
    # (58), cumulative: closed-form ∫δ (18) and the trapezoid rule for the residual
    int_delta = sum((prm["c"][i] / prm["k_s"][i]
                     * _delta_i(prm, i).integral(time) for i in range(n)), np.zeros_like(time))
    int_res = np.concatenate([[0.0], np.cumsum(0.5 * (residual[1:] + residual[:-1])
                                               * np.diff(time))])
    bound_58 = V[0] + int_delta + int_res
    margin_58 = bound_58 - V
    rtol = float(result.stats.get("rtol", 1e-8))
    atol = float(result.stats.get("atol", 1e-10))
    tol_58 = INTEGRATOR_SAFETY * np.sum(gV_abs * (rtol * np.abs(S) + atol), axis=0)

    finite = np.all(np.isfinite(np.vstack([V, V_dot, bound])))
    ok57 = finite and bool(np.all(margin_57 >= -tol_57))
    ok58 = finite and bool(np.all(margin_58 >= -tol_58))
    i57 = int(np.nanargmin(margin_57)) if np.isfinite(margin_57).any() else 0
    # (58) is an equality at t = 0: its worst margin is taken over t > 0
    i58 = (1 + int(np.nanargmin(margin_58[1:]))) if np.isfinite(margin_58[1:]).any() else 0
    bounds_hold = ok57 and ok58
    ok = bounds_hold and not violations and result.success
    if ok:
        message = (f"Theorem 1 holds along the run: worst margin of (57) {margin_57[i57]:.3g} "
                   f"at t = {time[i57]:.4g} s, of (58) {margin_58[i58]:.3g}")
    else:
        why = []
        if not finite:
            why.append("V or V̇ is not finite")
        if finite and not ok57:
            bad = np.flatnonzero(margin_57 < -tol_57)
            jb = bad[np.argmin(margin_57[bad] / np.maximum(tol_57[bad], 1e-300))]
            why.append(f"(57) fails at {bad.size} of {time.size} points; first at t = "
                       f"{time[bad[0]]:.4g} s; worst V̇ - bound = {-margin_57[jb]:.3g} "
                       f"(tolerance {tol_57[jb]:.3g}) at t = {time[jb]:.4g} s")
        if finite and not ok58:
            bad = np.flatnonzero(margin_58 < -tol_58)
            why.append(f"(58) fails at {bad.size} of {time.size} points; first at t = "
                       f"{time[bad[0]]:.4g} s")
        if not result.success:
            why.append(f"the run stopped early ({result.message})")
        if violations:
            why.append("assumptions violated: " + "; ".join(violations))
        message = "certificate fails: " + "; ".join(why)
    return Certificate(
        applies=True, ok=ok, message=message, controller=law.name, bounds_hold=bounds_hold,
        time=time, V=V, V_dot=V_dot, bound_57=bound, margin_57=margin_57, tol_57=tol_57,
        bound_58=bound_58, margin_58=margin_58, tol_58=tol_58, scale=scale, residual=residual,
        Delta=lumped, Theta=Theta, Delta_sup=Delta_sup,
        parts={"z": Vz, "theta": V_theta, "Theta": V_Theta, "eta": V_eta},
        violations=violations,
        worst_margin=float(margin_57[i57]), worst_time=float(time[i57]),
        worst_margin_58=float(margin_58[i58]), worst_time_58=float(time[i58]),
        lambda_min=gc.lambda_min,
    )


def _delta_i(prm: dict, i: int) -> Delta:
    """``δ_i`` with the run's constants."""
    return Delta(prm["delta_a3"][i], prm["delta_a1"][i], prm["delta_a2"][i])
