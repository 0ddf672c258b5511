"""Adaptation under noise: the dead-band, leakage, the dead-zone box and the certificate."""

import casadi as ca
import numpy as np
import pytest
from edits import edit
from scipy.integrate import quad

from benchmarks.designs.adaptation import measure, scenario
from rabc import certify, simulate_sampled
from rabc.design.adaptation import Adaptation, deadband_factor, noise_mean
from rabc.errors import ParameterError
from rabc.model.deadzone import DeadZoneModel
from rabc.scenarios import ScenarioError, load, loads
from rabc.simulation.closedloop import ClosedLoop
from rabc.study import example2


def _with(table: str, base: str = "example2") -> str:
    return f'base = "{load(base).sources[0]}"\nname = "x"\n[controller.adaptation]\n{table}\n'


def test_deadband_factor_is_off_below_d_on_above_2d_and_smooth():
    z, d = ca.SX.sym("z"), 0.5
    s = deadband_factor(z, d, 3)
    f = ca.Function("f", [z], [s, ca.jacobian(s, z), ca.jacobian(ca.jacobian(s, z), z)])
    for zz in (0.0, 0.3, -0.49, 1.0001, -2.0, 5.0):
        v, d1, d2 = (float(x) for x in f(zz))
        assert v == (0.0 if abs(zz) <= d else 1.0) and d1 == 0.0 and d2 == 0.0
    # between the joins: increasing, derivative matches a central difference
    zs = np.linspace(0.51, 0.99, 25)
    vals = np.array([float(f(x)[0]) for x in zs])
    assert np.all(np.diff(vals) > 0)
    h = 1e-6
    fd = (float(f(0.7 + h)[0]) - float(f(0.7 - h)[0])) / (2 * h)
    assert abs(fd - float(f(0.7)[1])) < 1e-6 * abs(fd)
    assert float(deadband_factor(1e-12, 0.0, 3)) == 1.0  # d = 0: the law unchanged


def test_zero_modification_is_the_paper_law_bit_for_bit():
    sc = example2.scenario()
    law = example2.rabc(adaptation=Adaptation()).synthesize(example2.system())
    r1 = ClosedLoop(sc.plant(), law, sc.reference()).simulate(10.0)
    r0 = example2.loop("rabc").simulate(10.0)
    for nm in r0.signals:
        assert np.array_equal(r0.signals[nm], r1.signals[nm]), nm


def test_deadzone_box_of_every_model():
    m = DeadZoneModel.known_slopes(2.0, 0.5, br_max=4.0, bl_min=-6.0)
    assert m.eta_min.tolist() == [0.0, -3.0] and m.eta_max.tolist() == [8.0, 0.0]
    s = DeadZoneModel.symmetric(1.0, b_max=3.0)
    assert s.eta_min.tolist() == [0.0] and s.eta_max.tolist() == [3.0]
    assert DeadZoneModel.known_slopes(1.0, 1.0).eta_min is None  # no bounds declared
    with pytest.raises(ParameterError, match="together"):
        DeadZoneModel.known_slopes(1.0, 1.0, br_max=4.0)


def test_scenario_table_defaults_and_auto():
    sc = loads(_with('deadband = "auto"'), name="x.toml")  # continuous: no noise declared
    p = sc.law().params.defaults
    assert p["noise"].tolist() == [0.0, 0.0] and p["deadband"].tolist() == [0.0, 0.0]
    # the box: twice the wider nominal breakpoint, 2 max(5, 3) = 10 on each side
    assert p["eta_min"].tolist() == [0.0, -10.0] and p["eta_max"].tolist() == [10.0, 0.0]
    tp = loads(_with('deadband = "auto"\nleakage = 0.01\nbr_max = 8.0\nbl_min = -4.0',
                     "tune-example2"), name="x.toml").law().params.defaults
    assert tp["noise"].tolist() == [1e-4, 1e-4]
    assert tp["eta_max"].tolist() == [8.0, 0.0] and tp["eta_min"].tolist() == [0.0, -4.0]
    assert tp["leakage"].tolist() == [0.0, 0.01, 0.01, 0.01, 0.01]  # none on θ̂
    assert sc.controller().adaptation.Theta_law == "compensate"
    dead = loads(_with('deadband = "auto"\nTheta_law = "deadband"'), name="x.toml")
    assert dead.controller().adaptation.Theta_law == "deadband"
    with pytest.raises(ParameterError, match="Theta_law"):
        Adaptation(Theta_law="off")
    with pytest.raises(ParameterError, match="noise_factor"):
        Adaptation(noise_factor=0.0)
    # a number is tunable: it is a numeric field of the scenario
    sc2 = loads(_with("deadband = 0.002"), name="x.toml")
    assert "controller.adaptation.deadband" in sc2.numeric_fields()
    assert sc2.with_values({"controller.adaptation.deadband": 0.004}).law().params.defaults[
        "deadband"].tolist() == [0.004, 0.004]


@pytest.mark.parametrize("table, match", [
    ('deadband = "on"', "deadband"),
    ("deadband = -1.0", "deadband"),
    ("leakage = -0.1", "leakage"),
    ("br_max = 3.0", "bl_min"),
    ("deadbnad = 1.0", "did you mean 'deadband'"),
    ('Theta_law = "dead-band"', "did you mean 'deadband'"),
])
def test_scenario_table_errors(table, match):
    with pytest.raises(ScenarioError, match=match):
        loads(_with(table), name="x.toml")


def test_all_unknown_keeps_its_own_box():
    text = edit(_with("br_max = 3.0\nbl_min = -3.0"), "[controller.adaptation]",
                '[plant.deadzone]\nmodel = "all_unknown"\nm_min = 0.5\nm_max = 2.0\nb_max = 8.0\n'
                "[controller.adaptation]")
    with pytest.raises(ScenarioError, match="all_unknown"):
        loads(text, name="x.toml")


@pytest.mark.slow
def test_boxes_hold_under_10x_noise_and_the_modified_inequality_holds():
    sc = scenario("auto", noise_scale=10.0)
    loop = sc.loop()
    res = simulate_sampled(loop, 40.0, options=sc.sampled.replace(seed=5))
    assert res.success, res.message
    prm = loop.law.params.defaults
    boxes = {"theta_hat": ("theta_min", "theta_max", "width_theta"),
             "Theta_hat": ("Theta_min", "Theta_max", "width_Theta"),
             "eta_hat": ("eta_min", "eta_max", "width_eta")}
    for b, (lo, hi, w) in boxes.items():
        for j in range(prm[lo].size):
            x = res.signals[f"{b}[{j}]"]
            assert prm[lo][j] - prm[w][j] <= x.min() and x.max() <= prm[hi][j] + prm[w][j]
    # the dead-band is at work on most of the run (the modified laws are what is certified)
    gain = np.vstack([res.signals[f"adapt_gain[{m}]"] for m in range(5)])
    assert np.mean(gain < 1.0) > 0.5
    cert = certify(loop, res)
    assert cert.ok, cert.message
    assert np.all(cert.margin_57 >= -cert.tol_57) and np.all(cert.margin_58 >= -cert.tol_58)


def test_noise_mean_against_closed_form_and_quadrature():
    """``E f(n)`` of the two Θ̂ laws: ``σ sqrt(2/π)`` and a 32-point Gauss–Hermite rule for
    ``z tanh(z/δ)``, against SciPy's adaptive quadrature of the Gaussian integral."""
    sig = 0.02
    assert float(noise_mean(sig)) == pytest.approx(sig * np.sqrt(2 / np.pi), rel=1e-15)
    x = ca.MX.sym("x")
    for ratio, rel in ((100.0, 1e-9), (10.0, 1e-9), (1.0, 1e-6), (0.1, 0.02)):
        dl = ratio * sig
        ref = quad(lambda n, dl=dl: n * np.tanh(n / dl) * np.exp(-n**2 / (2 * sig**2))
                   / (sig * np.sqrt(2 * np.pi)), -12 * sig, 12 * sig, points=[0.0])[0]
        val = float(ca.Function("m", [x], [noise_mean(x, dl)])(sig))
        assert val == pytest.approx(ref, rel=rel), ratio


def test_compensated_Theta_law_has_zero_mean_under_pure_noise():
    """At zero tracking error, 40 000 noisy measurements: the compensated κ̇_2 averages to 0
    within four standard errors; the paper's law averages to γ_2 c_2 σ_z sqrt(2/π) > 0."""
    sig = np.array([1e-4, 1e-4])
    law = example2.rabc(adaptation=Adaptation(noise=sig)).synthesize(example2.system())
    t, N = 30.0, 40000
    r = np.array([0.5, 0.3, -0.2])  # y_d and two derivatives at t (any values)
    x = np.array([r[0], r[1]])  # z_1 = 0 and, with θ̂ = Θ̂ = 0, α_1 = ẏ_d: z_2 = 0
    xm = x[:, None] + sig[:, None] * np.random.default_rng(3).standard_normal((2, N))
    f = law.function.map(N)
    _, xi_dot, sg = f(t, xm, np.tile(law.xi0[:, None], N), np.tile(r[:, None], N),
                      np.tile(law.params.pack()[:, None], N))
    xi_dot, sg = np.asarray(xi_dot), np.asarray(sg)
    k2 = law.states.index("kappa", 1)
    law0 = sg[law.signal_names.index(f"adapt_law[{k2}]")]
    comp = xi_dot[k2]
    sz = np.hypot(sig[1], 200.0 * sig[0])  # ∂α_1/∂x_1 = -k_1 here
    assert law0.mean() == pytest.approx(7.0 * sz * np.sqrt(2 / np.pi), rel=0.02)
    assert abs(comp.mean()) <= 4 * comp.std() / np.sqrt(N)


@pytest.mark.slow
def test_estimates_do_not_drift_under_noise():
    """tune-example2, the paper's gains, deadband = "auto", two seeds
    (benchmarks/designs/adaptation.py runs 20), against the paper's law's noiseless run: θ̂
    and η̂ within 25 % at 80 s, Θ̂_2 grows no faster over [50, 80] s than without noise, and
    max |e| over [50, 80] s is below the paper's law's on the same seeds. Theta_law =
    "deadband" keeps the command's chatter from growing (its price: Θ̂ stops at a third, a
    larger error)."""
    paper, rows0 = measure(None, [0, 1])
    _, rows = measure("auto", [0, 1])
    for r, r0 in zip(rows, rows0, strict=True):
        for nm in ("theta_hat[0]", "eta_hat[0]", "eta_hat[1]"):
            assert abs(r[nm] - paper[nm]) <= 0.25 * abs(paper[nm]), (nm, r[nm], paper[nm])
        assert 0 < r["Theta2_slope_50_80"] <= paper["Theta2_slope_50_80"]
        assert r["max_e_50_80"] < r0["max_e_50_80"]
    _, rows = measure({"Theta_law": "deadband"}, [0, 1])
    for r in rows:
        assert r["tv_50_80"] <= 1.2 * r["tv_10_20"]
        assert all(abs(r[nm] - paper[nm]) <= 0.25 * abs(paper[nm])
                   for nm in ("theta_hat[0]", "eta_hat[0]", "eta_hat[1]"))


def test_continuous_auto_is_the_paper_law_up_to_the_box():
    """No noise declared: "auto" is d = 0; only the new dead-zone box can act (it does not
    bind after the first seconds), so max |e| over [50, 80] s stays within 1 %."""
    r = loads(_with('deadband = "auto"'), name="x.toml").simulate(certificate=False).result
    r0 = load("example2").simulate(certificate=False).result
    e, e0 = r.max_abs_error(50, 80), r0.max_abs_error(50, 80)
    assert abs(e - e0) <= 0.01 * e0


def test_smooth_Theta_law_of_a_third_order_chain_is_compensated_and_certified():
    """n = 3: step 1 uses the smooth law z tanh(z/δ) (§6); its logged compensation is
    γ c E[n tanh(n/δ)] (SciPy quadrature of the Gaussian integral, σ_{z_1} = σ_1), and the
    certificate's modified inequality holds on the run (noise declared, none injected)."""
    from rabc.design.rabc import RABC
    from rabc.model.delta import Delta
    from rabc.model.plant import DeadZone, Plant
    from rabc.model.reference import Reference
    from rabc.model.system import StrictFeedbackSystem

    n, sig = 3, 1e-3
    system = StrictFeedbackSystem(
        n=n, phi=lambda x, t: [[ca.tanh(x[i])] for i in range(n)], theta_min=[0.0],
        theta_max=[2.0], deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    plant = Plant(system, theta=[0.5], deadzone=DeadZone(1.0, 1.0, 0.2, -0.1), x0=[0.0] * n,
                  disturbance=lambda x, t, c: [0.1 * ca.sin(t)] * n, constants={})
    law = RABC(k=5.0, c=1.0, k_s=1.0, Gamma=2.0, gamma=1.0, M=1.0, eps=0.05,
               delta=Delta(1.0, 1.0, 1.0), Theta_max=10.0,
               adaptation=Adaptation(noise=sig)).synthesize(system)
    loop = ClosedLoop(plant, law, Reference(lambda t: 0.5 * ca.sin(t)))
    res = loop.simulate(3.0)
    assert res.success, res.message
    k1 = law.states.index("kappa", 0)
    for j in (0, res.time.size // 2, -1):
        dl = float(res.signals["delta1"][j])
        ref = quad(lambda x, dl=dl: x * np.tanh(x / dl) * np.exp(-x**2 / (2 * sig**2))
                   / (sig * np.sqrt(2 * np.pi)), -12 * sig, 12 * sig, points=[0.0])[0]
        assert res.signals[f"adapt_bias[{k1}]"][j] == pytest.approx(ref, rel=1e-6)
    cert = certify(loop, res)
    assert cert.ok, cert.message
