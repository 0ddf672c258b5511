"""CF-RABC re-derived independently: the command filters, the compensating signals and the
compensated error dynamics, against the synthesised law.

At random points the law's virtual controls ``α_i⁰``, its filter derivatives and its
compensating signals must equal the design's formulas evaluated here in NumPy (the module's
docstring, Farrell et al. 2009), and along the closed loop the derivative of each compensated
error ``z̄_i``, taken by *central finite differences* of the logged signal along ``ṡ``, must
equal the error dynamics the certificate's proof states:
``ż̄_i = −k_i z̄_i − (c_{i−1}/c_i) g_{i−1} z̄_{i−1} + g_i z̄_{i+1} + α_si + d_i − θ̃ᵀφ_i``
(plus ``g_n (u − u_d)`` at step n). Neither reference uses the law's graph or AD.
"""

import casadi as ca
import numpy as np
import pytest

from rabc import (
    CFRABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    StrictFeedbackSystem,
)
from rabc.model.deadzone import omega_hat, smooth_inverse
from rabc.model.projection import project, smoothness_order
from rabc.study import certification


def coupled_system(n):
    """Known dynamics and state-dependent couplings of either sign, θ in every step."""
    sign = [1.0, -1.0, 1.0, -1.0][:n]
    return StrictFeedbackSystem(
        n, lambda x, t: [[ca.sin(x[i] + x[0]), 0.3 * x[i] * ca.cos(t)] for i in range(n)],
        theta_min=[-1.0, 0.0], theta_max=[1.0, 2.0],
        deadzone=DeadZoneModel.known_slopes(1.5, 0.8, br_max=1.0, bl_min=-1.0),
        f=lambda x, t: [0.5 * ca.sin(x[i]) - 0.2 * x[0] * ca.cos(t) for i in range(n)],
        g=lambda x, t: [sign[i] * (1.5 + 0.5 * ca.cos(x[i] + 0.3 * t)) for i in range(n)])


SYSTEMS = {"certification case (n = 3)": certification.system,
           "coupled, n = 2": lambda: coupled_system(2),
           "coupled, n = 4": lambda: coupled_system(4)}


def spec(rng, n):
    return CFRABC(k=rng.uniform(2, 5, n), c=rng.uniform(0.5, 2, n), k_s=rng.uniform(0.5, 2, n),
                  Gamma=rng.uniform(0.5, 2, 2), gamma=rng.uniform(0.5, 2, n), M=1.0, eps=0.1,
                  delta=Delta(0.5, 1.0, 1.0), Theta_max=5.0, theta_hat0=[0.0, 1.0],
                  Theta_hat0=0.5, zeta=rng.uniform(0.8, 2.0, max(n - 1, 1)),
                  omega_n=rng.uniform(10, 40, max(n - 1, 1)), eta_hat0=[0.3, -0.3])


def fnum(expr_list):
    return np.array([float(ca.evalf(ca.SX(e))) if not isinstance(e, float) else e
                     for e in expr_list])


def reference_law(law, t, x, xi, r):
    """The design's formulas in NumPy: α⁰, the filters' and ξ's derivatives."""
    sysk, pr = law.system, law.params.defaults
    n, K = sysk.n, smoothness_order(sysk.n)
    st = {b.name: xi[b.slice] for b in law.states}
    theta_hat = np.array([project(v, lo, hi, w, K) for v, lo, hi, w in zip(
        st["vartheta"], pr["theta_min"], pr["theta_max"], pr["width_theta"], strict=True)])
    Theta_hat = np.array([project(v, lo, hi, w, K) for v, lo, hi, w in zip(
        st["kappa"], pr["Theta_min"], pr["Theta_max"], pr["width_Theta"], strict=True)])
    delta = pr["delta_a3"] / (pr["delta_a1"] * t**2 + pr["delta_a2"])
    phi = np.array([fnum(row) for row in sysk.regressors(list(x), t)])
    f = np.zeros(n) if sysk.known(list(x), t) is None else fnum(sysk.known(list(x), t))
    g = fnum(sysk.couplings(list(x), t))
    xc = np.concatenate([[r[0]], st["xc"]])
    xcd = np.concatenate([[r[1]], st["xc_dot"]])
    comp = np.concatenate([st["xi"], [0.0]])
    k, c, ks = pr["k"], pr["c"], pr["k_s"]
    zt = x - xc
    zb = zt - comp
    alpha = np.empty(n)
    for i in range(n):
        rob = ks[i] * zb[i] * Theta_hat[i] ** 2 / (
            ks[i] * zb[i] * np.tanh(zb[i] / delta[i]) * Theta_hat[i] + delta[i])
        cross = c[i - 1] / c[i] * g[i - 1] * zb[i - 1] if i else 0.0
        alpha[i] = (xcd[i] - f[i] - theta_hat @ phi[i] - k[i] * zt[i] - cross - rob) / g[i]
    om, ze = pr["omega_n"], pr["zeta"]
    e = xc[1:] - alpha[:-1]
    xcd_dot = -2 * ze * om * xcd[1:] - om**2 * e
    xi_dot = -k[:-1] * comp[:-1] + g[:-1] * comp[1:] + g[:-1] * e
    # the adaptation laws, driven by z̄: ϑ̇ = Γ Σ c_i φ_i z̄_i, κ̇ = γ c |z̄|, η̇ = c_n M Aᵀω̂ g_n z̄_n
    eta_hat = np.array([project(v, lo, hi, w, K) for v, lo, hi, w in zip(
        st["eta"], sysk.deadzone.eta_min, sysk.deadzone.eta_max, pr["width_eta"], strict=True)])
    v = float(smooth_inverse(alpha[-1], sysk.deadzone.A @ eta_hat + sysk.deadzone.a,
                             pr["eps"][0]))
    reg = sysk.deadzone.A.T @ fnum(omega_hat(v, pr["eps"][0]))
    rates = {"vartheta": pr["Gamma"] * (phi.T @ (c * zb)), "kappa": pr["gamma"] * c * np.abs(zb),
             "eta": c[-1] * pr["M"] * reg * g[-1] * zb[-1]}
    return alpha, xcd[1:], xcd_dot, xi_dot, rates, v


@pytest.mark.parametrize("which", list(SYSTEMS))
def test_filters_and_compensating_signals_match_the_design(which):
    rng = np.random.default_rng(7)
    sysk = SYSTEMS[which]()
    n = sysk.n
    law = spec(rng, n).synthesize(sysk)
    for _ in range(5):
        t = rng.uniform(0, 3)
        x, r = rng.uniform(-1, 1, n), rng.uniform(-1, 1, n + 1)
        xi = law.xi0 + rng.uniform(-0.5, 0.5, law.n_states)
        alpha, xc_dot, xcd_dot, xi_dot, rates, v = reference_law(law, t, x, xi, r)
        out = law.evaluate(t, x, xi, r)
        got = np.array([out[f"alpha{i + 1}"] for i in range(n - 1)] + [out["u_d"]])
        np.testing.assert_allclose(got, alpha, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out["v"], v, rtol=1e-12)
        xd = out["xi_dot"]
        for block, want in (("xc", xc_dot), ("xc_dot", xcd_dot), ("xi", xi_dot), *rates.items()):
            np.testing.assert_allclose(xd[law.states[block].slice], want, rtol=1e-12,
                                       atol=1e-11, err_msg=block)


@pytest.mark.parametrize("which", list(SYSTEMS))
def test_compensated_error_dynamics_by_finite_differences(which):
    rng = np.random.default_rng(11)
    sysk = SYSTEMS[which]()
    n = sysk.n
    law = spec(rng, n).synthesize(sysk)
    theta = np.array([0.4, 1.3])
    plant = Plant(sysk, theta=theta, deadzone=DeadZone(1.5, 0.8, 0.4, -0.2), x0=[0.0] * n,
                  disturbance=lambda x, t, cst: [0.2 * ca.sin(t + i) for i in range(n)])
    loop = ClosedLoop(plant, law, Reference(lambda t: 0.5 * ca.sin(t)))
    P = loop.pack()
    names = loop.signal_names
    pr = law.params.defaults
    c, k = pr["c"], pr["k"]

    def sig(t, s):
        return dict(zip(names, np.asarray(loop.signals_fn(t, s, P)).ravel(), strict=True))

    for _ in range(4):
        t = rng.uniform(0.2, 3)
        s = np.concatenate([rng.uniform(-1, 1, n), law.xi0 + rng.uniform(-0.3, 0.3,
                                                                           law.n_states)])
        sd = np.asarray(loop.rhs(t, s, P)).ravel()
        h = 1e-6
        up, dn, here = sig(t + h, s + h * sd), sig(t - h, s - h * sd), sig(t, s)
        zb = np.array([here[f"zbar{i + 1}"] for i in range(n)])
        fd = np.array([(up[f"zbar{i + 1}"] - dn[f"zbar{i + 1}"]) / (2 * h) for i in range(n)])
        g = fnum(sysk.couplings(list(s[:n]), t))
        phi = np.array([fnum(row) for row in sysk.regressors(list(s[:n]), t)])
        th_hat = np.array([here[f"theta_hat[{j}]"] for j in range(2)])
        want = np.empty(n)
        for i in range(n):
            Th, dl, ks = here[f"Theta_hat[{i}]"], here[f"delta{i + 1}"], pr["k_s"][i]
            rob = -ks * zb[i] * Th**2 / (ks * zb[i] * np.tanh(zb[i] / dl) * Th + dl)
            want[i] = (-k[i] * zb[i] + rob + here[f"d{i + 1}"] - (th_hat - theta) @ phi[i]
                       - (c[i - 1] / c[i] * g[i - 1] * zb[i - 1] if i else 0.0)
                       + (g[i] * zb[i + 1] if i + 1 < n else g[i] * (here["u"] - here["u_d"])))
        scale = 1.0 + np.abs(want)
        np.testing.assert_allclose(fd / scale, want / scale, atol=2e-6)
