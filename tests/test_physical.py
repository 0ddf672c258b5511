"""Plants written as physics: known dynamics f_i, couplings g_i and the input gain g_n.

The references here are independent of rabc's synthesis: the second-order design of
``docs/theory.md`` (§ "Plants in their own units") written out by hand in NumPy, with the
derivatives of α_1 by complex-step differentiation, integrated by SciPy; the plant's own
equations; and the certificate's mutations (a controller whose model is wrong must fail).
"""

import casadi as ca
import numpy as np
import pytest
from edits import edit
from scipy.integrate import solve_ivp

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    GainConditionWarning,
    ParameterError,
    Plant,
    Reference,
    SimOptions,
    StrictFeedbackSystem,
    certify,
)

# the second-order physical-form plant of the tests:
#   ẋ1 = f1 + g1 x2 + θ φ1 + d1,   ẋ2 = f2 + g2 u + θ φ2 + d2,   u = DZ(v)
F1 = (0.3, 1.0)         # f1 = 0.3 sin x1
F2 = (-2.0, 1.0)        # f2 = -2 x2 + x1
G2 = 3.0                # input gain
THETA, A_D = 1.5, 0.4   # θ (φ1 = 0, φ2 = -x2), disturbance amplitude on step 2
DZ_TRUE = DeadZone(1.0, 1.0, 0.8, -0.6)
GAINS = dict(k=[8.0, 8.0], c=[1.0, 1.0], k_s=[1.0, 1.0], Gamma=4.0, gamma=[2.0, 2.0], M=2.0,
             eps=0.2, delta=Delta(2.0, 1.0, 1.0), Theta_min=0.0, Theta_max=20.0,
             theta_hat0=[0.5])


def g1_const(x, t):
    return 2.0 + 0 * x[0]


def g1_cos(x, t):
    return 1 + 0.5 * ca.cos(x[0])


def physical_system(g1=g1_cos, f_sign=1.0, g_scale=1.0, deadzone=None):
    def f(x, t):
        return [f_sign * F1[0] * ca.sin(x[0]), f_sign * (F2[0] * x[1] + F2[1] * x[0])]

    def g(x, t):
        return [g_scale * g1(x, t), g_scale * G2 + 0 * x[0]]

    return StrictFeedbackSystem(
        n=2, phi=lambda x, t: [[0 * x[0]], [-x[1]]], theta_min=[0.0], theta_max=[5.0],
        deadzone=deadzone or DeadZoneModel.known_slopes(1.0, 1.0), f=f, g=g)


def yd_derivs(t):
    """y_d = 0.5 sin t and its two derivatives."""
    return np.array([0.5 * np.sin(t), 0.5 * np.cos(t), -0.5 * np.sin(t)])


REFERENCE = Reference(lambda t: 0.5 * ca.sin(t))


def loop_for(system, plant_system=None, eta_hat0=0.0, **plant_kw):
    psys = plant_system or system
    plant = Plant(psys, theta=[THETA], deadzone=plant_kw.pop("deadzone", DZ_TRUE),
                  x0=[0.1, 0.0],
                  disturbance=lambda x, t, c: [0 * t, c["A"] * ca.sin(2 * t)],
                  constants={"A": A_D}, **plant_kw)
    law = RABC(**GAINS, eta_hat0=eta_hat0).synthesize(system)
    return ClosedLoop(plant, law, REFERENCE)


# -- the independent reference: docs/theory.md's n = 2 design by hand ---------------------
def _proj(s, lo, hi, w):  # K = 1 for n = 2: g(r) = tanh(r + r³/3); complex-safe
    def g(r):
        return np.tanh(r + r**3 / 3)
    if s.real > hi:
        return hi + w * g((s - hi) / w)
    if s.real < lo:
        return lo - w * g((lo - s) / w)
    return s


def _reference_rhs(g1):
    k1, k2 = GAINS["k"]
    c1, c2 = GAINS["c"]
    ks1, ks2 = GAINS["k_s"]
    Gam, (gam1, gam2), M, eps = GAINS["Gamma"], GAINS["gamma"], GAINS["M"], GAINS["eps"]
    dl = GAINS["delta"]

    def delta(t):
        return dl.a3 / (dl.a1 * t**2 + dl.a2)

    def g1n(x1):
        return 2.0 + 0 * x1 if g1 is g1_const else 1 + 0.5 * np.cos(x1)

    def f1(x1):
        return F1[0] * np.sin(x1)

    def robust(z, Th, ks, d):
        return ks * z * Th**2 / (ks * z * np.tanh(z / d) * Th + d)

    def alpha1(t, x1, vt, ka1, r0, r1):
        """(43) at i = 1, divided by g1: α̇_0c = ẏ_d, θ̂ᵀφ_1 = 0."""
        z1 = x1 - r0
        Th1 = _proj(ka1, 0.0, 20.0, 0.1)
        return (r1 - f1(x1) - k1 * z1 - robust(z1, Th1, ks1, delta(t))) / g1n(x1)

    def d_(fun, args, i, h=1e-30):  # complex step: exact to rounding
        a = [complex(v) for v in args]
        a[i] += 1j * h
        return fun(*a).imag / h

    def rhs(t, s):
        x1, x2, vt, ka1, ka2, e1, e2 = s
        r0, r1, r2 = yd_derivs(t)
        th = _proj(vt, 0.0, 5.0, 0.1).real
        Th2 = _proj(ka2, 0.0, 20.0, 0.1).real
        args = (t, x1, vt, ka1, r0, r1)
        a1 = alpha1(*args).real
        z1, z2 = x1 - r0, x2 - a1
        phi1, phi2 = 0.0, -x2
        da_dt, da_dx1, da_dvt, da_dka1, da_dr0, da_dr1 = (d_(alpha1, args, i) for i in range(6))
        w1, w2 = phi1, phi2 - da_dx1 * phi1
        tau2 = c1 * w1 * z1 + c2 * w2 * z2
        ka1_dot = gam1 * c1 * abs(z1)
        adot_c = (da_dt + da_dr0 * r1 + da_dr1 * r2
                  + da_dx1 * (f1(x1) + g1n(x1) * x2 + th * phi1)
                  + da_dvt * Gam * tau2 + da_dka1 * ka1_dot)
        f2 = F2[0] * x2 + F2[1] * x1
        u_d = (adot_c - f2 - th * phi2 - k2 * z2 - robust(z2, Th2, ks2, delta(t))) / G2
        pr, pl = 0.5 * (1 + np.tanh(u_d / eps)), 0.5 * (1 - np.tanh(u_d / eps))
        v = (u_d + e1) / 1.0 * pr + (u_d + e2) / 1.0 * pl  # (9), known slopes 1
        Pr, Pl = 0.5 * (1 + np.tanh(v / eps)), 0.5 * (1 - np.tanh(v / eps))
        u = (DZ_TRUE.mr * (v - DZ_TRUE.br) if v >= DZ_TRUE.br else
             DZ_TRUE.ml * (v - DZ_TRUE.bl) if v <= DZ_TRUE.bl else 0.0)
        return [f1(x1) + g1n(x1) * x2,
                f2 + G2 * u + THETA * phi2 + A_D * np.sin(2 * t),
                Gam * tau2,
                ka1_dot,
                gam2 * c2 * abs(z2),
                c2 * M * (-Pr) * G2 * z2,   # Aᵀω̂ = [-Φ_r(v), -Φ_l(v)], times g_2 (52)
                c2 * M * (-Pl) * G2 * z2]
    return rhs


@pytest.mark.parametrize("g1", [g1_const, g1_cos], ids=["constant g", "g1 = 1 + 0.5 cos x1"])
def test_hand_written_second_order_design_agrees_with_the_synthesis(g1):
    loop = loop_for(physical_system(g1))
    opts = SimOptions(dt=0.01, rtol=1e-9, atol=1e-11)
    res = loop.simulate(6.0, options=opts)
    assert res.success, res.message
    s0 = [0.1, 0.0, 0.5, 0.0, 0.0, 0.0, 0.0]
    sol = solve_ivp(_reference_rhs(g1), (0.0, 6.0), s0, method="LSODA", t_eval=res.time,
                    rtol=1e-11, atol=1e-13)
    assert sol.success, sol.message
    # in units of the solver's tolerance on each state (the reference is 100× tighter)
    tol = opts.rtol * np.abs(sol.y) + opts.atol
    units = np.max(np.abs(res.states - sol.y) / tol, axis=1)
    assert np.all(units <= 500), units
    # and the two loops do differ from a design that ignores the model (not a vacuous match)
    assert np.max(np.abs(res.error)) > 1e3 * np.max(np.abs(res.error - (sol.y[0]
                                                                         - yd_derivs(sol.t)[0])))


@pytest.mark.parametrize("g1", [g1_const, g1_cos], ids=["constant g", "g1 = 1 + 0.5 cos x1"])
def test_certificate_holds_on_physical_plants_and_fails_on_a_wrong_model(g1):
    right = physical_system(g1)
    loop = loop_for(right)
    res = loop.simulate(10.0)
    cert = certify(loop, res)
    assert res.success and cert.ok, cert.message
    # the controller's couplings off by 2×, or the known dynamics' sign flipped: the plant is
    # the same, the nominal model the certificate reads is the plant's, the law is wrong
    for wrong in (physical_system(g1, g_scale=2.0), physical_system(g1, f_sign=-1.0)):
        bad = loop_for(wrong, plant_system=right)
        r = bad.simulate(10.0)
        c = certify(bad, r)
        assert not c.bounds_hold, c.message


def test_the_nominal_model_alone_is_cancelled_and_a_mismatch_is_a_disturbance():
    sysk = physical_system(g1_const)
    # the truth has a 20 % larger input gain than the nominal model
    loop = loop_for(sysk, g=lambda x, t, c: [2.0 + 0 * x[0], 1.2 * G2 + 0 * x[0]])
    res = loop.simulate(4.0)
    assert res.success, res.message
    d2 = res["d2"]
    expected = A_D * np.sin(2 * res.time) + 0.2 * G2 * res["u"]  # (g_true - g_nom) u
    np.testing.assert_allclose(d2, expected, rtol=1e-12, atol=1e-12)
    cert = certify(loop, res)
    assert cert.bounds_hold, cert.message  # the mismatch is inside Θ_2 = sup |Δ_2|


def test_an_unknown_input_gain_is_absorbed_by_the_dead_zone_slopes():
    """g_n u with g_n = b g_n⁰ is g_n⁰ DZ_b(v), DZ_b having slopes b m: the same plant."""
    b = 1.6
    model = DeadZoneModel.all_unknown(0.5, 3.0, 2.0)
    sysk = physical_system(g1_const, deadzone=model)
    start = [1.0, 0.0, 1.0, 0.0]  # m̂ = 1 (the nominal gain), b̂ = 0
    as_gain = loop_for(sysk, eta_hat0=start,
                       g=lambda x, t, c: [2.0 + 0 * x[0], b * G2 + 0 * x[0]])
    as_slopes = loop_for(sysk, eta_hat0=start,
                         deadzone=DeadZone(b * DZ_TRUE.mr, b * DZ_TRUE.ml, DZ_TRUE.br,
                                           DZ_TRUE.bl))
    opts = SimOptions(rtol=1e-10, atol=1e-12)
    r1, r2 = as_gain.simulate(15.0, options=opts), as_slopes.simulate(15.0, options=opts)
    assert r1.success and r2.success
    # the same trajectory: the two differ by the two runs' global errors only (in units of
    # the local tolerance; each run's global error is a few hundred units over 15 s)
    tol = opts.rtol * np.abs(r2.states) + opts.atol
    assert np.max(np.abs(r1.states - r2.states) / tol) <= 1000
    cert = certify(as_slopes, r2)
    assert cert.ok, cert.message  # written as slopes, Theorem 1 covers it
    assert r2.max_abs_error(10, 15) < 0.02
    # the slope estimates stay in their box (they need not converge to b m: tracking does not
    # require it), so the inverse never divides by a slope near zero
    for j in (0, 2):
        assert np.all((r2[f"theta_d_hat[{j}]"] >= 0.4) & (r2[f"theta_d_hat[{j}]"] <= 3.1))


# -- refusals --------------------------------------------------------------------------
def _sys(**kw):
    base = dict(n=2, phi=lambda x, t: [[0 * x[0]], [-x[1]]], theta_min=[0.0],
                theta_max=[5.0], deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    return StrictFeedbackSystem(**{**base, **kw})


@pytest.mark.parametrize("kw, pattern", [
    (dict(g=lambda x, t: [1.0, 0 * x[0]]), r"coupling g2 is 0 at x = \(0, 0\)"),
    (dict(g=lambda x, t: [x[0] - 0.5, 1.0], region=[(-1, 1), None]),
     r"coupling g1 (changes sign|is 0) at x = .* on the operating region"),
    (dict(g=lambda x, t: [1.0, 1.0, 1.0]), r"g \(the couplings\) must return n = 2 entries"),
    (dict(f=lambda x, t: [0.0]), r"f \(the known dynamics\) must return n = 2 entries"),
    (dict(f=lambda x, t: [x[1], 0.0]),
     r"f1 depends on x2 or later; in strict-feedback form step 1 sees x1 … x1 only"),
    (dict(g=lambda x, t: [1 + x[1] ** 2, 1.0]), r"g1 depends on x2 or later"),
])
def test_refusals_name_the_entry(kw, pattern):
    with pytest.raises(ParameterError, match=pattern):
        _sys(**kw)


def test_a_coupling_is_checked_from_the_initial_state():
    sysk = _sys(g=lambda x, t: [1.0, 2.0 - x[0]])  # fine at the origin, zero at x1 = 2
    with pytest.raises(ParameterError, match=r"coupling g2 is 0 at x = \(2, 0\)"):
        Plant(sysk, theta=[1.0], deadzone=DeadZone(1, 1, 0.5, -0.5), x0=[2.0, 0.0])


def test_paper_class_is_the_default():
    sysk = _sys()
    assert sysk.nominal_form and sysk.known([0.0, 0.0], 0.0) is None
    assert sysk.couplings([0.0, 0.0], 0.0) == [1.0, 1.0]
    np.testing.assert_array_equal(sysk.coupling_bound, [1.0, 1.0])


# -- scenario files ---------------------------------------------------------------------
MOTOR = """
name = "motor"
[plant]
order = 3
states = ["q", "w", "i"]
constants = { J = 0.05, B = 0.1, Kt = 0.6, Kb = 0.6, R = 2.0, L = 0.02 }
known = ["0", "-B/J * w", "-(R*i + Kb*w)/L"]
coupling = ["1", "Kt/J", "1/L"]
[plant.theta.gravity]
true = 19.6
min = 0.0
max = 40.0
phi = ["0", "-sin(q)", "0"]
[plant.deadzone]
mr = 1.0
ml = 1.0
br = 0.6
bl = -0.5
model = "known_slopes"
[reference]
expression = "0.5 * sin(t)"
[controller]
type = "rabc"
k = [30.0, 30.0, 30.0]
eps = 0.05
Gamma = 5.0
M = 1.0
Theta_max = 50.0
delta = { a3 = 1.0, a1 = 0.01, a2 = 1.0 }
[simulation]
t_final = 2.0
"""


def _motor(edits=None):
    from rabc.scenarios import loads
    text = MOTOR
    for old, new in (edits or {}).items():
        assert old in text, old  # an edit that misses its line would test nothing
        text = edit(text, old, new)
    return loads(text, "motor.toml")


def test_a_scenario_in_physical_units_is_the_python_system():
    sc = _motor()
    sysk = sc.system()
    x = [0.3, -0.2, 1.5]
    np.testing.assert_allclose([float(e) for e in sysk.known(x, 0.0)],
                               [0.0, -0.1 / 0.05 * -0.2, -(2.0 * 1.5 + 0.6 * -0.2) / 0.02])
    np.testing.assert_allclose([float(e) for e in sysk.couplings(x, 0.0)], [1.0, 12.0, 50.0])
    run = sc.simulate()
    assert run.success and run.certificate.ok, run.certificate.message


def test_a_drawn_constant_changes_the_plant_only():
    from rabc.scenarios import ScenarioRunner
    runner = ScenarioRunner(_motor())
    nominal, drawn = runner.run().result, runner.run({"plant.constants.R": 2.6}).result
    assert nominal.success and drawn.success
    np.testing.assert_array_equal(nominal["d3"], 0.0)  # the nominal model is the truth
    # R 0.6 Ω above the nominal model: f3 is off by -0.6 i / L, seen as the disturbance d3
    np.testing.assert_allclose(drawn["d3"], -0.6 * drawn["x3"] / 0.02, rtol=1e-9, atol=1e-12)
    # and the controller is the same function of the measured state
    law = runner.loop.law
    k = drawn.time.size // 2
    state = [drawn.states[j, k] for j in range(runner.loop.n_states)]
    r = [float(e) for e in runner.loop.reference.expressions(3, drawn.time[k])]
    gains = {nm: drawn.params[nm] for nm in law.params.names}
    out = law.evaluate(drawn.time[k], state[:3], state[3:], r, gains)
    assert out["v"] == pytest.approx(drawn["v"][k], rel=1e-12, abs=1e-12)


@pytest.mark.parametrize("edits, pattern", [
    ({'coupling = ["1", "Kt/J", "1/L"]': 'coupling = ["1", "Kt/J"]'},
     r"plant\.coupling: must be an array of order = 3 expressions \(g1 … g3, the couplings\)"),
    ({'known = ["0",': 'known = ["w",'},
     r"plant\.known\[0\]: known dynamics f1 uses w, a later state: in strict-feedback form "
     r"step 1 sees q and t only"),
    ({'coupling = ["1", "Kt/J",': 'coupling = ["1", "Kt/J * i",'},
     r"plant\.coupling\[1\]: coupling g2 uses i, a later state: in strict-feedback form step 2 "
     r"sees q, w and t only"),
    ({'coupling = ["1", "Kt/J",': 'coupling = ["1", "Kt/J * q",'},
     r"plant\.coupling: coupling g2 is 0 at x = \(0, 0, 0\)"),
    ({'coupling = ["1", "Kt/J",': 'coupling = ["1", "Kt/J * cos(q)",',
      "t_final = 2.0": "t_final = 2.0\nstate_bound = { q = 3.0 }"},
     r"plant\.coupling: coupling g2 changes sign at x = \(.*\) on the operating region"),
    ({'known = ["0", "-B/J * w", "-(R*i + Kb*w)/L"]': "known = 3"},
     r"plant\.known: must be an array of order = 3 expressions \(f1 … f3, the known "
     r"dynamics\), got an integer"),
])
def test_scenario_refusals_name_the_entry(edits, pattern):
    from rabc.scenarios import ScenarioError
    with pytest.raises(ScenarioError, match=pattern):
        _motor(edits).loop()


def test_avsc_cancels_the_known_dynamics_and_divides_by_the_input_gain():
    from rabc import AVSC

    def first_order(**kw):
        return StrictFeedbackSystem(n=1, phi=lambda x, t: [[ca.tanh(x[0] / 2)]],
                                    theta_min=[0.0], theta_max=[5.0],
                                    deadzone=DeadZoneModel.symmetric(1.0), **kw)

    paper = AVSC(b=2.0).synthesize(first_order())
    physical = AVSC(b=1.0).synthesize(first_order(f=lambda x, t: [0.7 * ca.sin(x[0])],
                                                  g=lambda x, t: [2.0]))
    rng = np.random.default_rng(3)
    for _ in range(5):
        t, x, xi = rng.uniform(0, 3), rng.uniform(-1, 1, 1), rng.uniform(0, 1, 3)
        r = rng.uniform(-1, 1, 2)
        ud_paper = paper.evaluate(t, x, xi, r)["u_d"]
        ud_phys = physical.evaluate(t, x, xi, r)["u_d"]
        # u_d = (ū − f_1)/(b g_1): the same ū, shifted by the known dynamics
        assert ud_phys == pytest.approx(ud_paper - 0.7 * np.sin(x[0]) / 2.0, rel=1e-12)
    with pytest.raises(ParameterError, match="positive input gain"):
        AVSC().synthesize(first_order(g=lambda x, t: [-1.0]))


def test_the_deployed_controllers_take_the_physical_state():
    """python-control and the stepping controller read the state as the plant writes it."""
    ct = pytest.importorskip("control")
    from rabc import ControllerRuntime, Discretisation, to_nlsys
    sc = _motor()
    law, ref = sc.law(), sc.reference()
    x = np.array([0.05, -0.1, 0.8])  # rad, rad/s, A
    t = 0.3
    r = [float(e) for e in ref.expressions(3, t)]
    want = law.evaluate(t, x, law.xi0, r)["v"]
    sys_ = to_nlsys(law, ref)
    assert isinstance(sys_, ct.NonlinearIOSystem)
    assert float(sys_.output(t, law.xi0, x)[0]) == pytest.approx(want, rel=1e-12)
    ctrl = ControllerRuntime(law, Discretisation(Ts=1e-3, method="euler"), reference=ref)
    assert ctrl.step(0.0, x) == pytest.approx(law.evaluate(0.0, x, law.xi0, [
        float(e) for e in ref.expressions(3, 0.0)])["v"], rel=1e-12)


def test_the_gain_hint_names_the_weight_c1_on_a_strongly_coupled_plant_and_its_value_works():
    # g1 = 20 (x2 in units twenty times smaller than ẋ1's): the cross term −c1 ḡ1/2 dominates
    sysk = physical_system(g1=lambda x, t: 20.0 + 0 * x[0])
    with pytest.warns(GainConditionWarning) as rec:
        law = RABC(**GAINS).synthesize(sysk)
    msg = str(rec[0].message)
    # Λ = [[8 c1, -10 c1], [-10 c1, 8 c2]] > 0  ⇔  c1 < 64/100 c2 (k1 k2 c2 > c1 ḡ1²/4)
    assert "set c[0] (c1) between 0 and 0.64, e.g. c1 = 0.32" in msg, msg
    assert "raise k[0] (k1) above 12.5" in msg and "raise c[1] (c2) above 1.56" in msg, msg
    for lv in law.gain_condition().levers():
        vals = {nm: list(GAINS[nm]) for nm in ("k", "c")}
        vals[lv.name][lv.index] = lv.value
        assert law.gain_condition(vals).ok, lv
        # and the controller built with it passes the strict check
        RABC(**{**GAINS, **vals}, strict=True).synthesize(sysk)


# -- sizes: units, derived defaults and what rabc check prints -----------------------------
def _sizes(out: str) -> dict[str, tuple[list[float], str]]:
    """``{name: (values, source)}`` of the lines ``rabc check`` prints under "sizes"."""
    import re
    got = {}
    lines = out.split("sizes the controller uses (unit; where each comes from):\n")[1]
    for ln in lines.splitlines():
        m = re.match(r"  (\w+) \(unit of [^)]*\): \[?([-0-9.e+, ]+)\]? \((.*)\)$", ln)
        if m:
            got[m.group(1)] = ([float(v) for v in m.group(2).split(",")], m.group(3))
    return got


def test_check_prints_the_sizes_the_built_controller_uses_and_where_each_comes_from(
        tmp_path, capsys):
    from rabc.cli import main
    from rabc.commands.simulate import build_loop, load_scenario
    text = edit(MOTOR, "t_final = 2.0", "t_final = 2.0\nstate_bound = { q = 3.0, w = 40.0 }")
    text = edit(text, "eps = 0.05\n", "")  # eps and the widths unset: sized from the file
    f = tmp_path / "motor.toml"
    f.write_text(text)
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr().out
    sizes = _sizes(out)
    law = build_loop(load_scenario(str(f)), "check").law
    d = law.params.defaults
    # the rules, computed here from the file's own numbers
    expected = {"width_theta": [0.01 * (40.0 - 0.0)],          # box of gravity [0, 40]
                "width_Theta": [0.01 * 50.0] * 3,              # [Theta_min, Theta_max] = [0, 50]
                "eps": [0.01 * (0.6 - -0.5)],                  # the dead band br - bl
                "Theta_max": [50.0] * 3}
    for nm, vals in expected.items():
        np.testing.assert_allclose(sizes[nm][0], vals, rtol=1e-3)
        np.testing.assert_allclose(np.atleast_1d(d[nm]), vals, rtol=1e-12)  # used by the law
    assert sizes["width_theta"][1].startswith("derived: 1% of each box")
    assert sizes["eps"][1] == "derived: 1% of the dead band br - bl"
    assert sizes["Theta_max"][1] == "file"
    # δ_i: the file sets it; δ(0) and δ(t_final) as the law evaluates them
    line = next(ln for ln in out.splitlines() if ln.startswith("  δ_i(t)"))
    assert line == ("  δ_i(t) (unit of x_i): δ(0) = [1, 1, 1], δ(t_final = 2 s) = "
                    "[0.9615, 0.9615, 0.9615] (file)"), line
    np.testing.assert_allclose(d["delta_a3"] / (d["delta_a1"] * 4 + d["delta_a2"]), 1 / 1.04)
    # δ unset: it follows the declared region of each state (x3 has none: the default)
    f.write_text(edit(text, "delta = { a3 = 1.0, a1 = 0.01, a2 = 1.0 }\n", ""))
    assert main(["check", str(f)]) == 0
    line = next(ln for ln in capsys.readouterr().out.splitlines() if "δ_i(t)" in ln)
    assert line.startswith("  δ_i(t) (unit of x_i): δ(0) = [3, 40, 5000], δ(t_final = 2 s) = "
                           "[0.6, 8, 1000] (derived: B_i / (t² + 1)"), line
    np.testing.assert_allclose(build_loop(load_scenario(str(f)), "check").law.params
                               .defaults["delta_a3"], [3.0, 40.0, 5000.0])


def test_check_prints_the_sample_time_the_auto_dead_band_and_the_filters(tmp_path, capsys):
    from rabc.cli import main
    from rabc.commands.simulate import build_loop, load_scenario
    text = edit(MOTOR, "t_final = 2.0", "t_final = 2.0\nsample_time = 0.002\nnoise = 1e-4")
    text = edit(text, 'type = "rabc"', 'type = "cf-rabc"\nzeta = 2.0\nwidth_theta = 0.3')
    text = text.replace("[simulation]", '[controller.adaptation]\ndeadband = "auto"\n\n'
                                        "[simulation]")
    f = tmp_path / "motor.toml"
    f.write_text(text)
    assert main(["check", str(f)]) == 0
    out = capsys.readouterr().out
    law = build_loop(load_scenario(str(f)), "check").law
    d = law.params.defaults
    assert "  Ts = 0.002 s (file)" in out
    assert ("  dead-band (auto): d_i = 3 σ_(z_i) from the declared noise σ = [0.0001, 0.0001, "
            "0.0001] ([simulation] noise); d_1 = 0.0003 (unit of x_1)") in out, out
    np.testing.assert_allclose(d["noise"], 1e-4)
    line = next(ln for ln in out.splitlines() if ln.startswith("  filters:"))
    shown = [float(v) for v in line.split("ω_n = [")[1].split("]")[0].split(",")]
    np.testing.assert_allclose(shown, d["omega_n"], rtol=1e-3)
    assert "(derived: the stable default of k and ζ), ζ = [2, 2] (file)" in line, line
    # a value the file sets is used as written
    assert _sizes(out)["width_theta"] == ([0.3], "file")
    np.testing.assert_array_equal(d["width_theta"], [0.3])


def test_the_paper_examples_keep_the_paper_s_sizes():
    from rabc.study import example1, example2
    for ex in (example1, example2):
        spec = ex.rabc()
        assert (spec.width_theta, spec.width_Theta, spec.width_eta) == (0.1, 0.1, 0.1)
        assert spec.delta == Delta(5000.0, 1.0, 1.0)
