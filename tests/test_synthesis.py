"""The RABC recursion (28)–(52) re-derived numerically, step by step, by finite differences.

For random systems of order 1–4 and random points, every virtual control ``α_i`` of the
synthesised controller must equal the formula (43) evaluated with *central finite differences*
of the previous virtual control, with the tuning function ``τ_i`` and correction ``ρ_i`` of §6
assembled here from those differences. This checks the AD derivatives and the recursion
together against an independent reference.
"""

import casadi as ca
import numpy as np
import pytest

from rabc import RABC, DeadZoneModel, Delta, StrictFeedbackSystem
from rabc.model.deadzone import smooth_inverse
from rabc.model.projection import project, smoothness_order

VT_LO, VT_HI = [-1.2, -0.05], [1.2, 2.05]


FORMS = ["paper", "constant g", "state-dependent g"]


def random_system(rng, n, form="paper"):
    """A random system of order n; ``form`` adds random known dynamics f_i and couplings g_i
    (constant, or depending on x̄_i and t, of either sign)."""
    p = 2
    a = rng.uniform(0.5, 1.5, size=(n, 3))
    b = rng.uniform(0.5, 1.5, size=(n, 4))
    sign = rng.choice([-1.0, 1.0], size=n)

    def phi(x, t):
        rows = []
        for i in range(n):
            rows.append([ca.sin(a[i, 0] * x[i] + a[i, 1] * x[0]),
                         x[i] * ca.cos(a[i, 2] * t) + 0.3 * x[0] ** 2])
        return rows

    def f(x, t):  # f_i of x̄_i and t
        return [b[i, 0] * ca.sin(b[i, 1] * x[i] + x[0]) - b[i, 2] * x[i] * ca.cos(t)
                for i in range(n)]

    def g(x, t):
        if form == "constant g":
            return [sign[i] * (1 + b[i, 3]) for i in range(n)]
        return [sign[i] * (1.5 + 0.5 * ca.cos(b[i, 3] * x[i] + x[0]) + 0.2 * ca.sin(t))
                for i in range(n)]

    model = {} if form == "paper" else {"f": f, "g": g}
    return StrictFeedbackSystem(n, phi, theta_min=[-1.0, 0.0], theta_max=[1.0, 2.0],
                                deadzone=DeadZoneModel.known_slopes(1.0, 1.0), **model), p


def random_spec(rng, n, p):
    return RABC(
        k=rng.uniform(1, 4, n), c=rng.uniform(0.5, 2, n), k_s=rng.uniform(0.5, 2, n),
        Gamma=rng.uniform(0.5, 2, p), gamma=rng.uniform(0.5, 2, n), M=1.0, eps=0.1,
        delta=[Delta(rng.uniform(0.8, 2.0), rng.uniform(0.5, 1.5), rng.uniform(0.5, 1.5))
               for _ in range(n)],
        Theta_min=0.0, Theta_max=5.0, theta_hat0=[0.0, 1.0], Theta_hat0=1.0,
    )


class Evaluator:
    def __init__(self, law):
        self.law = law
        self.P = law.params.pack()
        self.names = law.signal_names
        self.n = law.system.n

    def signals(self, t, x, xi, r):
        _, _, sig = self.law.function(t, x, xi, r, self.P)
        return dict(zip(self.names, np.asarray(sig).ravel(), strict=True))

    def alpha(self, i, t, x, xi, r):
        """α_i (α_0 = y_d, α_n = u_d)."""
        if i == 0:
            return r[0]
        s = self.signals(t, x, xi, r)
        return s["u_d"] if i == self.n else s[f"alpha{i}"]


@pytest.mark.parametrize("form", FORMS)
@pytest.mark.parametrize("n", [1, 2, 3, 4])
@pytest.mark.parametrize("seed", [0, 1])
def test_virtual_controls_match_finite_difference_recursion(n, seed, form):
    rng = np.random.default_rng(100 * n + seed)
    system, p = random_system(rng, n, form)
    spec = random_spec(rng, n, p)
    law = spec.synthesize(system)
    ev = Evaluator(law)
    k, c, ks = (np.asarray(spec.k), np.asarray(spec.c), np.asarray(spec.k_s))
    Gam, gam = np.asarray(spec.Gamma), np.asarray(spec.gamma)

    t = rng.uniform(0.2, 2.0)
    x = rng.uniform(-0.8, 0.8, n)
    r = rng.uniform(-0.8, 0.8, n + 1)
    vt = rng.uniform(VT_LO, VT_HI)  # sometimes outside the box: π acts
    ka = rng.uniform(0.0, 5.0, n)
    q = law.n_states - p - n
    xi = np.concatenate([vt, ka, np.zeros(q)])
    sig = ev.signals(t, x, xi, r)
    theta_hat = np.array([sig[f"theta_hat[{m}]"] for m in range(p)])
    Theta_hat = np.array([sig[f"Theta_hat[{i}]"] for i in range(n)])
    phi = np.array([[float(e) for e in row] for row in system.regressors(list(x), t)])
    known = system.known(list(x), t)
    f = np.zeros(n) if known is None else np.array([float(e) for e in known])
    g = np.array([float(e) for e in system.couplings(list(x), t)])
    delta = [d(t) for d in spec.delta]

    h = 1e-5

    def fd(i, direction):
        """Central difference of α_i along ``direction`` = (dt, dx, dxi, dr)."""
        dt, dx, dxi, dr = direction
        size = np.sqrt(dt**2 + dx @ dx + dxi @ dxi + dr @ dr)
        hh = h / max(1.0, size)  # a step of length h in the state space

        def at(s):
            return ev.alpha(i, t + s * dt, x + s * dx, xi + s * dxi, r + s * dr)

        # fourth-order central stencil
        return (-at(2 * hh) + 8 * at(hh) - 8 * at(-hh) + at(-2 * hh)) / (12 * hh)

    def unit(group, j):
        d = [0.0, np.zeros(n), np.zeros(law.n_states), np.zeros(n + 1)]
        d[group] = d[group].copy()
        d[group][j] = 1.0
        return d

    z, w, dalpha_dvt, kappa_dot = [], [], [], []
    tau = np.zeros(p)
    for i in range(1, n + 1):  # the paper's step i
        a_prev = ev.alpha(i - 1, t, x, xi, r)
        zi = x[i - 1] - a_prev
        assert zi == pytest.approx(sig[f"z{i}"], abs=1e-9)
        g_x = np.array([fd(i - 1, unit(1, j)) for j in range(i - 1)])
        wi = phi[i - 1] - (g_x @ phi[: i - 1] if i > 1 else 0.0)
        tau = tau + c[i - 1] * wi * zi
        # the calculable flow: t -> 1, x_j -> f_j + g_j x_{j+1} + θ̂ᵀφ_j, ϑ -> Γ τ_i,
        # κ_j -> κ̇_j, r_k -> r_{k+1}
        dx = np.zeros(n)
        for j in range(i - 1):
            dx[j] = f[j] + g[j] * x[j + 1] + theta_hat @ phi[j]
        dxi = np.zeros(law.n_states)
        dxi[:p] = Gam * tau
        dxi[p:p + i - 1] = kappa_dot
        dr = np.append(r[1:], 0.0)
        adot_c = fd(i - 1, (1.0, dx, dxi, dr))
        g_vt = np.array([fd(i - 1, unit(2, m)) for m in range(p)])
        rho = sum(c[kk - 1] * z[kk - 1] * dalpha_dvt[kk - 1] @ (Gam * wi)
                  for kk in range(2, i))
        Th, dl = Theta_hat[i - 1], delta[i - 1]
        robust = ks[i - 1] * zi * Th**2 / (ks[i - 1] * zi * np.tanh(zi / dl) * Th + dl)
        expected = (adot_c - f[i - 1] - theta_hat @ phi[i - 1] - k[i - 1] * zi - robust
                    + rho) / g[i - 1]  # (43), divided by the coupling
        got = ev.alpha(i, t, x, xi, r)
        scale = max(1.0, abs(adot_c), abs(got))
        assert got == pytest.approx(expected, abs=1e-6 * scale), f"α_{i} of n = {n}"
        for j in range(i - 1):
            assert sig[f"dalpha{i - 1}_dx{j + 1}"] == pytest.approx(g_x[j], abs=1e-6 * scale)
        kd = zi * np.tanh(zi / dl) if i <= n - 2 else abs(zi)
        kappa_dot.append(gam[i - 1] * c[i - 1] * kd)
        z.append(zi)
        w.append(wi)
        dalpha_dvt.append(g_vt)

    # adaptation laws (50)-(51)
    _, xi_dot, _ = law.function(t, x, xi, r, ev.P)
    xi_dot = np.asarray(xi_dot).ravel()
    np.testing.assert_allclose(xi_dot[:p], Gam * tau, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(xi_dot[p:p + n], kappa_dot, rtol=1e-9, atol=1e-12)
    # (52): the dead-zone law carries the input gain g_n
    reg = np.array([sig[f"omega_reg[{j}]"] for j in range(q)])
    np.testing.assert_allclose(xi_dot[p + n:], c[-1] * reg * g[-1] * z[-1], rtol=1e-9,
                               atol=1e-12)


def test_variants_drop_what_they_should():
    rng = np.random.default_rng(7)
    system, p = random_system(rng, 2)
    spec = random_spec(rng, 2, p)
    rabc, abc, rabc1 = (spec.synthesize(system), spec.with_(robust=False).synthesize(system),
                        spec.with_(compensate_deadzone=False).synthesize(system))
    assert [law.name for law in (rabc, abc, rabc1)] == ["rabc", "abc", "rabc1"]
    assert rabc.n_states == p + 2 + 2
    assert abc.n_states == p + 2 and not any(s.startswith("Theta_hat") for s in abc.signal_names)
    assert rabc1.n_states == p + 2 and "eta_hat[0]" not in rabc1.signal_names
    # RABC1 sends v = u_d
    out = rabc1.evaluate(0.3, [0.1, -0.2], r=[0.2, 0.1, 0.0])
    assert out["v"] == pytest.approx(out["u_d"])
    assert rabc.certificate_applies
    assert not abc.certificate_applies and not rabc1.certificate_applies


def test_graph_grows_by_a_bounded_factor_per_order():
    """No swell: the expanded controller's instruction count grows geometrically with a small
    ratio, not with the number of variables."""
    counts = []
    for n in range(1, 7):
        system = StrictFeedbackSystem(
            n, lambda x, t, n=n: [[ca.sin(x[i])] for i in range(n)], [0.0], [2.0],
            DeadZoneModel.known_slopes(1.0, 1.0))
        law = RABC(k=2.0, Theta_max=5.0, theta_hat0=1.0).synthesize(system)
        counts.append(law.function.expand().n_instructions())
    ratios = np.array(counts[1:]) / np.array(counts[:-1])
    assert np.all(ratios[2:] < 4.0), counts


@pytest.mark.parametrize("n", [2, 3])
def test_inverse_and_projections_match_the_design(n):
    # v = DI(u_d) (9) with θ̂_d = A η̂ + a, and each estimate the projection π of its raw state
    # into its own box (min, max in that order), at random points, some outside the boxes
    rng = np.random.default_rng(n)
    system = StrictFeedbackSystem(
        n, lambda x, t: [[ca.tanh(x[i]), 0.0] for i in range(n)], theta_min=[-1.0, 0.0],
        theta_max=[1.0, 2.0], deadzone=DeadZoneModel.known_slopes(1.5, 0.8, br_max=1.0,
                                                                    bl_min=-1.0))
    law = RABC(k=3.0, eps=0.1, theta_hat0=[0.0, 1.0], eta_hat0=[0.3, -0.3]).synthesize(system)
    pr, dzm, K = law.params.defaults, system.deadzone, smoothness_order(n)
    for _ in range(5):
        xi = law.xi0 + rng.uniform(-2.0, 2.0, law.n_states)
        out = law.evaluate(rng.uniform(0, 2), rng.uniform(-1, 1, n), xi,
                           rng.uniform(-1, 1, n + 1))
        for raw, est, box in (("vartheta", "theta_hat", "theta"), ("kappa", "Theta_hat", "Theta"),
                              ("eta", "eta_hat", "eta")):
            lo, hi = (dzm.eta_min, dzm.eta_max) if box == "eta" else (pr[f"{box}_min"],
                                                                      pr[f"{box}_max"])
            want = [project(s_, lo[j], hi[j], pr[f"width_{box}"][j], K)
                    for j, s_ in enumerate(xi[law.states[raw].slice])]
            got = [out[nm] for nm in law.signals[est].names]
            np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-14, err_msg=est)
        eta_hat = np.array([out[nm] for nm in law.signals["eta_hat"].names])
        v = smooth_inverse(out["u_d"], dzm.A @ eta_hat + dzm.a, pr["eps"][0])
        np.testing.assert_allclose(out["v"], float(v), rtol=1e-13)
