"""The RAC and AVSC baselines against independent NumPy references of (60)–(68)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from rabc import Delta
from rabc.design import AVSC, CONTROLLER_TYPES, RAC, controller_spec
from rabc.design.avsc import sg
from rabc.study import example1, example2
from rabc.study.common import paper_baselines

RNG = np.random.default_rng(20150924)


# -- hand-coded references (plain NumPy, written from docs/theory.md) ----------------------
def rac_ref(t, x, beta, r, alpha, h, hz, a3, a1, a2, lam=0.5):
    """RAC (60)–(62) for n = 1 (Example 1) and (67)–(68) for n = 2 (Example 2)."""
    sigma = a3 / (a1 * t**2 + a2)
    z1 = x[0] - r[0]
    if len(x) == 1:
        phi = (1 - np.exp(-x[0])) / (1 + np.exp(-x[0]))
        s = z1
        f = phi**2 + hz * z1**2 + h
    else:
        z2 = x[1] - r[1]
        s = lam * z1 + z2
        f = x[1] ** 2 + hz * z1**2 + z2**2 + h
    v = -alpha * s - beta**2 * s * f**2 / (beta * f * s * np.tanh(s / sigma) + sigma)
    return v, abs(s) * f, z1, s, f


def sg_ref(z, rho):
    if abs(z) >= rho:
        return np.sign(z)
    return z**3 / ((rho**2 - z**2) ** 2 + abs(z) ** 3)


def avsc_ref(x, a_hat, b_hat, D_hat, r, l1, Ga, Gb, Gd, rho, b, eps):
    """AVSC (63)–(65) for Example 1; the inverse in its symmetric closed form (§3)."""
    phi = (1 - np.exp(-x)) / (1 + np.exp(-x))
    z = x - r[0]
    g = sg_ref(z, rho)
    f1 = 1.0 if abs(z) >= rho else 0.0
    u_bar = -(l1 + 1) * (abs(z) - rho) * g - a_hat * phi - D_hat * g + r[1]
    u_d = u_bar / b
    v = u_d + b_hat * np.tanh(u_d / eps)  # m = 1: v = u_d/m + b̂ tanh(u_d/ε)
    phi_l_minus_phi_r = -np.tanh(v / eps)
    a_dot = Ga * phi * (abs(z) - rho) * f1 * g
    b_dot = Gb * phi_l_minus_phi_r * (abs(z) - rho) * f1 * g
    D_dot = Gd * (abs(z) - rho) * f1
    return v, np.array([a_dot, b_dot, D_dot]), z, u_d


# -- RAC ------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def rac1():
    return paper_baselines(1)["rac"].synthesize(example1.system())


@pytest.fixture(scope="module")
def rac2():
    return paper_baselines(2)["rac"].synthesize(example2.system())


def test_rac_example1_matches_numpy_reference_at_random_points(rac1):
    for _ in range(200):
        t = RNG.uniform(0, 80)
        x = RNG.normal(0, 2, 1)
        beta = RNG.uniform(0, 50)
        r = RNG.normal(0, 1, 2)
        pars = {"alpha": RNG.uniform(0.1, 10), "h": RNG.uniform(0.1, 5),
                "h_z": RNG.uniform(0, 5), "sigma_a3": RNG.uniform(1e-3, 1e4),
                "sigma_a1": RNG.uniform(0.1, 3), "sigma_a2": RNG.uniform(0.1, 3)}
        out = rac1.evaluate(t, x, [beta], r, pars)
        v, bdot, z1, s, f = rac_ref(t, x, beta, r, pars["alpha"], pars["h"], pars["h_z"],
                                    pars["sigma_a3"], pars["sigma_a1"], pars["sigma_a2"])
        np.testing.assert_allclose(out["v"], v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out["xi_dot"], [bdot], rtol=1e-12)
        assert out["z1"] == pytest.approx(z1, abs=1e-15)
        assert out["s"] == pytest.approx(s, abs=1e-15)
        assert out["f"] == pytest.approx(f, rel=1e-13)
        assert out["beta_hat"] == beta


def test_rac_example2_matches_numpy_reference_at_random_points(rac2):
    for _ in range(200):
        t = RNG.uniform(0, 80)
        x = RNG.normal(0, 2, 2)
        beta = RNG.uniform(0, 50)
        r = RNG.normal(0, 1, 3)
        pars = {"alpha": RNG.uniform(0.1, 10), "h": RNG.uniform(0.1, 5),
                "h_z": RNG.uniform(0, 5), "lam": RNG.uniform(0.1, 2),
                "sigma_a3": RNG.uniform(1e-3, 1e4)}
        out = rac2.evaluate(t, x, [beta], r, pars)
        v, bdot, _z1, s, _f = rac_ref(t, x, beta, r, pars["alpha"], pars["h"], pars["h_z"],
                                    pars["sigma_a3"], 1.0, 1.0, pars["lam"])
        np.testing.assert_allclose(out["v"], v, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(out["xi_dot"], [bdot], rtol=1e-12)
        assert out["z2"] == pytest.approx(x[1] - r[1], abs=1e-15)
        assert out["s"] == pytest.approx(s, abs=1e-14)


def test_rac_paper_parameters_are_inputs_with_the_papers_values(rac1, rac2):
    d1 = {k: v.tolist() for k, v in rac1.params.defaults.items()}
    d2 = {k: v.tolist() for k, v in rac2.params.defaults.items()}
    assert d1 == {"alpha": [6.0], "h": [2.0], "h_z": [2.0], "sigma_a3": [5000.0],
                  "sigma_a1": [1.0], "sigma_a2": [1.0]}
    assert d2 == {"alpha": [2.0], "h": [2.0], "h_z": [2.0], "lam": [0.5],
                  "sigma_a3": [5000.0], "sigma_a1": [1.0], "sigma_a2": [1.0]}
    assert rac1.xi0.tolist() == [0.0] and rac2.xi0.tolist() == [0.0]
    assert not rac1.certificate_applies and "Theorem 1" in rac1.certificate_reason
    assert rac1.signal_names[:1] == ["z1"] and "beta_hat" in rac1.signal_names


def test_rac_rejects_bad_input():
    with pytest.raises(ValueError, match="alpha must be > 0"):
        RAC(alpha=-1.0).synthesize(example1.system())
    with pytest.raises(ValueError, match="beta_hat0 must be >= 0"):
        RAC(alpha=1.0, beta_hat0=-1.0).synthesize(example1.system())
    with pytest.raises(TypeError, match="sigma must be a Delta"):
        RAC(alpha=1.0, sigma=5000.0).synthesize(example1.system())
    with pytest.raises(TypeError, match="Plant"):
        RAC(alpha=1.0).synthesize(example1.plant())


def test_rac_rejects_orders_the_paper_does_not_give():
    from rabc import DeadZoneModel, StrictFeedbackSystem

    sys3 = StrictFeedbackSystem(3, lambda x, t: [[0 * x[0]], [0 * x[1]], [-x[2]]], [0.0], [1.0],
                                DeadZoneModel.known_slopes(1.0, 1.0))
    with pytest.raises(ValueError, match="n = 1 or 2"):
        RAC(alpha=1.0).synthesize(sys3)


def test_rac_closed_loop_matches_a_plain_scipy_integration():
    """Example 1 with RAC over 6 s: the CasADi loop against solve_ivp of the NumPy model."""
    loop = example1.loop("rac")
    res = loop.simulate(6.0, dt=0.05)
    assert res.success

    def yd(t):
        return np.arctan(np.sin(t)) * (1 - np.exp(-0.01 * t**3))

    def yd_dot(t):
        g = 1 - np.exp(-0.01 * t**3)
        return np.cos(t) / (1 + np.sin(t) ** 2) * g + np.arctan(np.sin(t)) * 0.03 * t**2 * (1 - g)

    def rhs(t, s):
        x, beta = s
        v, bdot, *_ = rac_ref(t, [x], beta, [yd(t), yd_dot(t)], 6.0, 2.0, 2.0, 5000.0, 1.0, 1.0)
        u = max(v - 1.0, 0.0) + min(v + 1.0, 0.0)  # dead-zone m = 1, b_r = -b_l = 1
        phi = (1 - np.exp(-x)) / (1 + np.exp(-x))
        return [u + 1.0 * phi + 0.6 * np.sin(t), bdot]

    ref = solve_ivp(rhs, (0, res.time[-1]), [0.0, 0.0], method="LSODA", t_eval=res.time,
                    rtol=1e-10, atol=1e-12)
    assert ref.success
    np.testing.assert_allclose(res["x1"], ref.y[0], atol=2e-6)
    np.testing.assert_allclose(res["beta_hat"], ref.y[1], rtol=1e-5, atol=2e-6)


# -- AVSC -----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def avsc1():
    return paper_baselines(1)["avsc"].synthesize(example1.system())


def test_avsc_matches_numpy_reference_inside_and_outside_the_band(avsc1):
    rho0 = 5e-4
    for k in range(300):
        t = RNG.uniform(0, 80)
        r = RNG.normal(0, 1, 2)
        # a third of the points inside the band |z| < ρ1
        z = RNG.uniform(-rho0, rho0) if k % 3 == 0 else RNG.normal(0, 0.5)
        x = r[0] + z
        a_hat, b_hat, D_hat = RNG.uniform(0, 3), RNG.uniform(0, 2), RNG.uniform(0, 3)
        pars = {"l1": RNG.uniform(1, 200), "Gamma_a": RNG.uniform(1, 300),
                "Gamma_b": RNG.uniform(1, 100), "Gamma_d": RNG.uniform(1, 50),
                "rho1": rho0, "b": RNG.uniform(0.5, 2), "eps": RNG.uniform(0.005, 0.5)}
        out = avsc1.evaluate(t, [x], [a_hat, b_hat, D_hat], r, pars)
        v, xid, zr, ud = avsc_ref(x, a_hat, b_hat, D_hat, r, pars["l1"], pars["Gamma_a"],
                                  pars["Gamma_b"], pars["Gamma_d"], rho0, pars["b"],
                                  pars["eps"])
        np.testing.assert_allclose(out["v"], v, rtol=1e-11, atol=1e-12)
        np.testing.assert_allclose(out["xi_dot"], xid, rtol=1e-11, atol=1e-14)
        assert out["u_d"] == pytest.approx(ud, rel=1e-12, abs=1e-13)
        assert out["z1"] == pytest.approx(zr, abs=1e-15)
        assert (out["theta_hat[0]"], out["eta_hat[0]"], out["D_hat"]) == (a_hat, b_hat, D_hat)


def test_sg_is_continuously_differentiable_at_the_band_edge():
    rho = 5e-4
    h = 1e-9 * rho
    for edge in (rho, -rho):
        inside, outside = sg(edge - np.sign(edge) * h, rho), sg(edge + np.sign(edge) * h, rho)
        assert float(inside) == pytest.approx(float(outside), abs=1e-8)
        # one-sided slopes: 0 outside (sign function), → 0 inside
        s_in = (float(sg(edge - np.sign(edge) * 1e-6 * rho, rho)) - float(sg(edge, rho))) / 1e-6
        assert abs(s_in) < 1e-3
    zs = np.linspace(-2 * rho, 2 * rho, 401)
    assert np.all(np.abs(sg(zs, rho)) <= 1.0)
    assert np.all(np.diff(sg(zs[zs >= 0], rho)) >= -1e-15)  # nondecreasing on z >= 0


def test_avsc_paper_parameters_and_interface(avsc1):
    d = {k: v.tolist() for k, v in avsc1.params.defaults.items()}
    assert d == {"l1": [100.0], "Gamma_a": [200.0], "Gamma_b": [40.0], "Gamma_d": [30.0],
                 "rho1": [5e-4], "b": [1.0], "eps": [0.01]}
    assert avsc1.xi0.tolist() == [0.5, 0.0, 0.5]
    assert not avsc1.certificate_applies and "Theorem 1" in avsc1.certificate_reason
    for nm in ("z1", "theta_hat[0]", "eta_hat[0]", "D_hat"):
        assert nm in avsc1.signal_names


def test_avsc_rejects_bad_input():
    with pytest.raises(ValueError, match="rho1 must be > 0"):
        AVSC(rho1=0.0).synthesize(example1.system())
    with pytest.raises(ValueError, match="n = 1 only"):
        AVSC().synthesize(example2.system())
    with pytest.raises(ValueError, match="Gamma_a must have length 1"):
        AVSC(Gamma_a=[1.0, 2.0]).synthesize(example1.system())


# -- registry and one built loop, many runs -------------------------------------------------
def test_registry_and_paper_baselines():
    assert {"rac", "avsc", "rabc", "abc", "rabc1"} <= set(CONTROLLER_TYPES)
    assert set(paper_baselines(1)) == {"rac", "avsc"}
    assert set(paper_baselines(2)) == {"rac"}
    assert set(example1.controllers()) == {"rabc", "rac", "abc", "avsc"}
    assert set(example2.controllers()) == {"rabc", "rac", "rabc1"}
    with pytest.raises(ValueError, match="example must be 1 or 2"):
        paper_baselines(3)
    spec = controller_spec("rac", alpha=3.0, sigma=Delta(10.0))
    assert spec.with_(alpha=4.0).alpha == 4.0 and spec.alpha == 3.0
    with pytest.raises(ValueError, match="unknown controller type"):
        controller_spec("pid")


def test_parameter_override_equals_a_rebuilt_loop():
    """A gain changed through the parameter vector gives the same run as a rebuilt loop."""
    built = example1.loop("avsc")
    via_params = built.simulate(3.0, params={"l1": 50.0, "rho1": 1e-3})
    rebuilt = example1.loop("avsc", l1=50.0, rho1=1e-3).simulate(3.0)
    np.testing.assert_allclose(via_params.error, rebuilt.error, rtol=0, atol=1e-12)
    default = built.simulate(3.0)
    assert np.max(np.abs(default.error - via_params.error)) > 1e-5
