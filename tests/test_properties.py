"""Property-based tests (Hypothesis) over random valid parameters and random systems.

Example counts are bounded so that the file runs in seconds.
"""

import math

import casadi as ca
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, example, given, settings
from hypothesis import strategies as st

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    Result,
    SimOptions,
    StrictFeedbackSystem,
    certify,
    lemma1_bound,
    omega_hat,
    phi_l,
    project,
    smooth_inverse,
)
from rabc.model.projection import projection_integral, smoothness_order

EPS = np.finfo(float).eps
FAST = settings(max_examples=40, deadline=None)
SLOW = settings(max_examples=8, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture])


def reals(lo, hi):
    return st.floats(lo, hi, allow_nan=False, allow_infinity=False)


deadzones = st.builds(DeadZone, mr=reals(0.1, 10), ml=reals(0.1, 10), br=reals(0, 5),
                      bl=reals(-5, 0))


# -- dead-zone ------------------------------------------------------------------------------
@FAST
@given(dz=deadzones, v=st.lists(reals(-50, 50), min_size=1, max_size=20))
def test_deadzone_is_its_linear_parameterisation(dz, v):
    # u = θ_dᵀ ω(v), ω = [χ_r v, -χ_r, χ_l v, -χ_l] (5), (6)
    v = np.array(v)
    chi_r, chi_l = (v > dz.br).astype(float), (v < dz.bl).astype(float)
    omega = np.vstack([chi_r * v, -chi_r, chi_l * v, -chi_l])
    u = dz(v)
    scale = 1 + np.abs(v) * max(dz.mr, dz.ml) + dz.mr * dz.br - dz.ml * dz.bl
    assert np.all(np.abs(u - dz.theta_d @ omega) <= 8 * EPS * scale)
    assert np.all(u[(v >= dz.bl) & (v <= dz.br)] == 0.0)


@FAST
@given(dz=deadzones, v1=reals(-50, 50), v2=reals(-50, 50))
def test_deadzone_is_nondecreasing(dz, v1, v2):
    lo, hi = sorted((v1, v2))
    assert dz(lo) <= dz(hi)


@FAST
@given(dz=deadzones, eps=reals(1e-3, 1.0), v=st.lists(reals(-50, 50), min_size=1, max_size=20))
def test_lemma1_bounds_the_smoothing_error(dz, eps, v):
    # |d_ω| = |DZ(v) - θ_dᵀ ω̂(v)| <= bound (12)
    v = np.array(v)
    d_omega = dz(v) - dz.theta_d @ np.vstack(omega_hat(v, eps))
    scale = 1 + np.abs(v) * max(dz.mr, dz.ml) + dz.mr * dz.br - dz.ml * dz.bl
    assert np.all(np.abs(d_omega) <= lemma1_bound(v, dz, eps) + 8 * EPS * scale)


@FAST
@given(dz=deadzones, eps=reals(1e-3, 1.0), u_d=reals(-50, 50))
def test_inverse_is_exact_up_to_the_indicator_tail(dz, eps, u_d):
    # with the true θ_d: v = A Φ_r(u_d) + B Φ_l(u_d), A = u_d/m_r + b_r, B = u_d/m_l + b_l, so on
    # the branch v >= b_r (u_d > 0) DZ(v) - u_d = -m_r (A - B) Φ_l(u_d), and the mirror image
    A, B = u_d / dz.mr + dz.br, u_d / dz.ml + dz.bl
    v = float(smooth_inverse(u_d, dz.theta_d, eps))
    err = float(dz(v)) - u_d
    scale = (1 + abs(u_d)) * max(dz.mr, dz.ml, 1 / dz.mr, 1 / dz.ml) * (1 + dz.br - dz.bl)
    tail = float(phi_l(abs(u_d), eps))
    if u_d > 0 and v >= dz.br:
        assert abs(err + dz.mr * (A - B) * tail) <= 64 * EPS * scale
    elif u_d < 0 and v <= dz.bl:
        assert abs(err - dz.ml * (A - B) * tail) <= 64 * EPS * scale
    # the branch is reached as soon as the tail is small next to u_d
    if abs(u_d) > 0 and abs(A - B) * tail * max(dz.mr, dz.ml) < abs(u_d) / 2:
        assert (v >= dz.br) if u_d > 0 else (v <= dz.bl)
    # hence the error vanishes like e^{-2|u_d|/ε}
    assert abs(err) <= max(dz.mr, dz.ml) * abs(A - B) * tail + 64 * EPS * scale or \
        abs(u_d) < 25 * eps


# -- projection --------------------------------------------------------------------------------
boxes = st.tuples(reals(-10, 10), reals(0, 10), reals(1e-3, 5)).map(
    lambda b: (b[0], b[0] + b[1], b[2]))


@FAST
@given(box=boxes, K=st.integers(1, 3), s=st.lists(reals(-100, 100), min_size=2, max_size=20))
def test_projection_invariants(box, K, s):
    lo, hi, w = box
    s = np.sort(np.array(s))
    pi = project(s, lo, hi, w, K)
    inside = (s >= lo) & (s <= hi)
    assert np.all(pi[inside] == s[inside])  # identity on the box
    assert np.all((pi >= lo - w) & (pi <= hi + w))  # never leaves the widened box
    assert np.all(np.diff(pi) >= 0)  # nondecreasing


@settings(max_examples=20, deadline=None)
@given(box=boxes, n=st.integers(1, 5), r=reals(1e-4, 1e-3))
def test_projection_is_smooth_at_the_joins(box, n, r):
    # π is C^{2K+2} at the joins: just outside, g(ρ) = ρ - ρ^{2K+3}/(2K+3) + …, so the k-th
    # derivative differs from its value inside by about (2K+3)!/((2K+3-k)! (2K+3)) ρ^{2K+3-k}
    # in units of w^{1-k}; twice that is allowed
    lo, hi, w = box
    K = smoothness_order(n)
    sym = ca.SX.sym("s")
    expr, derivs = project(sym, lo, hi, w, K), []
    for _ in range(2 * K + 2):
        expr = ca.jacobian(expr, sym)
        derivs.append(expr)
    f = ca.Function("d", [sym], derivs)
    for join, sign in ((hi, 1.0), (lo, -1.0)):
        inside = [float(d) for d in f(join - sign * r * w)]
        outside = [float(d) for d in f(join + sign * r * w)]
        m = 2 * K + 3
        for k, (a, b) in enumerate(zip(inside, outside, strict=True), start=1):
            allowed = 2 * math.factorial(m) / (math.factorial(m - k) * m) * r ** (m - k)
            assert abs(a - b) * w ** (k - 1) <= allowed + 1e-9, (k, a, b)


@FAST
@given(box=boxes, K=st.integers(1, 3), f_truth=reals(0, 1), s=reals(-30, 30))
def test_projection_integral(box, K, f_truth, s):
    # ∫_θ^s (π - θ) >= 0 for θ in the box, and its derivative in s is π(s) - θ (23)
    lo, hi, w = box
    truth = lo + f_truth * (hi - lo)
    s = truth + s * max(w, hi - lo)
    value = projection_integral(s, truth, lo, hi, w, K)[0]
    assert value >= -8 * EPS * (1 + (s - truth) ** 2)
    h = 1e-4 * w
    assume(all(abs(s - c) > 2 * h for c in (lo, hi)))  # the difference quotient needs smoothness
    fd = (projection_integral(s + h, truth, lo, hi, w, K)[0]
          - projection_integral(s - h, truth, lo, hi, w, K)[0]) / (2 * h)
    exact = float(project(s, lo, hi, w, K)) - truth
    # central difference: O(h² max|π''|) with |π''| <~ 1/w; rounding O(eps |V| / h)
    assert abs(fd - exact) <= h**2 / w + 1e3 * EPS * (1 + abs(value)) / h


# -- AD derivatives of the virtual controls against finite differences -----------------------
@st.composite
def random_systems(draw, max_order=5):
    n = draw(st.integers(1, max_order))
    p = draw(st.integers(1, 2))
    a = np.array(draw(st.lists(reals(-2, 2), min_size=3 * n * p, max_size=3 * n * p)))
    a = a.reshape(n, p, 3)

    def phi(x, t):
        rows = []
        for i in range(n):
            rows.append([a[i, m, 0] * ca.tanh(x[i]) + a[i, m, 1] * ca.sin(x[0] + t)
                         + a[i, m, 2] * x[i] * x[0] / (1 + x[0] ** 2) for m in range(p)])
        return rows

    system = StrictFeedbackSystem(n, phi, [0.0] * p, [2.0] * p,
                                  DeadZoneModel.known_slopes(1.0, 1.0))
    spec = RABC(k=draw(reals(1, 5)), c=draw(reals(0.5, 2)), k_s=draw(reals(0.5, 2)),
                Gamma=draw(reals(0.5, 5)), gamma=draw(reals(0.5, 5)),
                delta=Delta(draw(reals(1, 10)), 1.0, 1.0), Theta_max=10.0)
    return system, spec


@settings(max_examples=12, deadline=None)
@given(sysspec=random_systems(), data=st.data())
def test_partial_derivatives_of_the_virtual_controls(sysspec, data):
    system, spec = sysspec
    n = system.n
    law = spec.synthesize(system)
    t = data.draw(reals(0, 2))
    x = np.array(data.draw(st.lists(reals(-1, 1), min_size=n, max_size=n)))
    xi = law.xi0 + np.array(data.draw(st.lists(reals(0, 0.5), min_size=law.n_states,
                                               max_size=law.n_states)))
    r = np.array(data.draw(st.lists(reals(-1, 1), min_size=n + 1, max_size=n + 1)))

    def alpha(xx):
        out = law.evaluate(t, xx, xi, r)
        return np.array([out[f"alpha{i}"] for i in range(1, n)])

    sig = law.evaluate(t, x, xi, r)
    def cd(j, h):
        e = np.zeros(n)
        e[j] = h
        return (alpha(x + e) - alpha(x - e)) / (2 * h)

    # Richardson-extrapolated central differences: truncation O(h⁴ |∂⁵α|), which is large for
    # high orders (the gains multiply), rounding O(eps |α| / h); h = 1e-5 keeps both far below
    # the tolerance
    h = 1e-5
    for j in range(n - 1):
        fd = (4 * cd(j, h / 2) - cd(j, h)) / 3
        for i in range(j + 1, n):  # α_i depends on x_1 … x_i
            ad = sig[f"dalpha{i}_dx{j + 1}"]
            scale = 1 + abs(ad) + abs(sig[f"alpha{i}"])
            assert abs(ad - fd[i - 1]) <= 1e-6 * scale, (n, i, j + 1, ad, fd[i - 1])


@settings(max_examples=10, deadline=None)
@given(sysspec=random_systems(), data=st.data())
def test_every_cancellation_of_the_proof_holds_at_random_states(sysspec, data):
    # V̇ by the chain rule on the closed loop equals -ZᵀΛZ + Σ c z (Δ - α_is2) + Σ Θ̃ c κ-rate at
    # any state: this fails if any partial derivative of any α_i were wrong
    system, spec = sysspec
    n = system.n
    plant = Plant(system, theta=[1.0] * system.p, deadzone=DeadZone(1.0, 1.0, 0.3, -0.2),
                  x0=[0.0] * n, disturbance=lambda x, t: [0.1 * ca.sin(t + i) for i in range(n)])
    loop = ClosedLoop(plant, spec.synthesize(system), Reference(lambda t: 0.5 * ca.sin(t)))
    t = data.draw(reals(0, 2))
    s = loop.initial_state() + np.array(data.draw(st.lists(
        reals(-0.5, 0.5), min_size=len(loop.state_names), max_size=len(loop.state_names))))
    # a random Θ enters the certificate as Θ_min: it uses Θ_i = max(sup|Δ_i|, Θ_min,i)
    Theta_min = np.array(data.draw(st.lists(reals(0, 5), min_size=n, max_size=n)))
    params = {"Theta_min": Theta_min}
    P = loop.pack(params)
    # a one-point "run" at that state, certified through the public pass; the interpreter
    # evaluates it (compiled=False: no C library is built for each random structure)
    sig = dict(zip(loop.state_names, s, strict=True))  # the states, then every signal
    sig.update(zip(loop.signal_names, loop.signals_on([t], s[:, None], P, compiled=False)[:, 0],
                   strict=True))
    res = Result(time=np.array([t]), signals={nm: np.array([v]) for nm, v in sig.items()},
                 params=loop.values(P), controller=loop.law.name,
                 state_labels=tuple(loop.state_names), options=SimOptions(compiled=False))
    cert = certify(loop, res)
    assert cert.applies
    Theta = cert.Theta
    assert np.array_equal(Theta, np.maximum(np.abs(cert.Delta[:, 0]), Theta_min))
    V_dot, scale = cert.V_dot[0], cert.scale[0]
    k, c, ks = (loop.law.params.defaults[nm] for nm in ("k", "c", "k_s"))
    z = np.array([sig[f"z{i + 1}"] for i in range(n)])
    Th = np.array([sig[f"Theta_hat[{i}]"] for i in range(n)])
    dl = np.array([sig[f"delta{i + 1}"] for i in range(n)])
    ZLZ = np.sum(k * c * z**2) - np.sum(c[:-1] * z[:-1] * z[1:])
    robust = ks * z * Th**2 / (ks * z * np.tanh(z / dl) * Th + dl)
    rate = np.where(np.arange(n) <= n - 3, z * np.tanh(z / dl), np.abs(z))
    identity = -ZLZ + np.sum(c * z * (cert.Delta[:, 0] - robust)) + np.sum((Th - Theta) * c * rate)
    assert abs(V_dot - identity) <= 64 * EPS * scale, (n, V_dot, identity, scale)
    # and the pointwise bound (57) then holds, since |Δ_i| <= Θ_i by construction
    assert V_dot <= cert.bound_57[0] + 64 * EPS * scale


# -- the certificate on random well-posed low-order systems ----------------------------------
def _low_order_loop(n):
    system = StrictFeedbackSystem(
        n, lambda x, t: [[ca.tanh(x[i]), ca.sin(x[0]) * 0.5] for i in range(n)],
        [0.0, 0.0], [2.0, 2.0], DeadZoneModel.known_slopes(1.0, 1.0))
    plant = Plant(system, theta=[1.0, 1.0], deadzone=DeadZone(1.0, 1.0, 0.5, -0.5),
                  x0=[0.0] * n, disturbance=lambda x, t, c: [c["A"] * ca.sin(c["w"] * t)] * n,
                  constants={"A": 0.2, "w": 1.0})
    spec = RABC(k=5.0, c=1.0, k_s=1.0, Gamma=1.0, gamma=1.0, M=1.0, eps=0.05,
                delta=Delta(1.0, 1.0, 1.0), Theta_max=100.0)
    return ClosedLoop(plant, spec.synthesize(system), Reference(lambda t: 0.5 * ca.sin(t)))


LOOPS = {}


def low_order_loop(n):
    if n not in LOOPS:
        LOOPS[n] = _low_order_loop(n)
    return LOOPS[n]


@SLOW
@given(n=st.integers(1, 2), theta=st.lists(reals(0, 2), min_size=2, max_size=2),
       br=reals(0, 1), bl=reals(-1, 0), A=reals(0, 1), w=reals(0.2, 3), k=reals(2, 10),
       c=reals(0.5, 2), k_s=reals(0.5, 2), a3=reals(0.05, 5), rates=reals(0.5, 5))
# a subnormal dead band: the η̂ law's identity then differs by the smallest subnormal
@example(n=2, theta=[0.0, 0.0], br=5e-324, bl=0.0, A=0.0, w=1.0, k=2.0, c=1.0, k_s=1.0,
         a3=1.0, rates=3.0)
def test_certificate_holds_on_random_well_posed_systems(n, theta, br, bl, A, w, k, c, k_s, a3,
                                                        rates):
    loop = low_order_loop(n)
    params = {"theta": theta, "br": br, "bl": bl, "A": A, "w": w, "k": k, "c": c, "k_s": k_s,
              "delta_a3": a3, "Gamma": rates, "gamma": rates, "M": rates}
    res = loop.simulate(2.0, params=params)
    assert res.success, res.message
    cert = certify(loop, res)
    assert cert.ok, cert.message
    assert np.all(cert.margin_57 >= -cert.tol_57)


@pytest.mark.parametrize("n", [1, 2])
def test_random_system_certificates_are_not_vacuous(n):
    # the same check is tight somewhere: with a small δ the worst margin of (57) is a small
    # fraction of the terms it weighs
    loop = low_order_loop(n)
    res = loop.simulate(2.0, params={"delta_a3": 0.05})
    cert = certify(loop, res)
    assert cert.ok
    assert np.min(cert.margin_57 / cert.scale) < 0.5
