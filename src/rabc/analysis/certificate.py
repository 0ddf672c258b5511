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

The check is a pass over a finished :class:`~rabc.simulation.result.Result`: the loop's
symbolic description (:attr:`~rabc.simulation.closedloop.ClosedLoop.symbols` and the
controller's state and signal blocks) gives two CasADi functions, built once per loop and
compiled with the loop's own compiled-code path; they are mapped over the whole grid at once.

Examples
--------
>>> from rabc.study import example1
>>> loop = example1.loop("rabc")
>>> cert = certify(loop, loop.simulate(2.0))
>>> cert.ok, cert.applies
(True, True)
"""

from __future__ import annotations

import math
import weakref
from collections.abc import Mapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..design.gains import gain_condition
from ..errors import InputError, InputTypeError
from ..model.deadzone import DeadZone
from ..model.delta import Delta
from ..model.projection import projection_integral
from ..simulation import compiled as _compiled
from ..simulation.buffers import GridFunction, block
from ..simulation.closedloop import ClosedLoop
from ..simulation.metrics import CertificateMetrics
from ..simulation.result import Result
from .identities import adapted as _adapted
from .identities import identities, identity_names, judge

__all__ = ["INTEGRATOR_SAFETY", "ROUNDING_TOLERANCE", "Certificate", "certify", "prepare"]

#: Relative tolerance of the pointwise bound (57), in units of the scale ``S(t)``.
ROUNDING_TOLERANCE = math.sqrt(np.finfo(float).eps)
#: Factor from the integrator's local tolerance to its global error, for (58).
INTEGRATOR_SAFETY = 100.0
_TINY = np.finfo(float).tiny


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
    parts : mapping of str to ndarray
        The terms of ``V_n``: ``"z"`` (``Σ c z²/2``), ``"theta"``, ``"Theta"``, ``"eta"``.
    violations : list of str
        Assumptions of Theorem 1 that the run violates.
    bound_failures : list of str
        Where (57) or (58) fails, in words (empty when both hold).
    worst_margin, worst_time : float
        Smallest ``margin_57`` and when it occurs.
    growth_58 : ndarray (N)
        ``(V_n(t) − V_n(0)) / (bound_58(t) − V_n(0))``: the share of the growth of ``V_n``
        that (58) allows which the run used (NaN at ``t = 0``, where both are zero). At most 1
        where (58) holds; negative where ``V_n`` is below its start.
    peak_growth_58, peak_time_58 : float
        Largest ``growth_58`` over ``t > 0``, and when it occurs.
    lambda_min : float
        ``λ_min(Λ)`` of the gain condition (53) with the run's gains.
    ultimate_bound : float
        With a floor ``δ_min``: ``Σ c_i δ_min,i / k_si``, which bounds the mean of ``ZᵀΛZ``
        over ``[0, t]`` up to ``V_n(0)/t`` (the cumulative bound then keeps ``∫ ZᵀΛZ``); NaN
        without one.
    rounding_tolerance : float
        The relative tolerance of (57), :data:`ROUNDING_TOLERANCE`.
    identities_hold : bool
        Each part of ``V̇`` from the loop that ran equals the proof's expression before any
        bounding (:mod:`rabc.analysis.identities`): the law implements the design.
    identity_failures, identity_names : list of str
        Which identity fails, where and by how much; what each row below checks.
    identity_residual, identity_tol : ndarray (m, N)
        AD minus the proof's expression, and its rounding tolerance, per identity.
    allowance_57, decrease_57 : ndarray (N)
        The slack of (57) in two parts: δ's allowance ``Σ c_i δ_i/k_si``, the loop's own
        decrease ``ZᵀΛZ``.
    allowance_share, allowance_needed : float
        The share of the worst margin of (57) that is the allowance; the fraction of the grid
        where ``V̇ > −ZᵀΛZ + residual`` (where (57) holds only by the allowance).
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
    parts: Mapping[str, np.ndarray] = field(default_factory=dict)
    violations: list = field(default_factory=list)
    bound_failures: list = field(default_factory=list)
    worst_margin: float = float("nan")
    worst_time: float = float("nan")
    growth_58: np.ndarray = field(default_factory=lambda: np.zeros(0))
    peak_growth_58: float = float("nan")
    peak_time_58: float = float("nan")
    lambda_min: float = float("nan")
    ultimate_bound: float = float("nan")
    rounding_tolerance: float = ROUNDING_TOLERANCE
    identities_hold: bool = False
    identity_failures: list = field(default_factory=list)
    identity_names: list = field(default_factory=list)
    identity_residual: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    identity_tol: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    allowance_57: np.ndarray = field(default_factory=lambda: np.zeros(0))
    decrease_57: np.ndarray = field(default_factory=lambda: np.zeros(0))
    allowance_share: float = float("nan")
    allowance_needed: float = float("nan")

    def metrics(self) -> CertificateMetrics:
        """The certificate's columns of ``metrics.csv`` (empty cells where none applies)."""
        lam = None if math.isnan(self.lambda_min) else float(self.lambda_min)
        if not self.applies:
            return CertificateMetrics(applies=False, gain_lambda_min=lam)
        return CertificateMetrics(
            applies=True, ok=bool(self.ok), worst_margin=float(self.worst_margin),
            worst_time=float(self.worst_time), growth_58=float(self.peak_growth_58),
            assumption_violations="; ".join(self.violations), gain_lambda_min=lam)

    def __repr__(self) -> str:
        return f"Certificate({self.controller}: {self.message})"


#: per loop: the mapped functions, and the grid sizes they were mapped for
_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


class _Functions:
    """The certificate's CasADi functions of one loop, on whole grids (compiled with the loop's
    settings)."""

    def __init__(self, loop: ClosedLoop, compiled: bool | None) -> None:
        main = _symbolic(loop)
        lib = (_compiled.build([main, block(main)], label=f"certificate-{loop.law.name}",
                               required=bool(compiled))
               if compiled is not False else None)
        self.main = (GridFunction(lib.function("cert_main"), lib.function("cert_main_block"))
                     if lib is not None else GridFunction(main))
        self.compiled = lib is not None
        g = _couplings(loop)
        self.couplings = GridFunction(g) if g is not None else None


def _couplings(loop: ClosedLoop) -> ca.Function | None:
    """``g(t, s) -> [g_1 … g_n]`` of the nominal model on the loop's state (``None`` when the
    system has no couplings: all one)."""
    sysk, sym = loop.plant.system, loop.symbols
    if sysk.g is None:
        return None
    x = [sym.s[i] for i in range(sysk.n)]
    return ca.Function("cert_g", [sym.t, sym.s],
                       [ca.vertcat(*map(ca.SX, sysk.couplings(x, sym.t)))])


def _symbolic(loop: ClosedLoop) -> ca.Function:
    """``cert_main(t, s, p, Θ, η) -> [V_z, V̇, bound (57), residual, S, ZᵀΛZ, |∂V/∂s|]``,
    from the loop's symbolic description and the design's :class:`CertificateSpec`."""
    sym = loop.symbols
    law, sysk, spec = loop.law, loop.plant.system, loop.law.certificate
    n, q = sysk.n, sysk.deadzone.q
    t, s, P, ode = sym.t, sym.s, sym.p, sym.ode
    Theta = ca.SX.sym("Theta", n)
    eta = ca.SX.sym("eta", q)
    c, k, k_s = sym.param(spec.weight), sym.param(spec.gain), sym.param(spec.robust_gain)
    z, delta = sym.signal(spec.error), sym.signal(spec.delta)
    Theta_hat = sym.signal(spec.bound_estimate)

    # V̇ by the chain rule along [1; ode]: the quadratic part by forward AD, the projection
    # integrals and the dead-zone term by their exact gradients (23), (27)
    ts = ca.vertcat(t, s)
    tdot = ca.vertcat(1, ode)
    Vz = sum((c[i] * z[i] ** 2 / 2 for i in range(n)), ca.SX(0))
    truth = {"theta": sym.param("theta"), "bound": [Theta[i] for i in range(n)],
             "deadzone": [eta[j] for j in range(q)]}
    terms, gV_abs = [], [ca.SX(0)] * s.numel()
    for b, kind in _adapted(law):
        est, rate, tru = sym.signal(b.estimate), sym.param(b.rate), truth[kind]
        for j, idx in enumerate(sym.state(b.name)):
            terms.append((est[j] - tru[j]) / rate[j] * ode[idx])
            gV_abs[idx] = ca.fabs(est[j] - tru[j]) / rate[j]
    V_dot = ca.jtimes(Vz, ts, tdot) + sum(terms, ca.SX(0))

    # right-hand side of (57), with the smooth-law residual of steps j <= n - 2; the cross
    # term of steps i, i+1 carries the nominal coupling g_i
    cz = [c[i] * z[i] * z[i + 1] for i in range(n - 1)] if spec.cross else []
    if sysk.g is not None and spec.cross:
        g = sysk.couplings([s[i] for i in range(n)], t)
        cz = [g[i] * cz[i] for i in range(n - 1)]
    ZLZ = sum((k[i] * c[i] * z[i] ** 2 for i in range(n)), ca.SX(0)) - sum(cz, ca.SX(0))
    robust = sum((c[i] * delta[i] / k_s[i] for i in range(n)), ca.SX(0))
    residual = sum((c[j] * ca.fabs(Theta_hat[j] - Theta[j])
                    * (ca.fabs(z[j]) - z[j] * ca.tanh(z[j] / delta[j]))
                    for j in range(spec.smooth_steps)), ca.SX(0))
    mod_scale = None
    if spec.modification is not None:  # the modified laws' terms (an Adaptation)
        mod, mod_scale = _modification(sym, law, truth)
        residual = residual + mod
    bound = -ZLZ + robust + residual

    # scale of the cancelling terms, for the rounding tolerance
    J = ca.jacobian(ca.vertcat(*z), ts)
    zdot_mag = ca.mtimes(ca.fabs(J), ca.fabs(tdot))
    scale = sum((c[i] * ca.fabs(z[i]) * zdot_mag[i] for i in range(n)), ca.SX(0))
    scale += sum((ca.fabs(tm) for tm in terms), ca.SX(0))
    scale += sum((k[i] * c[i] * z[i] ** 2 for i in range(n)), ca.SX(0))
    scale += sum((ca.fabs(e) for e in cz), ca.SX(0))
    scale += robust + residual
    if mod_scale is not None:  # the modification's terms by magnitude, not signed
        scale += mod_scale - mod

    # |∂V/∂s| for the integrator tolerance of (58)
    gVz = ca.gradient(Vz, s)
    gV = ca.vertcat(*[ca.fabs(gVz[m]) + gV_abs[m] for m in range(s.numel())])
    ids = identities(loop, Theta, eta, ca.jtimes(Vz, ts, tdot), terms,
                      [c[i] * ca.fabs(z[i]) * zdot_mag[i] for i in range(n)])
    main = ca.vertcat(Vz, V_dot, bound, residual, scale, ZLZ, robust, gV,
                      *[r for r, _ in ids], *[m for _, m in ids])
    # one copy of each subexpression the outputs share (the loop's graph): the same values
    return ca.Function("cert_main", [t, s, P, Theta, eta], [main], {"cse": True})


def _modification(sym, law, truth: dict) -> tuple:
    """With an :class:`~rabc.design.adaptation.Adaptation`: the terms the modified laws add to
    the bound (57), and their magnitude.

    A law ``ξ̇_m = s_m ξ̇₀_m - b_m - ℓ_m (x̂_m - x̂⁰_m)`` leaves in ``V̇`` what the unmodified
    law cancels: ``-x̃_m ((1 - s_m) ξ̇₀_m + b_m) / r_m <= |x̃_m ((1 - s_m) ξ̇₀_m + b_m)| / r_m``
    (the dead-band and the bias compensation) and
    ``-ℓ_m x̃_m (x̂_m - x̂⁰_m) / r_m <= ℓ_m ((x_m - x̂⁰_m)² - x̃_m²) / (2 r_m)`` (the leakage),
    with ``x̃ = x̂ - x`` and ``r_m`` its rate (``docs/theory.md``, "Adaptation under noise").
    """
    law0, gain, bias = (sym.signal(nm) for nm in law.certificate.modification)
    ell, nominal = sym.param("leakage"), sym.param("adapt_nominal")
    dead, leak, m = [], [], 0
    for b, kind in _adapted(law):
        est, rate, tru = sym.signal(b.estimate), sym.param(b.rate), truth[kind]
        for j in range(b.size):
            err = est[j] - tru[j]
            dead.append(ca.fabs(err * ((1 - gain[m]) * law0[m] + bias[m])) / rate[j])
            leak.append(ell[m] * ((tru[j] - nominal[m]) ** 2 - err**2) / (2 * rate[j]))
            m += 1
    total = sum(dead, ca.SX(0)) + sum(leak, ca.SX(0))
    return total, sum(dead, ca.SX(0)) + sum((ca.fabs(x) for x in leak), ca.SX(0))


def prepare(loop: ClosedLoop, compiled: bool | None = None) -> None:
    """Build (or load from the cache) the certificate's functions for ``loop`` now, so that the
    first :func:`certify` does not (e.g. before worker processes are forked)."""
    if loop.law.certificate_applies:
        _functions(loop, compiled)


def _functions(loop: ClosedLoop, compiled: bool | None) -> _Functions:
    per_loop = _CACHE.setdefault(loop, {})
    key = compiled is not False
    if key not in per_loop:
        per_loop[key] = _Functions(loop, compiled)
    return per_loop[key]


def certify(loop: ClosedLoop, result: Result) -> Certificate:
    """Evaluate Theorem 1 along ``result``, a run of ``loop``.

    Parameters
    ----------
    loop : ClosedLoop
        The loop that produced ``result`` (its symbolic graph gives ``V̇``).
    result : Result
        A run of ``loop`` (the true values and overrides it used are read from
        ``result.params``; its tolerances from ``result.options``).

    Returns
    -------
    Certificate
        With ``applies=False`` and a message saying why, for a controller Theorem 1 does not
        cover (ABC, RABC1, the baselines). ``result`` is not changed: pair the two in an
        :class:`~rabc.analysis.outcome.Outcome` where both are needed (its metrics then carry
        ``certificate_ok``, ``certificate_worst_margin``, ``certificate_worst_time``,
        ``certificate_growth_58``, ``assumption_violations`` and ``gain_lambda_min``).

    Examples
    --------
    >>> from rabc.study import example2
    >>> loop = example2.loop("rabc1")
    >>> certify(loop, loop.simulate(0.5)).message[:45]
    "no certificate applies to controller 'rabc1':"
    """
    if not isinstance(loop, ClosedLoop):
        raise InputTypeError("certify() takes the ClosedLoop that produced the result")
    if not isinstance(result, Result):
        raise InputTypeError("certify() takes a Result of that loop")
    law = loop.law
    if law.certificate_applies and law.certificate is None:
        raise ValueError(f"controller {law.name!r} says a certificate applies but describes no "
                         f"inequality (ControllerLaw.certificate is None)")
    if not law.certificate_applies:
        gc = law.gain_condition(result.params)
        cert = Certificate(applies=False, ok=None, controller=law.name,
                           message=f"no certificate applies to controller {law.name!r}: "
                                   f"{law.certificate_reason}",
                           lambda_min=gc.lambda_min if gc is not None else float("nan"))
    else:
        cert = _certify(loop, result)
    return cert


def _certify(loop: ClosedLoop, result: Result) -> Certificate:
    law, sysk, spec = loop.law, loop.plant.system, loop.law.certificate
    n = sysk.n
    dzm = sysk.deadzone
    missing = [nm for nm in loop.state_names if nm not in result.signals]
    if missing:
        raise InputError(f"the result does not come from this loop: it has no signal "
                         f"{missing[0]!r}")
    # the values the run used (checked when it ran)
    prm = {nm: np.asarray(result.params[nm], dtype=float) for nm in loop.params.names}
    P = np.concatenate([prm[nm] for nm in loop.params.names])
    time = np.asarray(result.time, dtype=float)
    S = np.vstack([np.asarray(result.signals[nm], dtype=float) for nm in loop.state_names])
    compiled = result.options.compiled
    fns = _functions(loop, compiled)
    K = spec.projection_order

    violations: list[str] = []
    # θ_i: the smallest admissible bound, sup |Δ_i| (15), raised to Θ_min if below it; η from
    # the true dead-zone (a violation if it does not fit the controller's model)
    th = prm["theta"]
    try:
        eta = dzm.eta_of(DeadZone(prm["mr"][0], prm["ml"][0], prm["br"][0], prm["bl"][0]))
    except ValueError as exc:
        violations.append(str(exc))
        eta, *_ = np.linalg.lstsq(dzm.A, DeadZone(prm["mr"][0], prm["ml"][0], prm["br"][0],
                                                  prm["bl"][0]).theta_d - dzm.a, rcond=None)
    g_run = fns.couplings(time, S) if fns.couplings is not None else None
    lumped = _lumped(loop, result, eta, None if g_run is None else g_run[-1])
    Delta_sup = np.max(np.abs(lumped), axis=1)
    Th_lo, Th_hi = (prm[nm] for nm in spec.bound_box)
    Theta = np.maximum(Delta_sup, Th_lo)
    for i in np.flatnonzero(Delta_sup > Th_hi):
        j = int(np.argmax(np.abs(lumped[i])))
        violations.append(
            f"Θ_{i + 1} = sup|Δ_{i + 1}| = {Delta_sup[i]:.4g} (at t = {time[j]:.4g} s) exceeds "
            f"{spec.bound_box[1]}[{i}] = {Th_hi[i]:g}")
    th_lo, th_hi = (prm[nm] for nm in spec.theta_box)
    for j in np.flatnonzero((th < th_lo) | (th > th_hi)):
        violations.append(f"θ[{j}] = {th[j]:g} lies outside its box "
                          f"[{th_lo[j]:g}, {th_hi[j]:g}]")
    if dzm.eta_min is not None:
        for j in np.flatnonzero((eta < dzm.eta_min) | (eta > dzm.eta_max)):
            violations.append(f"η[{j}] = {eta[j]:g} lies outside its box "
                              f"[{dzm.eta_min[j]:g}, {dzm.eta_max[j]:g}]")
    # (53) with the largest |g_i| met along the run (and on the system's operating region)
    # (cancelled cross terms: Λ is diagonal)
    k, c = prm[spec.gain], prm[spec.weight]
    gc = (gain_condition(k, c, None if g_run is None else np.maximum(
        np.max(np.abs(g_run), axis=1), sysk.coupling_bound))
        if spec.cross else gain_condition(k, c, np.zeros(n)))
    if not gc.ok:
        violations.append(gc.message())

    out = fns.main(time, S, P, Theta, eta)
    Vz, V_dot, bound, residual, scale, ZLZ, allowance = out[:7]
    gV_abs, rest = out[7:7 + S.shape[0]], out[7 + S.shape[0]:]
    nid = rest.shape[0] // 2
    # below the smallest normal number rounding is absolute: the tolerance stays above it
    id_res, id_tol = rest[:nid], np.maximum(ROUNDING_TOLERANCE * rest[nid:], _TINY)

    # V_n (54): the projection integrals (22), (26) and the dead-zone term, vectorised
    truths = {"theta": th, "bound": Theta, "deadzone": eta}
    parts = {"z": Vz}
    for b, kind in _adapted(law):
        tru, rate = truths[kind], prm[b.rate]
        total = np.zeros_like(time)
        for j in range(b.size):
            row = S[loop.states.index(b.name, j)]
            if b.box is not None:
                lo, hi, w = (prm[nm][j] for nm in b.box)
                total += projection_integral(row, tru[j], lo, hi, w, K) / rate[j]
            else:
                total += (row - tru[j]) ** 2 / (2 * rate[j])
        parts[{"theta": "theta", "bound": "Theta", "deadzone": "eta"}[kind]] = total
    V = sum(parts.values())

    # (57), pointwise
    margin_57 = bound - V_dot
    tol_57 = ROUNDING_TOLERANCE * scale
    # (58), cumulative: closed-form ∫δ (18) and the trapezoid rule for the residual
    k_s = prm[spec.robust_gain]
    int_delta = sum((c[i] / k_s[i] * _delta_i(prm, spec, i).integral(time) for i in range(n)),
                    np.zeros_like(time))
    int_res = _cumtrapz(residual, time)
    bound_58 = V[0] + int_delta + int_res
    # with a floor δ_min the decrease −ZᵀΛZ is kept: V(t) + ∫ZᵀΛZ <= V(0) + ∫(Σ c δ/k_s + ...)
    # bounds the mean of ZᵀΛZ by Σ c δ_min/k_s (the ultimate bound, docs/theory.md §7b)
    floor = spec.delta_floor is not None
    dissipated = _cumtrapz(ZLZ, time) if floor else np.zeros_like(time)
    ultimate = (float(np.sum(c * prm[spec.delta_floor] / k_s)) if floor else float("nan"))
    margin_58 = bound_58 - V - dissipated
    rtol, atol = float(result.options.rtol), float(result.options.atol)
    tol_58 = INTEGRATOR_SAFETY * np.sum(gV_abs * (rtol * np.abs(S) + atol), axis=0)

    finite = np.all(np.isfinite(np.vstack([V, V_dot, bound])))
    ok57 = finite and bool(np.all(margin_57 >= -tol_57))
    ok58 = finite and bool(np.all(margin_58 >= -tol_58))
    i57 = int(np.nanargmin(margin_57)) if np.isfinite(margin_57).any() else 0
    # (58) is an equality at t = 0; after it, the growth of V_n against the growth allowed
    allowed = bound_58 - V[0]
    with np.errstate(divide="ignore", invalid="ignore"):
        growth_58 = np.where(allowed > 0, (V + dissipated - V[0]) / allowed, np.nan)
    growth_58[:1] = np.nan
    i58 = (1 + int(np.nanargmax(growth_58[1:]))) if np.isfinite(growth_58[1:]).any() else 0
    bounds_hold = ok57 and ok58
    # the identities: the loop that ran against the proof's V̇ before any bounding
    identity_failures = judge(names := identity_names(loop), id_res, id_tol, time)
    identities_hold = not identity_failures
    # the slack of (57): δ's allowance Σ c δ/k_s against the loop's own decrease ZᵀΛZ
    needs = margin_57 - allowance < -tol_57
    share = float(min(allowance[i57] / margin_57[i57], 1.0) if margin_57[i57] > 0 else 1.0)
    ok = bounds_hold and identities_hold and not violations and result.success
    bound_failures = []
    if not finite:
        bound_failures.append("V or V̇ is not finite")
    if finite and not ok57:
        bad = np.flatnonzero(margin_57 < -tol_57)
        jb = bad[np.argmin(margin_57[bad] / np.maximum(tol_57[bad], 1e-300))]
        bound_failures.append(f"(57) fails at {bad.size} of {time.size} points; first at t = "
                              f"{time[bad[0]]:.4g} s; worst V̇ - bound = {-margin_57[jb]:.3g} "
                              f"(tolerance {tol_57[jb]:.3g}) at t = {time[jb]:.4g} s")
    if finite and not ok58:
        bad = np.flatnonzero(margin_58 < -tol_58)
        bound_failures.append(f"(58) fails at {bad.size} of {time.size} points; first at t = "
                              f"{time[bad[0]]:.4g} s")
    if ok:
        message = (f"{spec.theorem} holds along the run: worst margin of (57) {margin_57[i57]:.3g} "
                   f"at t = {time[i57]:.4g} s ({share:.0%} of it δ's allowance; the loop "
                   f"decreases V_n by itself at {1 - needs.mean():.0%} of the points); V_n used "
                   f"at most {growth_58[i58]:.3g} of the growth (58) allows (at t = "
                   f"{time[i58]:.4g} s)")
    else:
        why = []
        if identity_failures:
            why.append("the law does not implement the design: " + "; ".join(identity_failures))
        why += bound_failures
        if not result.success:
            why.append(f"the run stopped early ({result.message})")
        if violations:
            why.append("assumptions violated: " + "; ".join(violations))
        message = "certificate fails: " + "; ".join(why)
    return Certificate(
        applies=True, ok=ok, message=message, controller=law.name, bounds_hold=bounds_hold,
        time=time, V=V, V_dot=V_dot, bound_57=bound, margin_57=margin_57, tol_57=tol_57,
        bound_58=bound_58, margin_58=margin_58, tol_58=tol_58, scale=scale, residual=residual,
        Delta=lumped, Theta=Theta, Delta_sup=Delta_sup, parts=parts, violations=violations,
        bound_failures=bound_failures,
        worst_margin=float(margin_57[i57]), worst_time=float(time[i57]),
        growth_58=growth_58, peak_growth_58=float(growth_58[i58]),
        peak_time_58=float(time[i58]),
        lambda_min=gc.lambda_min, ultimate_bound=ultimate,
        identities_hold=identities_hold, identity_failures=identity_failures,
        identity_names=names, identity_residual=id_res, identity_tol=id_tol,
        allowance_57=allowance, decrease_57=ZLZ, allowance_share=share,
        allowance_needed=float(needs.mean()),
    )


def _lumped(loop: ClosedLoop, result: Result, eta: np.ndarray,
            g_n: np.ndarray | None = None) -> np.ndarray:
    """The lumped uncertainty (15) of each step on the grid, ``(n, N)``, from the run's
    signals: ``Δ_i = d_i − Σ_{j<i} ∂α_{i−1}/∂x_j d_j``, with ``g_n d_ω``,
    ``d_ω = u − u_d + θ̃_dᵀ ω̂`` (10), added at step n (``g_n``, the input gain, on the grid;
    ``None`` for 1). ``d_i`` is what the nominal model leaves unexplained of ``ẋ_i``."""
    sig = result.signals

    def block(name: str) -> list[np.ndarray]:
        return [np.asarray(sig[nm], dtype=float) for nm in loop.signals[name].names]

    spec = loop.law.certificate
    d = block("d")
    # row i of the mixing block: ∂α_{i-1}/∂x_j, j < i (none: Δ_i = d_i)
    dax = block(spec.mixing) if spec.mixing is not None else None
    eta_hat, omega = block(spec.deadzone_estimate), block(spec.deadzone_regressor)
    n = len(d)
    d_omega = (np.asarray(sig["u"]) - block(spec.actuator)[0]
               + sum(((eh - e) * w for eh, e, w in zip(eta_hat, eta, omega, strict=True)), 0.0))
    out, row = np.empty((n, result.time.size)), 0
    for i in range(n):
        out[i] = d[i] - (sum((dax[row + j] * d[j] for j in range(i)), 0.0)
                         if dax is not None else 0.0)
        row += i
    out[n - 1] += d_omega if g_n is None else g_n * d_omega
    return out


class _Floored:
    """``δ_i(t) = δ_min + a3/(a1 t² + a2)``: the integral of :class:`Delta` plus ``δ_min t``."""

    def __init__(self, delta: Delta, floor: float) -> None:
        self.delta, self.floor = delta, floor

    def integral(self, t):
        return self.delta.integral(t) + self.floor * np.asarray(t, dtype=float)


def _delta_i(prm: dict, spec, i: int) -> Delta | _Floored:
    """``δ_i`` with the run's constants (and floor)."""
    d = Delta(*(prm[nm][i] for nm in spec.delta_params))
    return d if spec.delta_floor is None else _Floored(d, float(prm[spec.delta_floor][i]))


def _cumtrapz(y: np.ndarray, time: np.ndarray) -> np.ndarray:
    """``∫_0^t y`` on the grid by the trapezoid rule."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (y[1:] + y[:-1]) * np.diff(time))])
