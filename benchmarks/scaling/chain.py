"""Order scaling n = 1 … 8 on a chain plant, and a naive symbolic reference beside it.

The chain plant (known-slope dead-zone, one unknown parameter per step)::

    ẋ_i = x_{i+1} + θ_i sin(x_i),   i < n;      ẋ_n = DZ(v) + θ_n sin(x_n) + d(t)

with ``θ_i = 0.05`` (prior box [-1, 1]), ``d = 0.02 sin t``, dead-zone breakpoints ±0.1 (slopes
1, known), tracking ``y_d = 0.2 sin(0.5 t)``. Gains ``k_i = 1``, ``c_i = 1``, ``Γ = 0.01``,
``γ = 1``, ``M = 10``, ``ε = 0.1``, ``δ = 5000/(t² + 1)``, ``Θ ∈ [0, 5]``. The initial state lies
on the backstepping manifold (``z(0) = 0``): ``x_1(0) = y_d(0)`` and ``x_{i+1}(0) = α_i(0)``.
The gains are deliberately mild: the virtual controls multiply the gains of the steps, and with
``k_i = 2`` (or ``Γ = 0.1``) the loop at n = 8 (n = 7) develops a fast, lightly damped mode
with ``|v|`` near 10³ that takes CVODES tens of thousands of steps per second of simulated
time. The benchmark measures the cost of the loop, not its tuning.

The naive reference builds the same recursion on SX symbols and takes the partial derivatives
of ``α_{i-1}`` with ``casadi.jacobian`` — once per variable group, or once per scalar
variable as a hand derivation would — instead of one reverse sweep over one stacked symbol.
"""

from __future__ import annotations

import gc
import itertools
import time

import casadi as ca
import numpy as np

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    StrictFeedbackSystem,
)
from rabc.model.deadzone import smooth_inverse
from rabc.model.projection import project, smoothness_order

__all__ = ["chain_loop", "chain_spec", "chain_system", "measure_order", "naive_law"]

REF_AMP, REF_W = 0.2, 0.5


def chain_system(n: int) -> StrictFeedbackSystem:
    """``φ_i = sin(x_i)`` in entry ``i`` of a ``p = n`` regressor row (one parameter per step)."""
    def phi(x, t):
        return [[ca.sin(x[i]) if j == i else 0.0 * x[0] for j in range(n)] for i in range(n)]

    return StrictFeedbackSystem(n=n, phi=phi, theta_min=[-1.0] * n, theta_max=[1.0] * n,
                                deadzone=DeadZoneModel.known_slopes(1.0, 1.0))


def chain_spec() -> RABC:
    return RABC(k=1.0, c=1.0, k_s=1.0, Gamma=0.01, gamma=1.0, M=10.0, eps=0.1,
                delta=Delta(5000.0, 1.0, 1.0), Theta_min=0.0, Theta_max=5.0)


def chain_reference() -> Reference:
    return Reference(lambda t: REF_AMP * ca.sin(REF_W * t), text="0.2 sin(0.5 t)")


def manifold_x0(law, ref: Reference) -> np.ndarray:
    """``x(0)`` with ``z(0) = 0``: ``x_1 = y_d(0)``, ``x_{i+1} = α_i(x̄_i(0))``."""
    n = law.system.n
    r0 = np.asarray(ref.derivatives(n)(0.0)).ravel()
    x0 = np.zeros(n)
    x0[0] = r0[0]
    for i in range(1, n):
        x0[i] = law.evaluate(0.0, x0, r=r0)[f"alpha{i}"]
    return x0


PLANT = {"theta": 0.05, "b": 0.1, "d_amp": 0.02}


def chain_loop(n: int, law=None) -> ClosedLoop:
    sys_ = chain_system(n) if law is None else law.system
    law = law or chain_spec().synthesize(sys_)
    ref = chain_reference()
    b = PLANT["b"]
    plant = Plant(sys_, theta=[PLANT["theta"]] * n, deadzone=DeadZone(1.0, 1.0, b, -b),
                  x0=manifold_x0(law, ref),
                  disturbance=lambda x, t, c: [0.0 * t] * (n - 1) + [c["d_amp"] * ca.sin(t)],
                  constants={"d_amp": PLANT["d_amp"]})
    return ClosedLoop(plant, law, ref)


# -- the naive reference ------------------------------------------------------------------
def naive_law(system: StrictFeedbackSystem, spec: RABC, law, per_scalar: bool = False):
    """The recursion (28)–(52) on SX with ``casadi.jacobian`` for every partial derivative.

    Takes the parameter layout of the synthesised ``law`` so that both functions share one
    signature ``(t, x, xi, r, p) -> (v, xi_dot)``; :func:`check_naive` compares them.
    """
    n, p = system.n, system.p
    dzm = system.deadzone
    q = dzm.q
    K = smoothness_order(n)
    t = ca.SX.sym("t")
    X = ca.SX.sym("x", n)
    XI = ca.SX.sym("xi", p + n + q)
    R = ca.SX.sym("r", n + 1)
    P = ca.SX.sym("p", law.params.size)
    pr = law.params.split(P)
    x = [X[i] for i in range(n)]
    vt, ka, eta = XI[:p], XI[p:p + n], XI[p + n:]
    groups = {"t": [t], "x": x, "vt": [vt[j] for j in range(p)],
              "ka": [ka[i] for i in range(n)], "r": [R[i] for i in range(n + 1)]}

    def partials(expr, group):
        if per_scalar:  # one derivative per variable, as written by hand
            return [ca.jacobian(expr, v) for v in group]
        J = ca.jacobian(expr, ca.vertcat(*group))
        return [J[k] for k in range(len(group))]

    theta_hat = [project(vt[j], pr["theta_min"][j], pr["theta_max"][j], pr["width_theta"][j], K)
                 for j in range(p)]
    Theta_hat = [project(ka[i], pr["Theta_min"][i], pr["Theta_max"][i], pr["width_Theta"][i], K)
                 for i in range(n)]
    delta = [Delta.symbolic(t, pr["delta_a3"][i], pr["delta_a1"][i], pr["delta_a2"][i])
             for i in range(n)]
    phi = system.regressors(x, t)
    Gam, c, k = pr["Gamma"], pr["c"], pr["k"]

    def dot(a, b):
        return sum((ai * bi for ai, bi in zip(a, b, strict=True)), ca.SX(0))

    z, kappa_dot, dalpha_dvt = [], [], []
    tau = [ca.SX(0)] * p
    alpha_prev = R[0]
    for i in range(n):
        g_t = partials(alpha_prev, groups["t"])[0]
        g_x = partials(alpha_prev, groups["x"][:i]) if i else []
        g_vt = partials(alpha_prev, groups["vt"])
        g_ka = partials(alpha_prev, groups["ka"][:i]) if i else []
        g_r = partials(alpha_prev, groups["r"][:i + 1])
        zi = x[i] - alpha_prev
        wi = [phi[i][m] - dot(g_x, [phi[j][m] for j in range(i)]) for m in range(p)]
        tau = [tau[m] + c[i] * wi[m] * zi for m in range(p)]
        adot_c = g_t + dot(g_r, [R[j] for j in range(1, i + 2)])
        adot_c += dot(g_x, [x[j + 1] + dot(theta_hat, phi[j]) for j in range(i)])
        adot_c += dot(g_vt, [Gam[m] * tau[m] for m in range(p)])
        adot_c += dot(g_ka, kappa_dot[:i])
        Gw = [Gam[m] * wi[m] for m in range(p)]
        rho = sum((c[kk] * z[kk] * dot(dalpha_dvt[kk], Gw) for kk in range(1, i)), ca.SX(0))
        a_i = adot_c - dot(theta_hat, phi[i]) - k[i] * zi + rho
        Th, ks, dl = Theta_hat[i], pr["k_s"][i], delta[i]
        a_i -= ks * zi * Th**2 / (ks * zi * ca.tanh(zi / dl) * Th + dl)
        if i <= n - 3:
            kappa_dot.append(pr["gamma"][i] * c[i] * zi * ca.tanh(zi / dl))
        else:
            kappa_dot.append(pr["gamma"][i] * c[i] * ca.fabs(zi))
        z.append(zi)
        dalpha_dvt.append(g_vt)
        alpha_prev = a_i
    u_d = alpha_prev
    eps = pr["eps"][0]
    v = smooth_inverse(u_d, dzm.theta_d([eta[j] for j in range(q)]), eps)
    reg = dzm.regressor(v, eps)
    xi_dot = ([Gam[m] * tau[m] for m in range(p)] + kappa_dot
              + [c[n - 1] * pr["M"][j] * reg[j] * z[-1] for j in range(q)])
    return ca.Function("naive", [t, X, XI, R, P], [v, ca.vertcat(*xi_dot)],
                       ["t", "x", "xi", "r", "p"], ["v", "xi_dot"])


def check_naive(law, naive: ca.Function, samples: int = 20, seed: int = 1) -> float:
    """Max relative difference of ``(v, xi_dot)`` between the naive and the synthesised law."""
    rng = np.random.default_rng(seed)
    n = law.system.n
    P = law.params.pack()
    worst = 0.0
    for _ in range(samples):
        t = rng.uniform(0.0, 10.0)
        x = rng.normal(0.0, 0.2, n)
        xi = law.xi0 + rng.normal(0.0, 0.2, law.n_states)
        r = rng.normal(0.0, 0.2, n + 1)
        a = law.function(t, x, xi, r, P)
        b = naive(t, x, xi, r, P)
        for u, w in zip(a[:2], b[:2], strict=True):
            u, w = np.asarray(u).ravel(), np.asarray(w).ravel()
            worst = max(worst, float(np.max(np.abs(u - w) / (1.0 + np.abs(u)))))
    return worst


# -- timing helpers -----------------------------------------------------------------------
def per_point_us(f: ca.Function, args: list, budget_s: float = 0.05, repeats: int = 9) -> float:
    """Time of one evaluation of ``f`` at ``args``, from a serial ``map`` over N copies.

    The map runs inside CasADi (no Python per point); N is chosen so that one call takes about
    ``budget_s``; outputs go straight into preallocated NumPy buffers. The figure is the
    fastest of ``repeats`` calls: on a shared machine, load only ever adds time.
    """
    n_ins = max(1, f.n_instructions())
    N = int(min(200_000, max(20, budget_s / (4e-9 * n_ins))))
    fm = f.map(N)
    ins = [np.asfortranarray(np.tile(np.asarray(a, dtype=float).reshape(-1, 1), (1, N)))
           for a in args]
    outs = [np.empty((fm.size1_out(j), fm.size2_out(j)), order="F") for j in range(fm.n_out())]
    buf, ev = fm.buffer()
    for j, a in enumerate(ins):
        buf.set_arg(j, memoryview(a.ravel(order="F")))
    for j, o in enumerate(outs):
        buf.set_res(j, memoryview(o.ravel(order="F")))
    ev()  # warm-up
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        ev()
        best = min(best, time.perf_counter() - t0)
    return float(best) / N * 1e6


def typical_point(law, t: float = 1.0):
    n = law.system.n
    ref = chain_reference()
    r = np.asarray(ref.derivatives(n)(t)).ravel()
    x = manifold_x0(law, ref) + 0.01
    return [t, x, law.xi0, r, law.params.pack()]


def measure_order(n: int, *, sim: bool = True, naive: bool = True, t_final: float = 10.0,
                  max_steps: int = 200_000, naive_scalar_max: int = 6,
                  keep: dict | None = None, budget_s: float = 0.05) -> dict:
    """Every figure of one order ``n``; see the module docstring.

    With ``keep``, the expanded law and the closed-loop RHS (with their evaluation points)
    are stored in ``keep[n]`` for :func:`interleaved_eval`; ``budget_s``: the length of one
    timed call of :func:`per_point_us`.
    """
    row: dict = {"n": n}
    sys_ = chain_system(n)
    spec = chain_spec()
    t0 = time.perf_counter()
    law = spec.synthesize(sys_)
    row["synthesis_s"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    fx = law.function.expand()
    row["expand_s"] = time.perf_counter() - t0
    row["law_instructions"] = fx.n_instructions()
    row["law_mx_nodes"] = _mx_nodes(law.function)
    pt = typical_point(law)
    row["eval_us"] = per_point_us(fx, pt, budget_s)
    t0 = time.perf_counter()
    loop = chain_loop(n, law)
    row["loop_build_s"] = time.perf_counter() - t0
    row["rhs_instructions"] = loop.rhs.n_instructions()
    s0 = loop.initial_state()
    rhs_pt = [0.5, s0, loop.pack()]
    row["rhs_eval_us"] = per_point_us(loop.rhs, rhs_pt, budget_s)
    if keep is not None:
        keep[n] = (fx, pt, loop.rhs, rhs_pt)
    if naive:
        for label, scalar in (("naive", False), ("naive_scalar", True)):
            if scalar and n > naive_scalar_max:
                continue
            t0 = time.perf_counter()
            nf = naive_law(sys_, spec, law, per_scalar=scalar)
            row[f"{label}_synthesis_s"] = time.perf_counter() - t0
            row[f"{label}_instructions"] = nf.n_instructions()
            row[f"{label}_eval_us"] = per_point_us(nf, pt, budget_s)
            row[f"{label}_max_rel_diff"] = check_naive(law, nf)
            del nf
    if sim:
        # one CVODES session over the horizon, interpreted (compiling the high orders' code
        # takes minutes); the integrator, with its dense closed-loop Jacobian, is built once
        # and timed on its own
        dt = 0.01
        n_int = int(np.ceil(t_final / dt - 1e-9))
        grid = np.linspace(0.0, t_final, n_int + 1)
        t0 = time.perf_counter()
        loop.integrator(0.0, grid[1:], 1e-8, 1e-10, max_steps, compiled=False)
        row["integrator_build_s"] = time.perf_counter() - t0
        opts = dict(dt=dt, rtol=1e-8, atol=1e-10, max_steps=max_steps, compiled=False)
        t0 = time.perf_counter()
        res = loop.simulate(t_final, **opts)
        row["sim10_first_s"] = time.perf_counter() - t0
        times = []
        for _ in range(3 if row["sim10_first_s"] < 2.0 else 0):
            t0 = time.perf_counter()
            res = loop.simulate(t_final, **opts)
            times.append(time.perf_counter() - t0)
        row["sim10_s"] = float(np.median(times)) if times else row["sim10_first_s"]
        row["sim10_repeats"] = max(1, len(times))
        row["sim10_steps"] = res.stats.nsteps
        row["sim10_success"] = bool(res.success)
        row["sim10_message"] = res.message
        row["sim10_max_abs_error"] = res.max_abs_error()
        row["sim10_max_abs_error_8_10"] = res.max_abs_error(0.8 * t_final, t_final)
        row["sim10_max_abs_v"] = float(np.max(np.abs(res.signals["v"])))
    del loop, law, fx
    gc.collect()
    return row


def interleaved_eval(rows: list[dict], keep: dict, rounds: int = 5,
                     budget_s: float = 0.05) -> None:
    """Time every order's law and RHS again, round-robin over the orders, keeping the fastest.

    Load from other processes comes in bursts; timing the orders in turn, several times,
    keeps a burst from landing on one order only. Updates ``eval_us`` and ``rhs_eval_us``
    (the first pass is kept as ``eval_us_first_pass``).
    """
    best = {n: [np.inf, np.inf] for n in keep}
    for _ in range(rounds):
        for n, (fx, pt, rhs, rhs_pt) in keep.items():
            best[n][0] = min(best[n][0], per_point_us(fx, pt, budget_s, repeats=3))
            best[n][1] = min(best[n][1], per_point_us(rhs, rhs_pt, budget_s, repeats=3))
    for row in rows:
        if row["n"] in best:
            row["eval_us_first_pass"] = row["eval_us"]
            row["eval_us"] = min(row["eval_us"], best[row["n"]][0])
            row["rhs_eval_us"] = min(row["rhs_eval_us"], best[row["n"]][1])
            row["eval_rounds"] = rounds


def instructions_fixed_K(n: int, K: int = 3) -> int:
    """Instructions of the expanded law when the projection's smoothness order is held at
    ``K`` (a diagnostic: it separates the recursion's growth from that of the projection,
    whose order ``K = ⌈n/2⌉`` rises every second order)."""
    import rabc.design.rabc as design

    saved = design.smoothness_order
    design.smoothness_order = lambda _n: K
    try:
        law = chain_spec().synthesize(chain_system(n))
    finally:
        design.smoothness_order = saved
    return law.function.expand().n_instructions()


def _mx_nodes(f: ca.Function) -> int:
    """Nodes of the MX graph (the inner function holds the recursion)."""
    total = f.n_nodes()
    for k in range(f.n_instructions()):
        if f.instruction_id(k) == ca.OP_CALL:
            total += _inner_nodes(f, k)
    return total


def _inner_nodes(f: ca.Function, k: int) -> int:
    try:
        return f.instruction_MX(k).which_function().n_nodes()
    except Exception:
        return 0


def growth(rows: list[dict], key: str) -> list[float | None]:
    """``row[n][key] / row[n-1][key]`` (None where either is missing)."""
    out: list[float | None] = [None]
    for a, b in itertools.pairwise(rows):
        va, vb = a.get(key), b.get(key)
        out.append(vb / va if va and vb else None)
    return out
