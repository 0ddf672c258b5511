"""The paper's two RABC closed loops written by hand, as a control engineer would without rabc.

Plain Python scalar arithmetic (``math``) for the right-hand side, NumPy for the state vector,
``scipy.integrate.solve_ivp(method="LSODA")`` or python-control's ``nlsys`` +
``input_output_response`` to integrate. The laws are those of docs/theory.md (§3–§6, §9) for
n = 1 and n = 2, where the tuning-function correction is empty; the derivatives of ``α_1`` that
Example 2 needs are written out by hand, as is the reference's ``y_d'`` and ``y_d''``.

Nothing here imports rabc: the benchmark checks separately (:func:`check_against`) that these
right-hand sides agree with rabc's built loop at random states.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["EX1", "EX2", "rhs_ex1", "rhs_ex2", "solve_control", "solve_scipy", "tracking_error"]

# Example 1 (§7): gains, boxes, rates and the true plant
EX1 = dict(k=100.0, c=1.0, ks=1.0, eps=0.01, a3=5000.0, a1=1.0, a2=1.0,
           th_lo=0.0, th_hi=5.0, Th_lo=0.0, Th_hi=30.0, w=0.1,
           Gamma=500.0, gamma=500.0, M=100.0, m=1.0,
           a_true=1.0, mr=1.0, ml=1.0, br=1.0, bl=-1.0, d_amp=0.6,
           s0=[0.0, 0.5, 0.5, 0.0])  # x, ϑ, κ, b̂
# Example 2 (§7)
EX2 = dict(k1=200.0, k2=20.0, c1=1.0, c2=1.0, ks1=1.0, ks2=1.0, eps=0.1,
           a3=5000.0, a1=1.0, a2=1.0, th_lo=0.0, th_hi=10.0, Th_lo=0.0, Th_hi=60.0, w=0.1,
           Gamma=80.0, gamma1=15.0, gamma2=7.0, M=50.0, mr_known=1.0, ml_known=1.0,
           sigma=3.0, mr=1.0, ml=1.0, br=5.0, bl=-3.0, d_amp=0.5,
           s0=[0.0] * 7)  # x1, x2, ϑ, κ1, κ2, η̂1, η̂2


def reference(t: float) -> tuple[float, float, float]:
    """``y_d = atan(sin t)(1 - e^{-0.01 t³})`` and its first two derivatives."""
    st, ct = math.sin(t), math.cos(t)
    a = math.atan(st)
    q = 1.0 + st * st
    a1 = ct / q
    a2 = -st * (3.0 - st * st) / (q * q)
    e = math.exp(-0.01 * t ** 3)
    h, h1, h2 = 1.0 - e, 0.03 * t * t * e, (0.06 * t - 0.0009 * t ** 4) * e
    return a * h, a1 * h + a * h1, a2 * h + 2.0 * a1 * h1 + a * h2


def _g(r: float) -> tuple[float, float]:
    """Projection join ``g(r) = tanh(r + r³/3)`` (K = 1) and its derivative."""
    if r > 30.0:
        return 1.0, 0.0
    gr = math.tanh(r + r ** 3 / 3.0)
    return gr, (1.0 - gr * gr) * (1.0 + r * r)


def project(s: float, lo: float, hi: float, w: float) -> tuple[float, float]:
    """Smooth projection ``π(s)`` (§4, K = 1) and ``π'(s)``."""
    if s > hi:
        gr, dg = _g((s - hi) / w)
        return hi + w * gr, dg
    if s < lo:
        gr, dg = _g((lo - s) / w)
        return lo - w * gr, dg
    return s, 1.0


def robust(z: float, Th: float, dl: float, ks: float) -> float:
    """``α_s2 = k_s z Θ̂² / (k_s z tanh(z/δ) Θ̂ + δ)``."""
    return ks * z * Th * Th / (ks * z * math.tanh(z / dl) * Th + dl)


def robust_partials(z: float, Th: float, dl: float, ks: float):
    """``α_s2`` and its partial derivatives with respect to ``z``, ``Θ̂`` and ``δ`` (by hand)."""
    th = math.tanh(z / dl)
    sech2 = 1.0 - th * th
    N = ks * z * Th * Th
    D = ks * z * th * Th + dl
    S = N / D
    dD_dz = ks * Th * (th + z / dl * sech2)
    dD_dTh = ks * z * th
    dD_ddl = 1.0 - ks * z * Th * sech2 * z / (dl * dl)
    S_z = ks * Th * Th / D - S / D * dD_dz
    S_Th = 2.0 * ks * z * Th / D - S / D * dD_dTh
    S_dl = -S / D * dD_ddl
    return S, S_z, S_Th, S_dl


def deadzone(v: float, mr: float, ml: float, br: float, bl: float) -> float:
    """The true dead-zone (2)."""
    return mr * max(v - br, 0.0) + ml * min(v - bl, 0.0)


def rhs_ex1(t: float, s, P: dict = EX1) -> np.ndarray:
    """Example 1 with RABC: state ``[x, ϑ, κ, b̂]``."""
    x, vt, ka, b_hat = s
    yd, yd1, _ = reference(t)
    th, _ = project(vt, P["th_lo"], P["th_hi"], P["w"])
    Th, _ = project(ka, P["Th_lo"], P["Th_hi"], P["w"])
    phi = math.tanh(0.5 * x)  # (1 - e^{-x})/(1 + e^{-x})
    dl = P["a3"] / (P["a1"] * t * t + P["a2"])
    z = x - yd
    u_d = yd1 - th * phi - P["k"] * z - robust(z, Th, dl, P["ks"])  # (43), (48)
    m, eps = P["m"], P["eps"]
    pr = 0.5 * (1.0 + math.tanh(u_d / eps))
    v = (u_d + m * b_hat) / m * pr + (u_d - m * b_hat) / m * (1.0 - pr)  # (9)
    u = deadzone(v, P["mr"], P["ml"], P["br"], P["bl"])
    prv = 0.5 * (1.0 + math.tanh(v / eps))
    reg = -m * prv + m * (1.0 - prv)  # Aᵀ ω̂
    c = P["c"]
    return np.array([
        u + P["a_true"] * phi + P["d_amp"] * math.sin(t),
        P["Gamma"] * c * phi * z,  # (50)
        P["gamma"] * c * abs(z),  # (51)
        c * P["M"] * reg * z,  # (52)
    ])


def rhs_ex2(t: float, s, P: dict = EX2) -> np.ndarray:
    """Example 2 with RABC: state ``[x1, x2, ϑ, κ1, κ2, η̂1, η̂2]``."""
    x1, x2, vt, ka1, ka2, e1, e2 = s
    yd, yd1, yd2 = reference(t)
    th, _ = project(vt, P["th_lo"], P["th_hi"], P["w"])
    Th1, dTh1 = project(ka1, P["Th_lo"], P["Th_hi"], P["w"])
    Th2, _ = project(ka2, P["Th_lo"], P["Th_hi"], P["w"])
    den = P["a1"] * t * t + P["a2"]
    dl = P["a3"] / den
    dl_dot = -P["a3"] * 2.0 * P["a1"] * t / (den * den)
    k1, k2, c1, c2 = P["k1"], P["k2"], P["c1"], P["c2"]
    # step 1: φ_1 = 0
    z1 = x1 - yd
    S1, S1_z, S1_Th, S1_dl = robust_partials(z1, Th1, dl, P["ks1"])
    alpha1 = yd1 - k1 * z1 - S1  # (43)
    ka1_dot = P["gamma1"] * c1 * abs(z1)  # (51)
    # step 2: φ_2 = -x2, w_2 = φ_2 - ∂α_1/∂x_1 φ_1 = -x2
    z2 = x2 - alpha1
    tau2 = c2 * (-x2) * z2
    # calculable part of α̇_1 (42); ∂α_1/∂ϑ = 0
    alpha1_dot_c = (yd2 + (k1 + S1_z) * (yd1 - x2) - S1_dl * dl_dot
                    - S1_Th * dTh1 * ka1_dot)
    u_d = alpha1_dot_c + th * x2 - k2 * z2 - robust(z2, Th2, dl, P["ks2"])  # (43), (48)
    eps = P["eps"]
    pr = 0.5 * (1.0 + math.tanh(u_d / eps))
    v = (u_d + e1) / P["mr_known"] * pr + (u_d + e2) / P["ml_known"] * (1.0 - pr)  # (9)
    u = deadzone(v, P["mr"], P["ml"], P["br"], P["bl"])
    prv = 0.5 * (1.0 + math.tanh(v / eps))
    cM = c2 * P["M"] * z2
    return np.array([
        x2,
        u - P["sigma"] * x2 + P["d_amp"] * math.sin(t),
        P["Gamma"] * tau2,  # (50)
        ka1_dot,
        P["gamma2"] * c2 * abs(z2),  # (51)
        -cM * prv,  # (52)
        -cM * (1.0 - prv),
    ])


RHS = {1: (rhs_ex1, EX1), 2: (rhs_ex2, EX2)}


def solve_scipy(example: int, t_final: float, t_eval: np.ndarray, rtol: float, atol: float):
    """``solve_ivp(method="LSODA")`` on the hand-written loop; returns the OdeResult."""
    from scipy.integrate import solve_ivp

    f, P = RHS[example]
    return solve_ivp(f, (0.0, t_final), np.array(P["s0"], dtype=float), method="LSODA",
                     t_eval=t_eval, rtol=rtol, atol=atol)


def control_system(example: int):
    """The hand-written loop as a python-control ``nlsys`` (no inputs; output ``e = x1 - y_d``)."""
    import control as ct

    f, P = RHS[example]
    nst = len(P["s0"])
    return ct.nlsys(lambda t, x, u, params: f(t, x),
                    lambda t, x, u, params: np.array([x[0] - reference(t)[0]]),
                    inputs=0, outputs=["e"], states=nst, name=f"example{example}_rabc")


def solve_control(system, example: int, t_eval: np.ndarray, rtol: float, atol: float):
    """``input_output_response`` with LSODA at the given tolerances."""
    import control as ct

    _, P = RHS[example]
    return ct.input_output_response(
        system, t_eval, 0.0, np.array(P["s0"], dtype=float), return_states=True,
        solve_ivp_method="LSODA", solve_ivp_kwargs={"rtol": rtol, "atol": atol})


def tracking_error(time: np.ndarray, x1: np.ndarray) -> np.ndarray:
    """``e = x1 - y_d`` on a grid."""
    return x1 - np.array([reference(t)[0] for t in time])


def check_against(loop, example: int, samples: int = 200, seed: int = 0) -> float:
    """Max relative difference between the hand-written RHS and rabc's ``loop.rhs``.

    Random states near a typical trajectory, times in [0, 80]; both projection branches are
    exercised. A value near machine precision shows the baseline is the same closed loop.
    """
    f, P = RHS[example]
    rng = np.random.default_rng(seed)
    Pv = loop.pack()
    worst = 0.0
    nst = len(P["s0"])
    for _ in range(samples):
        t = rng.uniform(0.0, 80.0)
        s = rng.normal(0.0, 1.0, nst) * np.array([0.5] * (nst - 2 if example == 1 else 2)
                                                 + [3.0] * (2 if example == 1 else 5))
        if example == 1:
            s[0] = rng.normal(0.0, 0.5)
            s[1] = rng.uniform(-0.5, 5.5)
            s[2] = rng.uniform(-0.5, 30.5)
            s[3] = rng.normal(0.0, 2.0)
        else:
            s[0], s[1] = rng.normal(0.0, 0.5, 2)
            s[2] = rng.uniform(-0.5, 10.5)
            s[3], s[4] = rng.uniform(-0.5, 60.5, 2)
            s[5], s[6] = rng.normal(0.0, 4.0, 2)
        a = f(t, s)
        b = np.asarray(loop.rhs(t, s, Pv)).ravel()
        worst = max(worst, float(np.max(np.abs(a - b) / (1.0 + np.abs(b)))))
    return worst
