"""Robust adaptive backstepping (RABC) for strict-feedback systems of any order (§6).

The recursion builds ``α_1 … α_{n-1}`` and ``u_d = α_n`` as one MX graph. Each step needs the
partial derivatives of the previous virtual control with respect to time, the states, the
reference derivatives and the adaptation states; they come from a single reverse-mode sweep
(``casadi.gradient``) over one stacked symbol, so the graph grows by a constant factor per
order instead of swelling with the number of variables.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from ..model.deadzone import smooth_inverse
from ..model.delta import Delta
from ..model.params import ParamLayout
from ..model.projection import project, smoothness_order
from ..model.system import StrictFeedbackSystem
from ..model.values import Expr
from . import adaptation as _ad
from .adaptation import Adaptation
from .contract import CertificateSpec, FilterSpec
from .gains import GainConditionWarning, gain_condition
from .law import Block, ControllerLaw, Layout

__all__ = ["ABC", "RABC", "RABC1"]

#: The assumptions of Theorem 1, in words.
ASSUMPTIONS = (
    "θ lies in its box [theta_min, theta_max] (Assumption 2)",
    "the lumped uncertainty of each step is bounded by Θ_i <= Theta_max (Assumption 3)",
    "the dead-zone's unknown entries fit the controller's model (and its box)",
    "the gain condition (53) holds on the operating region",
)


Vec = float | Sequence[float] | np.ndarray


@dataclass(frozen=True)
class AdaptiveSpec:
    """The fields RABC and CF-RABC share, in this order (they mean the same in both; see
    :class:`RABC` for each)."""

    k: Vec
    c: Vec = 1.0
    k_s: Vec = 1.0
    Gamma: Vec = 1.0
    gamma: Vec = 1.0
    M: Vec = 1.0
    eps: float = 0.01
    delta: Delta | Sequence[Delta] = field(default_factory=Delta)
    delta_min: Vec | None = None
    Theta_min: Vec = 0.0
    Theta_max: Vec = 10.0
    theta_hat0: Vec | None = None
    Theta_hat0: Vec = 0.0
    eta_hat0: Vec = 0.0
    width_theta: Vec = 0.1
    width_Theta: Vec = 0.1
    width_eta: Vec = 0.1


@dataclass(frozen=True)
class RABC(AdaptiveSpec):
    """Specification of the robust adaptive backstepping controller.

    Vector parameters take one entry per step (``n``), per unknown parameter (``p``) or per
    unknown dead-zone entry (``q``); a scalar is used for every entry.

    Parameters
    ----------
    k : float or array (n)
        Feedback gains ``k_i > 0`` (43).
    c : float or array (n)
        Lyapunov weights ``c_i > 0`` (54).
    k_s : float or array (n)
        Robust gains ``k_si > 0`` (unit s/[x_i]).
    Gamma : float or array (p)
        Diagonal of the adaptation rate ``Γ`` of ``θ̂`` (50).
    gamma : float or array (n)
        Rates ``γ_i`` of ``Θ̂_i`` (51).
    M : float or array (q)
        Diagonal of the dead-zone adaptation rate ``M`` (52).
    eps : float
        Width ``ε > 0`` of the smooth dead-zone inverse (3), in the unit of the command ``v``.
    delta : Delta or sequence of Delta (n)
        ``δ_i(t)`` of the robust terms (18), in the unit of the state ``x_i``.
    delta_min : float or array (n), optional
        A floor ``δ_min,i > 0``: ``δ_i(t) = δ_min,i + a3/(a1 t² + a2)``, a bounded robust gain
        with an ultimate bound on the errors instead of asymptotic tracking
        (``docs/theory.md`` §7b). ``None`` (the default) is the paper's decaying ``δ``.
    Theta_min, Theta_max : float or array (n)
        Prior box of the lumped-uncertainty bounds ``Θ`` (Assumption 3); ``Theta_min >= 0``;
        in the unit of ``ẋ_i``.
    theta_hat0, Theta_hat0, eta_hat0 : float or array
        Initial estimates (inside their boxes).
    width_theta, width_Theta, width_eta : float or array
        Projection margins ``ε_i > 0`` (§4), each in the unit of its estimate. The defaults
        (and ``delta``'s, ``Theta_max``'s, ``eps``'s) suit the paper's normalised plants; a
        scenario file sizes the ones it leaves unset from its declared ranges
        (``docs/theory.md`` §1b, :mod:`rabc.scenarios.defaults`).
    robust : bool
        ``False`` drops the robust terms and ``Θ̂``: the ABC baseline.
    compensate_deadzone : bool
        ``False`` sends ``v = u_d`` with no inverse and no ``η̂``: the RABC1 baseline.
    tuning_correction : bool
        ``False`` leaves out ``ρ_i``; only for showing that the certificate then fails.
    strict : bool
        Raise instead of warn when the gain condition (53) fails.
    adaptation : Adaptation, optional
        Robust modifications of the laws (50)–(52): a dead-band and leakage
        (:class:`~rabc.design.adaptation.Adaptation`); ``None`` (the default) is the paper's law.

    Examples
    --------
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> law.state_names
    ['vartheta[0]', 'kappa[0]', 'kappa[1]', 'eta[0]', 'eta[1]']
    """

    robust: bool = True
    compensate_deadzone: bool = True
    tuning_correction: bool = True
    strict: bool = False
    adaptation: Adaptation | None = None

    @property
    def name(self) -> str:
        if not self.robust:
            return "abc"
        if not self.compensate_deadzone:
            return "rabc1"
        return "rabc"

    def with_(self, **changes) -> RABC:
        """A copy with some fields changed."""
        return replace(self, **changes)

    # -- synthesis ------------------------------------------------------------------------
    def synthesize(self, system: StrictFeedbackSystem) -> ControllerLaw:
        """Synthesise the controller for ``system`` (its known structure only)."""
        if not isinstance(system, StrictFeedbackSystem):
            raise InputTypeError(
                "synthesize() takes the StrictFeedbackSystem (known structure), not a Plant"
            )
        n, p = system.n, system.p
        dzm = system.deadzone
        comp = bool(self.compensate_deadzone)
        q = dzm.q if comp else 0
        nk = n if self.robust else 0

        params = ParamLayout()
        params.add("k", V.positive_vector("k", self.k, n), "positive")
        params.add("c", V.positive_vector("c", self.c, n), "positive")
        xi0, blocks = estimate_params(self, system, params, robust=self.robust, compensate=comp)
        if self.adaptation is not None:
            if not isinstance(self.adaptation, Adaptation):
                raise InputTypeError("adaptation must be an Adaptation (rabc.design.adaptation)")
            self.adaptation.add_params(params, n, np.concatenate(xi0), [p, nk, q])

        gc = gain_condition(params.defaults["k"], params.defaults["c"],
                            None if system.g is None else system.coupling_bound)
        if not gc.ok:
            if self.strict:
                raise ParameterError("k", gc.message())
            warnings.warn(gc.message(), GainConditionWarning, stacklevel=2)

        fn, signals = _build(system, self, params, n, p, q, nk, comp)
        return ControllerLaw(
            name=self.name,
            system=system,
            function=fn,
            states=Layout(blocks),
            signals=signals,
            xi0=np.concatenate(xi0),
            params=params,
            certificate_applies=not self._no_certificate(),
            certificate_reason=self._no_certificate(),
            has_gain_condition=True,
            spec=self,
            certificate=(certificate_spec(
                "Theorem 1", n, blocks, smooth_steps=max(n - 2, 0), cross=True,
                mixing="dalpha_dx", actuator="u_d", modified=self.adaptation is not None,
                delta_floor=self.delta_min is not None, assumptions=ASSUMPTIONS)
                if self.robust and comp else None),
        )

    def _no_certificate(self) -> str:
        """Why Theorem 1 does not cover this variant ("" when it does)."""
        why = ""
        if not self.robust:
            why = "it has no robust terms and no Θ̂ (the ABC variant)"
        elif not self.compensate_deadzone:
            why = "it does not compensate the dead-zone (the RABC1 variant)"
        elif not self.tuning_correction:
            why = "it leaves out the tuning-function correction ρ_i"
        return (f"Theorem 1 covers RABC with robust terms, dead-zone compensation and tuning "
                f"functions, and {why}" if why else "")


def ABC(**kwargs) -> RABC:
    """The ABC baseline: RABC without the robust terms (no ``Θ̂``)."""
    return RABC(robust=False, **kwargs)


def RABC1(**kwargs) -> RABC:
    """The RABC1 baseline: RABC without dead-zone compensation (``v = u_d``, no ``η̂``)."""
    return RABC(compensate_deadzone=False, **kwargs)


def estimate_params(spec, system: StrictFeedbackSystem, params: ParamLayout, *,
                    robust: bool = True, compensate: bool = True) -> tuple[list, list]:
    """Declare the rates, boxes, widths, robust gains and δ(t) of the estimates ``θ̂``, ``Θ̂``,
    ``η̂`` (RABC's fields, shared by :class:`~rabc.design.cfrabc.CFRABC`) in ``params``.

    Returns the initial raw states (one array per block) and the state blocks.
    """
    n, p = system.n, system.p
    dzm = system.deadzone
    params.add("Gamma", V.positive_vector("Gamma", spec.Gamma, p), "positive")
    params.add("theta_min", system.theta_min)
    params.add("theta_max", system.theta_max)
    params.add("width_theta", V.positive_vector("width_theta", spec.width_theta, p), "positive")
    theta0 = (0.5 * (system.theta_min + system.theta_max) if spec.theta_hat0 is None
              else V.vector("theta_hat0", spec.theta_hat0, p))
    _inside("theta_hat0", theta0, system.theta_min, system.theta_max)
    xi0 = [theta0]
    # raw states; θ̂ = π(ϑ) is a signal
    blocks = [Block.indexed("vartheta", p, estimate="theta_hat", rate="Gamma",
                            box=("theta_min", "theta_max", "width_theta"))]
    if robust:
        params.add("k_s", V.positive_vector("k_s", spec.k_s, n), "positive")
        params.add("gamma", V.positive_vector("gamma", spec.gamma, n), "positive")
        lo, hi = V.box("Theta", spec.Theta_min, spec.Theta_max, n)
        bad = np.flatnonzero(lo < 0)
        if bad.size:
            raise ParameterError("Theta_min", f"Theta_min[{bad[0]}] must be >= 0 (Θ bounds "
                                              f"a magnitude), got {lo[bad[0]]:g}")
        params.add("Theta_min", lo)
        params.add("Theta_max", hi)
        params.add("width_Theta", V.positive_vector("width_Theta", spec.width_Theta, n),
                   "positive")
        deltas = ([spec.delta] * n if isinstance(spec.delta, Delta) else list(spec.delta))
        if not all(isinstance(d, Delta) for d in deltas):
            raise InputTypeError(f"delta must be a Delta or a sequence of n = {n} Delta")
        if len(deltas) != n:
            raise ParameterError("delta", f"delta must be a Delta or a sequence of n = {n} "
                                          f"Delta, got {len(deltas)}")
        params.add("delta_a3", [d.a3 for d in deltas], "positive")
        params.add("delta_a1", [d.a1 for d in deltas], "positive")
        params.add("delta_a2", [d.a2 for d in deltas], "positive")
        if spec.delta_min is not None:  # δ_i(t) = δ_min,i + a3/(a1 t² + a2): a bounded gain
            params.add("delta_min", V.positive_vector("delta_min", spec.delta_min, n),
                       "positive")
        Th0 = V.vector("Theta_hat0", spec.Theta_hat0, n)
        _inside("Theta_hat0", Th0, lo, hi)
        xi0.append(Th0)
        blocks.append(Block.indexed("kappa", n, estimate="Theta_hat", rate="gamma",
                                    box=("Theta_min", "Theta_max", "width_Theta")))
    if compensate:
        q = dzm.q
        params.add("M", V.positive_vector("M", spec.M, q), "positive")
        params.add("eps", V.positive("eps", spec.eps), "positive")
        eta0 = V.vector("eta_hat0", spec.eta_hat0, q)
        box = None
        if dzm.eta_min is not None:
            box = ("eta_min", "eta_max", "width_eta")
            params.add("eta_min", dzm.eta_min)
            params.add("eta_max", dzm.eta_max)
            params.add("width_eta", V.positive_vector("width_eta", spec.width_eta, q),
                       "positive")
            _inside("eta_hat0", eta0, dzm.eta_min, dzm.eta_max)
        xi0.append(eta0)
        blocks.append(Block.indexed("eta", q, estimate="eta_hat", rate="M", box=box))
    return xi0, blocks


def deltas(t: Expr, pr: Mapping[str, Sequence[Expr]], n: int) -> list[Expr]:
    """``δ_i(t)`` (18) on symbols, with the floor ``δ_min,i`` when declared."""
    out = [Delta.symbolic(t, pr["delta_a3"][i], pr["delta_a1"][i], pr["delta_a2"][i])
           for i in range(n)]
    if "delta_min" in pr:
        out = [pr["delta_min"][i] + d for i, d in enumerate(out)]
    return out


def certificate_spec(theorem: str, n: int, blocks: list, *, smooth_steps: int, cross: bool,
                     mixing: str | None, actuator: str, modified: bool,
                     delta_floor: bool, assumptions: tuple[str, ...],
                     filters: FilterSpec | None = None) -> CertificateSpec:
    """The :class:`~rabc.design.contract.CertificateSpec` of RABC and CF-RABC (the same
    parameter and signal names; they differ in the errors, cross terms and mixing)."""
    kinds = {"theta_hat": "theta", "Theta_hat": "bound", "eta_hat": "deadzone"}
    return CertificateSpec(
        theorem=theorem, error="z" if cross else "zbar", weight="c", gain="k",
        robust_gain="k_s", cross=cross, delta="delta",
        delta_params=("delta_a3", "delta_a1", "delta_a2"),
        delta_floor="delta_min" if delta_floor else None,
        bound_estimate="Theta_hat", bound_box=("Theta_min", "Theta_max"),
        theta_box=("theta_min", "theta_max"), projection_order=smoothness_order(n),
        smooth_steps=smooth_steps,
        truths=tuple((b.name, kinds[b.estimate]) for b in blocks if b.estimate in kinds),
        actuator=actuator, deadzone_estimate="eta_hat", deadzone_regressor="omega_reg",
        mixing=mixing,
        modification=("adapt_law", "adapt_gain", "adapt_bias") if modified else None,
        assumptions=assumptions, filters=filters)


def _inside(name: str, value: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    bad = np.flatnonzero((value < lo) | (value > hi))
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            name,
            f"{name}[{i}] = {value[i]:g} lies outside its box [{lo[i]:g}, {hi[i]:g}]"
        )


def _build(system, spec: RABC, params: ParamLayout, n, p, q, nk, comp):
    """The recursion (28)–(52) on MX symbols."""
    K = smoothness_order(n)
    # one stacked symbol for everything a virtual control may be differentiated by
    sizes = {"t": 1, "x": n, "vt": p, "ka": nk, "eta": q, "r": n + 1}
    W = ca.MX.sym("w", sum(sizes.values()))
    parts, sl, off = {}, {}, 0
    for key, sz in sizes.items():
        parts[key] = [W[off + j] for j in range(sz)]
        sl[key] = slice(off, off + sz)
        off += sz
    t = parts["t"][0]
    x, vt, ka, eta, r = parts["x"], parts["vt"], parts["ka"], parts["eta"], parts["r"]
    P = ca.MX.sym("p", params.size)
    pr = params.split(P)

    theta_hat = [project(vt[j], pr["theta_min"][j], pr["theta_max"][j], pr["width_theta"][j], K)
                 for j in range(p)]
    Gam = pr["Gamma"]
    ad = spec.adaptation is not None
    if ad:  # the dead-band of ϑ̇ on z_1, inside the tuning functions (adaptation.py)
        N = n + 1
        s_ad = [_ad.deadband_factor(x[0] - r[0], _ad.threshold(pr, 0, []), N)]
        Gam = [s_ad[0] * G for G in Gam]
    phi = system.regressors(x, t)  # n rows of p
    f_kn = system.known(x, t)  # the known dynamics f_i (None: all zero)
    g_cp = None if system.g is None else system.couplings(x, t)  # g_i (None: all one)

    def drift(j):
        """The nominal ``f_j + g_j x_{j+1}`` of state j's derivative (without θᵀφ_j)."""
        out = x[j + 1] if g_cp is None else g_cp[j] * x[j + 1]
        return out if f_kn is None else f_kn[j] + out
    c, k = pr["c"], pr["k"]
    if nk:
        Theta_hat = [project(ka[i], pr["Theta_min"][i], pr["Theta_max"][i],
                             pr["width_Theta"][i], K) for i in range(n)]
        delta = deltas(t, pr, n)

    def dot(a, b):
        return sum((ai * bi for ai, bi in zip(a, b, strict=True)), ca.MX(0))

    z, alpha, kappa_dot, dalpha_dvt = [], [], [], []
    kappa_dot0: list = []  # the unmodified κ̇ (with an Adaptation)
    bias: list = []  # the rates the bias compensation subtracts from κ̇
    dalpha_dx: list[list] = []
    tau = [ca.MX(0)] * p
    alpha_prev = r[0]  # α_0 = y_d
    for i in range(n):  # step i+1 of the paper
        g = ca.gradient(alpha_prev, W)
        g_t = g[0]
        g_x = [g[sl["x"].start + j] for j in range(i)]
        g_vt = [g[sl["vt"].start + j] for j in range(p)]
        g_ka = [g[sl["ka"].start + j] for j in range(min(i, nk))]
        g_r = [g[sl["r"].start + j] for j in range(i + 1)]
        zi = x[i] - alpha_prev  # (28)
        wi = [phi[i][m] - dot(g_x, [phi[j][m] for j in range(i)]) for m in range(p)]
        tau = [tau[m] + c[i] * wi[m] * zi for m in range(p)]  # τ_i
        # calculable part of α̇_{i-1} (42), with ϑ̇ ≈ Γ τ_i (tuning functions)
        adot_c = g_t + dot(g_r, r[1:i + 2])
        adot_c += dot(g_x, [drift(j) + dot(theta_hat, phi[j]) for j in range(i)])
        adot_c += dot(g_vt, [Gam[m] * tau[m] for m in range(p)])
        adot_c += dot(g_ka, kappa_dot[:i])
        # ρ_i: cancels the cross terms of using τ_i for τ_n
        rho = ca.MX(0)
        if spec.tuning_correction:
            Gw = [Gam[m] * wi[m] for m in range(p)]
            for kk in range(1, i):  # paper's k = 2 … i-1
                rho += c[kk] * z[kk] * dot(dalpha_dvt[kk], Gw)
        a_i = adot_c - dot(theta_hat, phi[i]) - k[i] * zi + rho  # (43)
        if nk:
            Th, ks, dl = Theta_hat[i], pr["k_s"][i], delta[i]
            a_i -= ks * zi * Th**2 / (ks * zi * ca.tanh(zi / dl) * Th + dl)  # α_is2
            smooth = i <= n - 3  # smooth Θ̂ law where α_{i+1} is differentiated again
            if smooth:  # [resolved]
                kappa_dot.append(pr["gamma"][i] * c[i] * zi * ca.tanh(zi / dl))
            else:
                kappa_dot.append(pr["gamma"][i] * c[i] * ca.fabs(zi))  # (51)
            if ad:  # bias compensation or dead-band (adaptation.py)
                kappa_dot0.append(kappa_dot[-1])
                if spec.adaptation.Theta_law == "compensate":
                    s_ad.append(_ad.deadband_factor(zi, pr["deadband"][i], N))
                    sz = _ad.noise_std(pr, i, g_x)
                    bias.append(pr["gamma"][i] * c[i] * _ad.noise_mean(sz, dl if smooth else None))
                else:
                    s_ad.append(_ad.deadband_factor(zi, _ad.threshold(pr, i, g_x), N))
                    bias.append(ca.MX(0))
                kappa_dot[-1] = _ad.modified(kappa_dot[-1], s_ad[-1], pr, p + i, Th, bias[-1])
        if f_kn is not None:  # cancel the known dynamics
            a_i -= f_kn[i]
        if g_cp is not None:  # g_i α_i is what steps 1 … i ask of x_{i+1}
            a_i /= g_cp[i]
        z.append(zi)
        dalpha_dvt.append(g_vt)
        dalpha_dx.append(g_x)
        alpha.append(a_i)
        alpha_prev = a_i

    u_d = alpha[-1]  # (48)
    vt_dot = [Gam[m] * tau[m] for m in range(p)]  # (50)
    blocks = [Block.numbered("z", n), Block.numbered("alpha", n - 1), Block.scalar("u_d"),
              Block.indexed("theta_hat", p)]
    sig = list(z) + alpha[:-1] + [u_d] + theta_hat
    if nk:
        blocks += [Block.indexed("Theta_hat", n), Block.numbered("delta", n)]
        sig += Theta_hat + delta
    eta_dot = []
    dzm = system.deadzone
    if comp:
        eps = pr["eps"][0]
        if dzm.eta_min is not None:
            eta_hat = [project(eta[j], pr["eta_min"][j], pr["eta_max"][j], pr["width_eta"][j], K)
                       for j in range(q)]
        else:
            eta_hat = list(eta)
        thd_hat = dzm.theta_d(eta_hat)
        v = smooth_inverse(u_d, thd_hat, eps)  # (9)
        reg = dzm.regressor(v, eps)
        gz = z[-1] if g_cp is None else g_cp[n - 1] * z[-1]  # the input gain g_n multiplies u
        eta_dot = [c[n - 1] * pr["M"][j] * reg[j] * gz for j in range(q)]  # (52)
        eta_dot0 = eta_dot
        if ad:
            s_n = _ad.deadband_factor(z[-1], _ad.threshold(pr, n - 1, dalpha_dx[-1]), N)
            eta_dot = [_ad.modified(eta_dot[j], s_n, pr, p + nk + j, eta_hat[j])
                       for j in range(q)]
        blocks += [Block.indexed("eta_hat", q), Block.indexed("theta_d_hat", 4),
                   Block.indexed("omega_reg", q)]
        sig += eta_hat + [ca.MX(e) for e in thd_hat] + reg
    else:
        v = u_d
    if ad:  # what the certificate needs of the modification: ξ̇ without it, each s and b
        xi_dot0 = ([pr["Gamma"][m] * tau[m] for m in range(p)] + kappa_dot0
                   + (eta_dot0 if comp else []))
        gains = [s_ad[0]] * p + s_ad[1:] + ([s_n] * q if comp else [])
        bias = [ca.MX(0)] * p + bias + [ca.MX(0)] * (q if comp else 0)
        blocks += [Block.indexed(nm, len(gains)) for nm in ("adapt_law", "adapt_gain",
                                                             "adapt_bias")]
        sig += xi_dot0 + gains + bias
    # what the certificate needs: the partial derivatives ∂α_{i-1}/∂x_j, j < i (row by row)
    blocks.append(Block("dalpha_dx", tuple(f"dalpha{i}_dx{j + 1}" for i in range(n)
                                           for j in range(i))))
    sig += [dalpha_dx[i][j] for i in range(n) for j in range(i)]

    xi_dot = vt_dot + kappa_dot + eta_dot
    f_w = ca.Function(
        "rabc_w", [W, P],
        [v, ca.vertcat(*xi_dot) if xi_dot else ca.MX(0, 1), ca.vertcat(*[ca.MX(s) for s in sig])],
    )
    # public signature (t, x, xi, r, p)
    ts, xs = ca.MX.sym("t"), ca.MX.sym("x", n)
    xis, rs = ca.MX.sym("xi", p + nk + q), ca.MX.sym("r", n + 1)
    out = f_w(ca.vertcat(ts, xs, xis, rs), P)
    fn = ca.Function(spec.name, [ts, xs, xis, rs, P], out,
                     ["t", "x", "xi", "r", "p"], ["v", "xi_dot", "signals"])
    return fn, Layout(blocks)
