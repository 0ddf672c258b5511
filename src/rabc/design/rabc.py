"""Robust adaptive backstepping (RABC) for strict-feedback systems of any order (§6).

The recursion builds ``α_1 … α_{n-1}`` and ``u_d = α_n`` as one MX graph. Each step needs the
partial derivatives of the previous virtual control with respect to time, the states, the
reference derivatives and the adaptation states; they come from a single reverse-mode sweep
(``casadi.gradient``) over one stacked symbol, so the graph grows by a constant factor per
order instead of swelling with the number of variables.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from .. import _validate as V
from ..deadzone import smooth_inverse
from ..delta import Delta
from ..law import ControllerLaw
from ..params import ParamLayout
from ..projection import project, smoothness_order
from ..system import StrictFeedbackSystem
from .gains import gain_condition

__all__ = ["RABC", "ABC", "RABC1", "GainConditionWarning"]


class GainConditionWarning(UserWarning):
    """The gain condition (53) fails: Theorem 1 does not apply to these gains."""


Vec = float | Sequence[float] | np.ndarray


@dataclass(frozen=True)
class RABC:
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
        Robust gains ``k_si > 0``.
    Gamma : float or array (p)
        Diagonal of the adaptation rate ``Γ`` of ``θ̂`` (50).
    gamma : float or array (n)
        Rates ``γ_i`` of ``Θ̂_i`` (51).
    M : float or array (q)
        Diagonal of the dead-zone adaptation rate ``M`` (52).
    eps : float
        Width ``ε > 0`` of the smooth dead-zone inverse (3).
    delta : Delta or sequence of Delta (n)
        ``δ_i(t)`` of the robust terms (18).
    Theta_min, Theta_max : float or array (n)
        Prior box of the lumped-uncertainty bounds ``Θ`` (Assumption 3); ``Theta_min >= 0``.
    theta_hat0, Theta_hat0, eta_hat0 : float or array
        Initial estimates (inside their boxes).
    width_theta, width_Theta, width_eta : float or array
        Projection margins ``ε_i > 0`` (§4).
    robust : bool
        ``False`` drops the robust terms and ``Θ̂``: the ABC baseline.
    compensate_deadzone : bool
        ``False`` sends ``v = u_d`` with no inverse and no ``η̂``: the RABC1 baseline.
    tuning_correction : bool
        ``False`` leaves out ``ρ_i``; only for showing that the certificate then fails.
    strict : bool
        Raise instead of warn when the gain condition (53) fails.

    Examples
    --------
    >>> from rabc.paper import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> law.state_names
    ['vartheta[0]', 'kappa[0]', 'kappa[1]', 'eta[0]', 'eta[1]']
    """

    k: Vec
    c: Vec = 1.0
    k_s: Vec = 1.0
    Gamma: Vec = 1.0
    gamma: Vec = 1.0
    M: Vec = 1.0
    eps: float = 0.01
    delta: Delta | Sequence[Delta] = field(default_factory=Delta)
    Theta_min: Vec = 0.0
    Theta_max: Vec = 10.0
    theta_hat0: Vec | None = None
    Theta_hat0: Vec = 0.0
    eta_hat0: Vec = 0.0
    width_theta: Vec = 0.1
    width_Theta: Vec = 0.1
    width_eta: Vec = 0.1
    robust: bool = True
    compensate_deadzone: bool = True
    tuning_correction: bool = True
    strict: bool = False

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
            raise ValueError(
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
        params.add("Gamma", V.positive_vector("Gamma", self.Gamma, p), "positive")
        params.add("theta_min", system.theta_min)
        params.add("theta_max", system.theta_max)
        params.add("width_theta", V.positive_vector("width_theta", self.width_theta, p),
                   "positive")
        theta0 = (0.5 * (system.theta_min + system.theta_max) if self.theta_hat0 is None
                  else V.vector("theta_hat0", self.theta_hat0, p))
        _inside("theta_hat0", theta0, system.theta_min, system.theta_max)
        xi0 = [theta0]
        names = [f"vartheta[{j}]" for j in range(p)]  # raw states; θ̂ = π(ϑ) is a signal
        if self.robust:
            params.add("k_s", V.positive_vector("k_s", self.k_s, n), "positive")
            params.add("gamma", V.positive_vector("gamma", self.gamma, n), "positive")
            lo, hi = V.box("Theta", self.Theta_min, self.Theta_max, n)
            bad = np.flatnonzero(lo < 0)
            if bad.size:
                raise ValueError(f"Theta_min[{bad[0]}] must be >= 0 (Θ bounds a magnitude), "
                                 f"got {lo[bad[0]]:g}")
            params.add("Theta_min", lo)
            params.add("Theta_max", hi)
            params.add("width_Theta", V.positive_vector("width_Theta", self.width_Theta, n),
                       "positive")
            deltas = ([self.delta] * n if isinstance(self.delta, Delta) else list(self.delta))
            if len(deltas) != n or not all(isinstance(d, Delta) for d in deltas):
                raise ValueError(f"delta must be a Delta or a sequence of n = {n} Delta")
            params.add("delta_a3", [d.a3 for d in deltas], "positive")
            params.add("delta_a1", [d.a1 for d in deltas], "positive")
            params.add("delta_a2", [d.a2 for d in deltas], "positive")
            Th0 = V.vector("Theta_hat0", self.Theta_hat0, n)
            _inside("Theta_hat0", Th0, lo, hi)
            xi0.append(Th0)
            names += [f"kappa[{i}]" for i in range(n)]
        if comp:
            params.add("M", V.positive_vector("M", self.M, q), "positive")
            params.add("eps", V.positive("eps", self.eps), "positive")
            eta0 = V.vector("eta_hat0", self.eta_hat0, q)
            if dzm.eta_min is not None:
                params.add("eta_min", dzm.eta_min)
                params.add("eta_max", dzm.eta_max)
                params.add("width_eta", V.positive_vector("width_eta", self.width_eta, q),
                           "positive")
                _inside("eta_hat0", eta0, dzm.eta_min, dzm.eta_max)
            xi0.append(eta0)
            names += [f"eta[{j}]" for j in range(q)]

        gc = gain_condition(params.defaults["k"], params.defaults["c"])
        if not gc.ok:
            if self.strict:
                raise ValueError(gc.message())
            warnings.warn(gc.message(), GainConditionWarning, stacklevel=2)

        fn, signal_names = _build(system, self, params, n, p, q, nk, comp)
        return ControllerLaw(
            name=self.name,
            system=system,
            function=fn,
            state_names=names,
            xi0=np.concatenate(xi0),
            params=params,
            signal_names=signal_names,
            certificate=self.robust and comp and self.tuning_correction,
            info={"gain_condition": gc},
            spec=self,
        )


def ABC(**kwargs) -> RABC:
    """The ABC baseline: RABC without the robust terms (no ``Θ̂``)."""
    return RABC(robust=False, **kwargs)


def RABC1(**kwargs) -> RABC:
    """The RABC1 baseline: RABC without dead-zone compensation (``v = u_d``, no ``η̂``)."""
    return RABC(compensate_deadzone=False, **kwargs)


def _inside(name: str, value: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
    bad = np.flatnonzero((value < lo) | (value > hi))
    if bad.size:
        i = int(bad[0])
        raise ValueError(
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
    phi = system.regressors(x, t)  # n rows of p
    c, k = pr["c"], pr["k"]
    if nk:
        Theta_hat = [project(ka[i], pr["Theta_min"][i], pr["Theta_max"][i],
                             pr["width_Theta"][i], K) for i in range(n)]
        delta = [Delta.symbolic(t, pr["delta_a3"][i], pr["delta_a1"][i], pr["delta_a2"][i])
                 for i in range(n)]

    def dot(a, b):
        return sum((ai * bi for ai, bi in zip(a, b)), ca.MX(0))

    z, alpha, w_reg, kappa_dot, dalpha_dvt = [], [], [], [], []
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
        adot_c += dot(g_x, [x[j + 1] + dot(theta_hat, phi[j]) for j in range(i)])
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
            if i <= n - 3:  # smooth Θ̂ law where α_{i+1} is differentiated again [resolved]
                kappa_dot.append(pr["gamma"][i] * c[i] * zi * ca.tanh(zi / dl))
            else:
                kappa_dot.append(pr["gamma"][i] * c[i] * ca.fabs(zi))  # (51)
        z.append(zi)
        w_reg.append(wi)
        dalpha_dvt.append(g_vt)
        dalpha_dx.append(g_x)
        alpha.append(a_i)
        alpha_prev = a_i

    u_d = alpha[-1]  # (48)
    vt_dot = [Gam[m] * tau[m] for m in range(p)]  # (50)
    sig_names = [f"z{i + 1}" for i in range(n)] + [f"alpha{i + 1}" for i in range(n - 1)]
    sig = list(z) + alpha[:-1]
    sig_names += ["u_d"] + [f"theta_hat[{j}]" for j in range(p)]
    sig += [u_d] + theta_hat
    if nk:
        sig_names += [f"Theta_hat[{i}]" for i in range(n)] + [f"delta{i + 1}" for i in range(n)]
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
        eta_dot = [c[n - 1] * pr["M"][j] * reg[j] * z[-1] for j in range(q)]  # (52)
        sig_names += [f"eta_hat[{j}]" for j in range(q)] + [f"theta_d_hat[{j}]" for j in range(4)]
        sig += eta_hat + [ca.MX(e) for e in thd_hat]
        sig_names += [f"omega_reg[{j}]" for j in range(q)]
        sig += reg
    else:
        v = u_d
    # what the certificate needs: the regressors w_i and ∂α_{i-1}/∂x_j
    for i in range(n):
        for m in range(p):
            sig_names.append(f"w{i + 1}[{m}]")
            sig.append(w_reg[i][m])
        for j in range(i):
            sig_names.append(f"dalpha{i}_dx{j + 1}")
            sig.append(dalpha_dx[i][j])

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
    return fn, sig_names
