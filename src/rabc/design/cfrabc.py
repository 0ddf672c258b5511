"""Command-filtered robust adaptive backstepping (CF-RABC) for plants in physical form.

RABC differentiates each virtual control analytically: the graph grows by a constant factor per
order and measurement noise reaches ``u_d`` through ``∂α_i/∂x``. The command-filtered design of
Farrell, Polycarpou, Sharma and Dong (IEEE TAC 54(6), 2009; adaptive version Dong et al., IEEE
TCST 20(3), 2012) passes each virtual control ``α_i⁰`` through a second-order filter instead,

.. code-block:: text

    ẍ_{i+1,c} = −2ζ_i ω_i ẋ_{i+1,c} − ω_i² (x_{i+1,c} − α_i⁰),     i = 1 … n−1,  x_{1,c} = y_d

(with optional smooth magnitude and rate limits, ``xc_max`` and ``xc_dot_max``: Farrell et
al.'s Fig. 2) and removes the filter's error from the errors that drive the adaptation with
compensating signals ``ξ̇_i = −k_i ξ_i + g_i ξ_{i+1} + g_i (x_{i+1,c} − α_i⁰)`` (``ξ_n = 0``;
with a declared actuator limit ``ξ̇_n = −k_n ξ_n + g_n (û − u_d)``, ``û`` the actuator
output at the limited command: the anti-windup). With ``z̃_i = x_i − x_{i,c}`` and
``z̄_i = z̃_i − ξ_i``,

.. code-block:: text

    α_i⁰ = [ẋ_{i,c} − f_i − θ̂ᵀφ_i − k_i z̃_i − (c_{i−1}/c_i) g_{i−1} z̄_{i−1}
            − k_si z̄_i Θ̂_i² / (k_si z̄_i tanh(z̄_i/δ_i) Θ̂_i + δ_i)] / g_i,     u_d = α_n⁰
    ϑ̇ = Γ Σ_i c_i φ_i z̄_i,   κ̇_i = γ_i c_i |z̄_i|,   η̂̇ = c_n M Aᵀ ω̂ g_n z̄_n

and ``v = DI(u_d)`` (9). No derivative of a virtual control appears: the law costs O(n) per
evaluation. ``docs/theory.md`` §6a derives the Lyapunov inequality the certificate checks.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from ..model.deadzone import omega_hat, smooth_inverse
from ..model.params import ParamLayout
from ..model.projection import project, smoothness_order
from ..model.system import StrictFeedbackSystem
from . import adaptation as _ad
from .adaptation import Adaptation
from .contract import FilterSpec
from .law import Block, ControllerLaw, Layout
from .rabc import AdaptiveSpec, certificate_spec, deltas, estimate_params

__all__ = ["CFRABC", "FILTER_STARTS", "OMEGA_SCALE_MIN", "default_omega"]

#: ``omega_scale`` must exceed this: the default frequency is twice the slowest stable one.
OMEGA_SCALE_MIN = 0.5

#: How the command filters and the compensating signals start (``CFRABC.filter_start``).
FILTER_STARTS = ("consistent", "rest")

Vec = float | Sequence[float] | np.ndarray

#: The assumptions of the CF-RABC inequality, in words.
ASSUMPTIONS = (
    "θ lies in its box [theta_min, theta_max]",
    "the disturbance of each step (with g_n d_ω at step n) is bounded by Θ_i <= Theta_max",
    "the dead-zone's unknown entries fit the controller's model (and its box)",
    "the couplings g_i keep their sign and stay away from zero",
)


@dataclass(frozen=True)
class CFRABC(AdaptiveSpec):
    """Specification of the command-filtered robust adaptive backstepping controller.

    The fields shared with :class:`~rabc.design.rabc.RABC` mean the same (a scenario file
    switches designs by its ``type`` alone); ``omega_n``, ``zeta`` and ``v_max`` are its own.

    Parameters
    ----------
    k, c, k_s : float or array (n)
        Feedback gains, Lyapunov weights and robust gains (all ``> 0``). The cross terms of
        neighbouring steps are cancelled, so there is no gain condition beyond ``k_i > 0``.
    Gamma, gamma, M, eps, delta, delta_min, Theta_min, Theta_max, theta_hat0, Theta_hat0, \
eta_hat0, width_theta, width_Theta, width_eta
        As in :class:`~rabc.design.rabc.RABC`.
    omega_n : float or array (n - 1), optional
        Natural frequencies ``ω_i > 0`` of the command filters (rad/s): the filter's error,
        and so ``ξ``, is ``O(1/ω_i)``. The filters sit inside the loop, which is stable only
        for fast enough filters (``docs/theory.md`` §6a); the default is
        :func:`default_omega`: twice the smallest ``ω_i ∝ k_i/ζ_i`` that makes the nominal
        loop stable (``ω_1 = k_1/ζ_1`` at n = 2).
    omega_scale : float
        When ``omega_n`` is not given, the filters' frequencies are ``omega_scale`` times
        :func:`default_omega` (``> 0.5``: the nominal loop is stable above it; a smaller value
        is refused).
        The default frequency follows ``k`` and ``ζ``, so a tuning of ``omega_scale``
        together with the gains keeps every candidate on the stable side, which a box on
        ``omega_n`` cannot.
    zeta : float or array (n - 1)
        Damping ratios ``ζ_i > 0`` of the command filters.
    xc_max, xc_dot_max : float or array (n - 1), optional
        Magnitude and rate limits of the filters' outputs ``x_{i+1,c}`` and ``ẋ_{i+1,c}``
        (Farrell et al. 2009, with the smooth saturation ``L tanh(·/L)``): the virtual
        control a step asks of the next stays within what its state may take. ``ξ_i`` takes
        up what a limit withholds, so the adaptation never sees it.
    v_max : float, optional
        The actuator's limit ``|v| <= v_max``: the command is limited to it and ``ξ_n`` takes
        up what the limit withholds, so that no adaptation law integrates it (anti-windup).
    adaptation : Adaptation, optional
        Dead-band and leakage of the adaptation laws, driven by ``z̄_i``.
    filter_start : {"consistent", "rest"}
        How the filters and compensating signals start. ``"consistent"`` (the default,
        Farrell et al. 2009): each filter starts at its input, ``x_{i+1,c}(0) = α_i⁰(0)``
        evaluated by the law step after step from ``x(0)`` and the reference, at rest
        (``ẋ_{i+1,c}(0) = 0``), with ``ξ(0) = 0`` (``docs/theory.md`` §6a); the filter
        states and ``ξ`` of a given ``xi0`` are replaced. ``"rest"``: as given (by default
        all zero, so that ``z̃_{i+1}(0) = x_{i+1}(0)``).

    Examples
    --------
    >>> from rabc.study import example2
    >>> law = CFRABC(k=[4.0, 4.0]).synthesize(example2.system())
    >>> law.state_names[3:]
    ['eta[0]', 'eta[1]', 'x2c', 'x2c_dot', 'xi1']
    """

    omega_n: Vec | None = None
    omega_scale: float = 1.0
    zeta: Vec = 1.5
    xc_max: Vec | None = None
    xc_dot_max: Vec | None = None
    v_max: float | None = None
    adaptation: Adaptation | None = None
    filter_start: str = "consistent"

    #: the law's name (an identifier: it names generated functions); the type is "cf-rabc"
    name = "cf_rabc"

    def with_(self, **changes) -> CFRABC:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def synthesize(self, system: StrictFeedbackSystem) -> ControllerLaw:
        """Synthesise the controller for ``system`` (its known structure only)."""
        if not isinstance(system, StrictFeedbackSystem):
            raise InputTypeError(
                "synthesize() takes the StrictFeedbackSystem (known structure), not a Plant"
            )
        n, p, q = system.n, system.p, system.deadzone.q
        sat = self.v_max is not None
        if self.filter_start not in FILTER_STARTS:
            raise ParameterError("filter_start", f"filter_start must be one of "
                                 f"{', '.join(map(repr, FILTER_STARTS))}, got "
                                 f"{self.filter_start!r}")
        params = ParamLayout()
        params.add("k", V.positive_vector("k", self.k, n), "positive")
        params.add("c", V.positive_vector("c", self.c, n), "positive")
        xi0, blocks = estimate_params(self, system, params)
        m = max(n - 1, 1)
        zeta = V.positive_vector("zeta", self.zeta, m)
        scale = V.real("omega_scale", self.omega_scale)
        if not scale > OMEGA_SCALE_MIN:
            raise ParameterError("omega_scale", f"omega_scale must be > {OMEGA_SCALE_MIN:g}, got "
                                 f"{scale:g}: the default filter frequency is twice the slowest "
                                 "at which the loop is stable, so a smaller scale may leave the "
                                 "filters too slow and the loop unstable (give omega_n to set "
                                 "the frequencies by hand)")
        if self.omega_n is None:
            omega = scale * default_omega(params.defaults["k"][:m], zeta)
        elif scale != 1.0:
            raise ParameterError("omega_scale", "omega_scale scales the default filter "
                                 "frequency; give omega_n or omega_scale, not both")
        else:
            omega = V.positive_vector("omega_n", self.omega_n, m)
        if n > 1:  # a first-order plant has no virtual control to filter
            params.add("omega_n", omega, "positive")
            params.add("zeta", zeta, "positive")
            for nm in ("xc_max", "xc_dot_max"):
                if getattr(self, nm) is not None:
                    params.add(nm, V.positive_vector(nm, getattr(self, nm), m), "positive")
        if sat:
            params.add("v_max", V.positive("v_max", self.v_max), "positive")
        if self.adaptation is not None:
            if not isinstance(self.adaptation, Adaptation):
                raise InputTypeError("adaptation must be an Adaptation (rabc.design.adaptation)")
            self.adaptation.add_params(params, n, np.concatenate(xi0), [p, n, q])
        n_comp = n if sat else n - 1
        blocks += [Block("xc", tuple(f"x{i + 2}c" for i in range(n - 1))),
                   Block("xc_dot", tuple(f"x{i + 2}c_dot" for i in range(n - 1))),
                   Block.numbered("xi", n_comp)]
        xi0 += [np.zeros(2 * (n - 1) + n_comp)]
        fn, signals, init = _build(system, self, params, Layout(blocks), sat)
        return ControllerLaw(
            name=self.name, system=system, function=fn, states=Layout(blocks), signals=signals,
            xi0=np.concatenate(xi0), params=params, certificate_applies=True, spec=self,
            certificate=certificate_spec(
                "the CF-RABC bound", n, blocks, smooth_steps=0, cross=False, mixing=None,
                actuator="u_hat" if sat else "u_d", modified=self.adaptation is not None,
                delta_floor=self.delta_min is not None, assumptions=ASSUMPTIONS,
                filters=self._filters(n, sat)),
            init=init,
        )

    def _filters(self, n: int, sat: bool) -> FilterSpec | None:
        """The filters' description for the certificate (``None`` with limited filters, whose
        law is not the linear one, or without filters)."""
        if n < 2 or self.xc_max is not None or self.xc_dot_max is not None:
            return None
        return FilterSpec(output="xc", rate="xc_dot", command="alpha", frequency="omega_n",
                          damping="zeta", compensation="xi", gain="k",
                          last=("u_hat", "u_d") if sat else None)


def _sat(u, pr, name: str, i: int):
    """The smooth saturation ``L tanh(u/L)`` at the limit ``pr[name][i]`` (none: ``u``)."""
    if name not in pr:
        return u
    lim = pr[name][i]
    return lim * ca.tanh(u / lim)


def default_omega(k: Vec, zeta: Vec) -> np.ndarray:
    """The default natural frequencies of the command filters: ``ω_i = a k_i/ζ_i``.

    ``a`` is twice the smallest value for which the nominal loop is stable (the chain of
    integrators with the gains ``k_i`` and the filters, constant couplings, estimates exact;
    ``docs/theory.md`` §6a), and at least 1. On the manifold ``z̄ = 0``, whose own dynamics
    are stable at any filter, what is left is the filters and the compensating signals,

    .. code-block:: text

        ẍ_{i+1,c} = −2ζ_i ω_i ẋ_{i+1,c} − ω_i² (x_{i+1,c} − α_i⁰),   α_i⁰ = ẋ_{i,c} − k_i ξ_i
        ξ̇_i = −k_i ξ_i + ξ_{i+1} + x_{i+1,c} − α_i⁰,                  ẋ_{1,c} = 0, ξ_n = 0

    a linear system whose stability depends only on ``k``, ``ζ`` and ``ω`` (constant
    couplings scale the states). For n = 2 its boundary is ``ω_1 = k_1/(2ζ_1)`` (Routh), so
    the default is ``k_1/ζ_1``; for longer chains the filters of neighbouring steps interact
    and ``a`` grows with n.

    Parameters
    ----------
    k, zeta : array (n - 1)
        The gains and the filters' damping ratios of steps 1 … n − 1.

    Examples
    --------
    >>> default_omega([200.0], [1.5])
    array([133.33333333])
    >>> bool(default_omega([1.0] * 7, [1.5] * 7)[0] > 50)  # an eighth-order chain
    True
    """
    k, zeta = np.atleast_1d(np.asarray(k, float)), np.atleast_1d(np.asarray(zeta, float))
    base = k / zeta
    if len(k) == 1:  # Routh: s³ + 2ζω s² + ω² s + k ω² is stable for ω > k/(2ζ)
        return base

    def abscissa(a: float) -> float:
        return float(np.max(np.linalg.eigvals(_reduced_loop(k, a * base, zeta)).real))

    lo, hi = 0.0, 0.5
    while abscissa(hi) >= 0.0:
        lo, hi = hi, 2.0 * hi
    for _ in range(50):  # bisection on the stability boundary, to a relative 1e-12
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abscissa(mid) >= 0.0 else (lo, mid)
    return max(1.0, 2.0 * hi) * base


def _reduced_loop(k: np.ndarray, om: np.ndarray, ze: np.ndarray) -> np.ndarray:
    """The matrix of the loop on ``z̄ = 0`` (see :func:`default_omega`), states
    ``[x_{i+1,c}; ẋ_{i+1,c}; ξ_i]``, i = 1 … n − 1."""
    m = len(k)
    A = np.zeros((3 * m, 3 * m))
    for i in range(m):
        q, p, x = i, m + i, 2 * m + i
        alpha = np.zeros(3 * m)  # α_i⁰ = ẋ_{i,c} − k_i ξ_i
        alpha[x] = -k[i]
        if i:
            alpha[p - 1] = 1.0
        A[q, p] = 1.0
        A[p] = om[i] ** 2 * alpha
        A[p, p] -= 2 * ze[i] * om[i]
        A[p, q] -= om[i] ** 2
        A[x] = -alpha
        A[x, x] -= k[i]
        A[x, q] += 1.0
        if i + 1 < m:
            A[x, x + 1] += 1.0
    return A


def _build(system, spec: CFRABC, params: ParamLayout, states: Layout, sat: bool):
    """The law on MX symbols: ``(t, x, xi, r, p) -> (v, xi_dot, signals)``, its signal
    layout and its start (:func:`_start`; ``None`` for ``filter_start = "rest"``)."""
    n, p = system.n, system.p
    dzm, q = system.deadzone, system.deadzone.q
    t, x = ca.MX.sym("t"), ca.MX.sym("x", n)
    xi, r = ca.MX.sym("xi", states.size), ca.MX.sym("r", n + 1)
    P = ca.MX.sym("p", params.size)
    pr = params.split(P)
    K = smoothness_order(n)

    def st(block):
        return [xi[i] for i in states[block].indices]

    vt, ka, eta = st("vartheta"), st("kappa"), st("eta")
    xc = [r[0]] + st("xc")  # x_{1,c} = y_d
    xcd = [r[1]] + st("xc_dot")
    comp = st("xi") + ([] if sat else [ca.MX(0)])  # ξ_n = 0 without a limit
    theta_hat = [project(vt[j], pr["theta_min"][j], pr["theta_max"][j], pr["width_theta"][j], K)
                 for j in range(p)]
    Theta_hat = [project(ka[i], pr["Theta_min"][i], pr["Theta_max"][i], pr["width_Theta"][i], K)
                 for i in range(n)]
    if dzm.eta_min is not None:
        eta_hat = [project(eta[j], pr["eta_min"][j], pr["eta_max"][j], pr["width_eta"][j], K)
                   for j in range(q)]
    else:
        eta_hat = list(eta)
    delta = deltas(t, pr, n)
    xs = [x[i] for i in range(n)]
    phi = system.regressors(xs, t)
    f_kn = system.known(xs, t)
    g = [ca.MX(1)] * n if system.g is None else list(system.couplings(xs, t))
    c, k, k_s = pr["c"], pr["k"], pr["k_s"]

    def dot(a, b):
        return sum((ai * bi for ai, bi in zip(a, b, strict=True)), ca.MX(0))

    z = [xs[i] - xc[i] for i in range(n)]  # z̃_i
    zb = [z[i] - comp[i] for i in range(n)]  # z̄_i = z̃_i − ξ_i
    alpha0 = []
    for i in range(n):
        Th, ks, dl = Theta_hat[i], k_s[i], delta[i]
        a = xcd[i] - dot(theta_hat, phi[i]) - k[i] * z[i]
        a -= ks * zb[i] * Th**2 / (ks * zb[i] * ca.tanh(zb[i] / dl) * Th + dl)  # robust term
        if i > 0:  # cancels the cross term c_{i-1} g_{i-1} z̄_{i-1} z̄_i of V̇
            a -= c[i - 1] / c[i] * g[i - 1] * zb[i - 1]
        if f_kn is not None:
            a -= f_kn[i]
        alpha0.append(a / g[i])
    u_d = alpha0[-1]
    thd_hat = dzm.theta_d(eta_hat)
    v = smooth_inverse(u_d, thd_hat, pr["eps"][0])  # (9)
    if sat:
        v = ca.fmin(ca.fmax(v, -pr["v_max"][0]), pr["v_max"][0])
    reg = dzm.regressor(v, pr["eps"][0])

    vt_dot0 = [pr["Gamma"][m] * sum((c[i] * phi[i][m] * zb[i] for i in range(n)), ca.MX(0))
               for m in range(p)]
    ka_dot0 = [pr["gamma"][i] * c[i] * ca.fabs(zb[i]) for i in range(n)]
    eta_dot0 = [c[n - 1] * pr["M"][j] * reg[j] * g[n - 1] * zb[n - 1] for j in range(q)]
    law0 = vt_dot0 + ka_dot0 + eta_dot0
    if spec.adaptation is not None:  # dead-band on z̄ (z̃_i carries only x_i's noise)
        N = n + 1
        s = [_ad.deadband_factor(zb[i], _ad.threshold(pr, i, [0.0] * i), N)
             for i in range(n)]
        cmp = spec.adaptation.Theta_law == "compensate"  # the Θ̂ laws: as in RABC
        s_b = [_ad.deadband_factor(zb[i], pr["deadband"][i], N) for i in range(n)] if cmp else s
        bias = [pr["gamma"][i] * c[i] * _ad.noise_mean(_ad.noise_std(pr, i, [0.0] * i))
                if cmp else ca.MX(0) for i in range(n)]
        gains = [s[0]] * p + s_b + [s[-1]] * q
        bias = [ca.MX(0)] * p + bias + [ca.MX(0)] * q
        estimates = theta_hat + Theta_hat + eta_hat
        # no leakage on ϑ (as in RABC): its law is only switched by the dead-band
        adapt = [gains[m] * law0[m] if m < p
                 else _ad.modified(law0[m], gains[m], pr, m, estimates[m], bias[m])
                 for m in range(len(law0))]
    else:
        adapt = law0

    # command filters and compensating signals
    xc_dot, xcd_dot, comp_dot = [], [], []
    target = [_sat(a, pr, "xc_max", i) for i, a in enumerate(alpha0[:-1])]  # filter inputs
    if n > 1:
        om, ze = pr["omega_n"], pr["zeta"]
        for i in range(n - 1):
            xc_dot.append(xcd[i + 1])
            if "xc_max" in pr or "xc_dot_max" in pr:  # Farrell et al. (2009), Fig. 2
                a = target[i]
                rate = _sat(om[i] / (2 * ze[i]) * (a - xc[i + 1]), pr, "xc_dot_max", i)
                xcd_dot.append(2 * ze[i] * om[i] * (rate - xcd[i + 1]))
            else:
                xcd_dot.append(-2 * ze[i] * om[i] * xcd[i + 1]
                               - om[i] ** 2 * (xc[i + 1] - alpha0[i]))
            comp_dot.append(-k[i] * comp[i] + g[i] * comp[i + 1]
                            + g[i] * (xc[i + 1] - alpha0[i]))
    blocks = [Block.numbered("z", n), Block.numbered("zbar", n),
              Block.numbered("alpha", n - 1), Block.scalar("u_d"), Block.indexed("theta_hat", p),
              Block.indexed("Theta_hat", n), Block.numbered("delta", n),
              Block.indexed("eta_hat", q), Block.indexed("theta_d_hat", 4),
              Block.indexed("omega_reg", q)]
    sig = z + zb + alpha0[:-1] + [u_d] + theta_hat + Theta_hat + delta + eta_hat \
        + [ca.MX(e) for e in thd_hat] + reg
    if sat:  # ξ_n takes up what the limit withholds: û − u_d, û = θ̂_dᵀ ω̂ at the limited v
        u_hat = dot(thd_hat, omega_hat(v, pr["eps"][0]))
        comp_dot.append(-k[n - 1] * comp[n - 1] + g[n - 1] * (u_hat - u_d))
        blocks.append(Block.scalar("u_hat"))
        sig.append(u_hat)
    if spec.adaptation is not None:
        blocks += [Block.indexed(nm, len(law0)) for nm in ("adapt_law", "adapt_gain",
                                                           "adapt_bias")]
        sig += law0 + gains + bias
    xi_dot = adapt + xc_dot + xcd_dot + comp_dot
    fn = ca.Function(spec.name, [t, x, xi, r, P],
                     [v, ca.vertcat(*xi_dot), ca.vertcat(*[ca.MX(e) for e in sig])],
                     ["t", "x", "xi", "r", "p"], ["v", "xi_dot", "signals"])
    init = None
    if spec.filter_start == "consistent" and n > 1:
        init = _start(spec.name, (t, x, xi, r, P), states, target)
    return fn, Layout(blocks), init


def _start(name: str, args, states: Layout, target: list) -> ca.Function:
    """The consistent start ``(t, x, xi, r, p) -> xi`` of the filters and ``ξ`` (Farrell et
    al. 2009): ``x_{i+1,c}(0) = α_i⁰(0)`` (limited by ``xc_max``), ``ẋ_{i+1,c}(0) = 0``,
    ``ξ(0) = 0``; the estimates as given.

    ``α_i⁰`` depends on the filters of steps ``< i`` only, so n passes (n − 1 steps, after the
    one that zeroes a given ``ξ``) of "set every filter to its input" reach the exact fixed
    point.
    """
    t, x, xi, r, P = args
    new = [xi[j] for j in range(states.size)]
    for a, j in zip(target, states["xc"].indices, strict=True):
        new[j] = a
    for j in (*states["xc_dot"].indices, *states["xi"].indices):
        new[j] = ca.MX(0)
    once = ca.Function("once", [t, x, xi, r, P], [ca.vertcat(*new)])
    s = xi
    for _ in range(len(target) + 1):
        s = once(t, x, s, r, P)
    return ca.Function(f"{name}_init", [t, x, xi, r, P], [s], ["t", "x", "xi", "r", "p"],
                       ["xi_start"])
