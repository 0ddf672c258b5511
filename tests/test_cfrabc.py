"""CF-RABC: the command-filtered design (docs/theory.md §6a) and its certificate."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from rabc import (
    CFRABC,
    ClosedLoop,
    ControllerRuntime,
    DeadZone,
    DeadZoneModel,
    Delta,
    Discretisation,
    Plant,
    Reference,
    StrictFeedbackSystem,
    certify,
    to_nlsys,
)
from rabc.design.cfrabc import CFRABC as CF
from rabc.errors import ParameterError
from rabc.scenarios import load, loads
from rabc.simulation.sampled import simulate_sampled
from rabc.study import example1, example2

SHARED = ("k", "c", "k_s", "eps", "Theta_min", "Theta_max", "theta_hat0", "Theta_hat0",
          "eta_hat0", "Gamma", "gamma", "M", "delta")


def cf_loop(mod, **changes) -> ClosedLoop:
    """The example's loop with CF-RABC and the file's RABC gains."""
    rab = mod.scenario().controller()
    spec = CFRABC(**{**{k: getattr(rab, k) for k in SHARED}, **changes})
    sys_ = mod.system()
    return ClosedLoop(mod.plant(sys_), spec.synthesize(sys_), mod.reference())


def chain_loop(n: int, **spec) -> ClosedLoop:
    """A chain of integrators with ``φ_i = tanh(x_i)`` and a small ``δ`` (as in
    tests/test_certificate.py), with CF-RABC."""
    system = StrictFeedbackSystem(
        n=n, phi=lambda x, t: [[ca.tanh(x[i])] for i in range(n)],
        theta_min=[0.0], theta_max=[2.0], deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    plant = Plant(system, theta=[0.5], deadzone=DeadZone(1.0, 1.0, 0.2, -0.1), x0=[0.0] * n,
                  disturbance=lambda x, t, c: [c["A"] * ca.sin(t)] * n, constants={"A": 0.1})
    law = CFRABC(k=5.0, Gamma=2.0, eps=0.05, delta=Delta(1.0), **spec).synthesize(system)
    return ClosedLoop(plant, law, Reference(lambda t: 0.5 * ca.sin(t)))


def mutated(loop: ClosedLoop, change) -> ClosedLoop:
    """The loop with ``xi_dot`` (or ``xi``) of the law rewritten by ``change``."""
    law, f = loop.law, loop.law.function
    args = [ca.MX.sym(nm, f.size1_in(i)) for i, nm in enumerate(f.name_in())]
    g = ca.Function(f.name(), args, change(law, f, *args), f.name_in(), f.name_out())
    return ClosedLoop(loop.plant, dataclasses.replace(law, function=g), loop.reference)


def flip(state):
    def change(law, f, t, x, xi, r, p):
        v, xid, sig = f(t, x, xi, r, p)
        sign = np.ones(law.n_states)
        sign[law.state_names.index(state)] = -1.0
        return [v, xid * ca.DM(sign), sig]
    return change


def drop_xi(law, f, t, x, xi, r, p):
    """The law computes z̄ = z̃: the compensating signals are never subtracted."""
    keep = np.ones(law.n_states)
    keep[law.states["xi"].slice] = 0.0
    return list(f(t, x, xi * ca.DM(keep), r, p))


def wrong_filter_gain(law, f, t, x, xi, r, p):
    """ξ_1 filtered with the gain 0.2 k_1 instead of k_1 (ξ̇_1 = −0.2 k_1 ξ_1 + …)."""
    v, xid, sig = f(t, x, xi, r, p)
    i = law.states.index("xi", 0)
    k1 = p[law.params.slice("k").start]
    d = ca.DM.zeros(law.n_states)
    d[i] = 1.0
    return [v, xid + 0.8 * k1 * xi[i] * d, sig]


@pytest.fixture(scope="module")
def ex2_run():
    loop = cf_loop(example2)
    return loop, loop.simulate(80.0)


@pytest.mark.parametrize("mod", [example1, example2])
def test_certificate_holds_on_the_paper_examples(mod, ex2_run):
    loop, res = ex2_run if mod is example2 else (cf_loop(mod),) * 2
    if mod is example1:
        res = loop.simulate(80.0)
    cert = certify(loop, res)
    assert res.success and cert.applies
    assert cert.ok, cert.message
    assert cert.message.startswith("the CF-RABC bound holds")
    # Λ is diagonal: λ_min = min k_i c_i
    prm = loop.law.params.defaults
    assert cert.lambda_min == pytest.approx(np.min(prm["k"] * prm["c"]))


def test_certificate_holds_on_a_third_order_plant():
    loop = chain_loop(3)
    cert = certify(loop, loop.simulate(20.0))
    assert cert.ok, cert.message


def test_V_dot_integrates_to_the_change_of_V(ex2_run):
    """The chain-rule V̇ against the change of V along the run (an independent reference)."""
    loop, res = ex2_run
    cert = certify(loop, res)
    t, m = cert.time, cert.time <= 10.0
    integral = np.concatenate([[0.0], np.cumsum(0.5 * (cert.V_dot[1:] + cert.V_dot[:-1])
                                                * np.diff(t))])
    err = np.abs((integral - (cert.V - cert.V[0]))[m])
    assert np.max(err) <= 1e-2 * np.max(np.abs(cert.V[m] - cert.V[0])) + 1e-9


#: gains low enough that the filter's error is not dominated by k_i z̃_i², and a small δ(t), so
#: that the robust terms' allowance cannot hide a missing term (the paper's δ = 5000/(t² + 1)
#: leaves room for a flipped sign, as for RABC)
MUT = dict(k=[5.0, 5.0], omega_n=10.0, zeta=1.0, delta=Delta(1e-2))


def test_unmutated_loop_with_small_delta_holds():
    loop = cf_loop(example2, **MUT)
    cert = certify(loop, loop.simulate(10.0))
    assert cert.ok, cert.message


@pytest.mark.parametrize("change", [flip("vartheta[0]"), flip("kappa[1]"), drop_xi,
                                    wrong_filter_gain],
                         ids=["flipped-theta-law", "flipped-Theta-law", "dropped-xi",
                              "wrong-filter-gain"])
def test_certificate_fails_under_mutations(change):
    loop = mutated(cf_loop(example2, **MUT), change)
    res = loop.simulate(10.0)
    cert = certify(loop, res)
    assert not cert.ok and not cert.bounds_hold, cert.message


def test_compensating_signal_falls_as_one_over_omega_n():
    """ξ = O(1/ω_n): max |ξ_1| over [50, 80] s times ω_n is constant; max |e| falls with ω_n
    towards max |z̄_1|, the compensated error."""
    rows = []
    for om in (150.0, 300.0, 600.0):
        res = cf_loop(example2, omega_n=om, zeta=1.0).simulate(80.0)
        w = res.time >= 50.0
        rows.append([om, *(np.max(np.abs(res.signals[nm][w])) for nm in ("xi1", "z1",
                                                                         "zbar1"))])
    om, xi1, e, zb = np.array(rows).T
    assert np.ptp(xi1 * om) <= 0.05 * np.mean(xi1 * om)
    assert np.all(np.diff(e) < 0)
    # what is left of the error beyond z̄_1 falls like 1/ω_n too (within 2 % measured)
    extra = e - zb
    assert np.all(np.abs(extra * om / np.mean(extra * om) - 1) <= 0.05)
    # max |e| itself does not: it levels at the compensated error, the floor (docs/cf-rabc.md)
    assert np.all(e > zb) and e[0] / e[-1] < 0.5 * om[-1] / om[0]


def test_max_error_falls_as_one_over_omega_n_where_the_filter_dominates():
    """With a well-damped filter (ζ = 3, stable above k_1/(2ζ) = 33 rad/s) slow enough to
    dominate the compensated error, max |e| over [50, 80] s itself falls as 1/ω_n."""
    om = np.array([40.0, 80.0, 160.0])
    e, xi1, zb = np.array([[np.max(np.abs(r.signals[nm][r.time >= 50.0]))
                            for nm in ("z1", "xi1", "zbar1")]
                           for r in (cf_loop(example2, omega_n=w, zeta=3.0).simulate(80.0)
                                     for w in om)]).T
    assert np.all(xi1 > 3.0 * zb)  # the filter's share dominates
    assert np.all(np.diff(e) < 0)
    assert np.all(np.abs(e * om / np.mean(e * om) - 1.0) <= 0.1)  # measured: within 9 %
    slope = np.polyfit(np.log(om), np.log(e), 1)[0]
    assert -1.0 <= slope <= -0.8, slope  # measured: -0.88


def test_no_derivative_of_a_virtual_control_the_cost_is_linear_in_n():
    """Instructions of the law per order: a constant increment per step (RABC's grow by a
    factor)."""
    counts = []
    for n in (2, 4, 8):
        law = chain_loop(n).law
        counts.append(law.function.expand().n_instructions())
    d1, d2 = counts[1] - counts[0], (counts[2] - counts[1]) / 2
    assert d2 <= 1.5 * d1


def test_toml_type_and_defaults():
    sc = loads(f'base = "{load("example2").sources[0]}"\nname = "cf"\n'
               '[controller]\ntype = "cf-rabc"\nomega_n = 300.0\n', name="cf.toml")
    law = sc.law()
    assert law.name == "cf_rabc"
    assert law.params.defaults["omega_n"].tolist() == [300.0]
    # default ω_i = k_i / ζ_i
    law = CF(k=[200.0, 20.0], zeta=2.0).synthesize(example2.system())
    assert law.params.defaults["omega_n"].tolist() == [100.0]
    with pytest.raises(ValueError, match="omega_n"):
        CF(k=1.0, omega_n=-1.0).synthesize(example2.system())


def test_saturation_feeds_the_last_compensating_signal():
    """With v_max declared, the command stays within it and ξ_n takes up û − u_d; the
    certificate (with û as the actuator output) holds."""
    loop = cf_loop(example2, v_max=6.0)
    res = loop.simulate(20.0)
    assert res.success
    assert np.max(np.abs(res.signals["v"])) <= 6.0 + 1e-12
    assert "xi2" in loop.law.state_names and np.max(np.abs(res.signals["xi2"])) > 0.1
    cert = certify(loop, res)
    assert cert.ok, cert.message


def test_delta_min_gives_the_ultimate_bound():
    loop = cf_loop(example2, delta_min=0.5)
    res = loop.simulate(40.0)
    cert = certify(loop, res)
    assert cert.ok, cert.message
    prm = loop.law.params.defaults
    assert cert.ultimate_bound == pytest.approx(np.sum(prm["c"] * 0.5 / prm["k_s"]))
    assert np.all(np.asarray(res.signals["delta1"]) >= 0.5)


def test_sampled_runtime_export_and_nlsys(tmp_path):
    """CF-RABC goes wherever RABC goes: sampled runs with noise, the stepping controller,
    the C export and python-control."""
    loop = cf_loop(example2)
    res = simulate_sampled(loop, 2.0, Ts=1e-3, noise=1e-4, saturation=20.0,
                           plant_integrator="rk4")
    assert res.success, res.message
    ctrl = ControllerRuntime(loop.law, Discretisation(1e-3, "euler"),
                             reference=loop.reference)
    v = ctrl.step(0.0, [0.1, 0.0])
    assert np.isfinite(v)
    from rabc import export_c
    files = export_c(loop.law, tmp_path, reference=loop.reference, report=False)
    assert any(str(f).endswith(".c") for f in files)
    sys_ = to_nlsys(loop.law, loop.reference)
    assert sys_.nstates == loop.law.n_states


def test_rabc_delta_min_keeps_the_paper_design_by_default_and_bounds_the_gain():
    law = example2.rabc().synthesize(example2.system())
    assert "delta_min" not in law.params.names and law.certificate.delta_floor is None
    loop = example2.loop("rabc", delta_min=[0.5, 0.5])
    res = loop.simulate(40.0)
    cert = certify(loop, res)
    assert cert.ok, cert.message
    assert np.min(np.asarray(res.signals["delta2"])) >= 0.5
    # (58-δ): V(t) + ∫ZᵀΛZ <= V(0) + Σ (c/k_s) ∫δ; the mean of ZᵀΛZ is then below ρ + V(0)/t
    # + the decaying part: at 40 s, well below the bound of the paper's δ without a floor
    prm = loop.law.params.defaults
    assert cert.ultimate_bound == pytest.approx(np.sum(prm["c"] * 0.5 / prm["k_s"]))


def test_modified_adaptation_keeps_the_certificate():
    """A dead-band on z̄ and leakage (docs/theory.md §7a): the certificate checks (57') with
    their terms, and holds."""
    from rabc.design.adaptation import Adaptation

    loop = cf_loop(example2, adaptation=Adaptation(deadband=1e-4, leakage=0.01))
    assert "adapt_gain" in loop.law.signals
    res = loop.simulate(20.0)
    cert = certify(loop, res)
    assert cert.ok, cert.message
    assert np.min(np.asarray(res.signals["adapt_gain[0]"])) < 1.0  # the dead-band acted


# -- filter limits and the default filter frequencies -------------------------------------------
def test_filter_limits_bound_the_filter_and_keep_the_certificate():
    """Example 2 with limits that bind: the filter's output and rate stay within them (the
    smooth saturation), ξ_1 takes up what they withhold, and (57-CF) still holds."""
    loop = cf_loop(example2, xc_max=0.8, xc_dot_max=2.0)
    free = cf_loop(example2).simulate(20.0)
    res = loop.simulate(20.0)
    assert res.success, res.message
    s = res.signals
    assert np.max(np.abs(free.signals["alpha1"])) > 0.8  # the limits bind on this run
    assert np.max(np.abs(free.signals["x2c_dot"])) > 2.0
    # to the integrator's tolerance: x_{2,c} approaches L tanh(α/L) < L from below
    assert np.max(np.abs(s["x2c"])) <= 0.8 * (1 + 1e-6)
    assert np.max(np.abs(s["x2c_dot"])) <= 2.0 * (1 + 1e-6)
    assert np.max(np.abs(s["xi1"])) > 10 * np.max(np.abs(free.signals["xi1"]))
    cert = certify(loop, res)
    assert cert.ok, cert.message


def test_far_limits_reproduce_the_unlimited_filter_and_no_limits_change_nothing():
    """L tanh(u/L) -> u as L grows: limits far above the signals give the unlimited run to
    within the integrator's tolerance; without limits the law has no limit parameters."""
    free = cf_loop(example2)
    assert "xc_max" not in free.law.params.names
    assert "xc_dot_max" not in free.law.params.names
    a, b = free.simulate(5.0), cf_loop(example2, xc_max=1e6, xc_dot_max=1e8).simulate(5.0)
    assert np.max(np.abs(a["z1"] - b["z1"])) <= 1e-6 * np.max(np.abs(a["z1"])) + 1e-9
    with pytest.raises(ValueError, match="xc_dot_max"):
        CF(k=1.0, xc_dot_max=0.0).synthesize(example2.system())
    with pytest.raises(ValueError, match="xc_max"):
        CF(k=1.0, xc_max=[1.0, 2.0]).synthesize(example2.system())


def test_filter_limits_from_toml():
    sc = loads(f'base = "{load("example2").sources[0]}"\nname = "cf"\n'
               '[controller]\ntype = "cf-rabc"\nxc_max = 3.0\nxc_dot_max = 50.0\n',
               name="cf.toml")
    prm = sc.law().params.defaults
    assert prm["xc_max"].tolist() == [3.0] and prm["xc_dot_max"].tolist() == [50.0]


def full_linear_loop(n: int, k: float, om: float, ze: float) -> np.ndarray:
    """The Jacobian of the whole nominal CF loop on a chain of integrators (plant, filters,
    ξ; y_d = 0, estimates exact), written from docs/theory.md §6a independently of the
    reduced matrix of ``default_omega``."""
    x, q, pp, xi = (ca.SX.sym(nm, m) for nm, m in (("x", n), ("q", n - 1), ("p", n - 1),
                                                    ("xi", n - 1)))
    xc, xcd = [0] + [q[i] for i in range(n - 1)], [0] + [pp[i] for i in range(n - 1)]
    comp = [xi[i] for i in range(n - 1)] + [0]
    z = [x[i] - xc[i] for i in range(n)]
    zb = [z[i] - comp[i] for i in range(n)]
    al = [xcd[i] - k * z[i] - (zb[i - 1] if i else 0) for i in range(n)]
    f = ca.vertcat(*[x[i + 1] for i in range(n - 1)], al[-1], pp,
                   *[-2 * ze * om * pp[i] - om ** 2 * (q[i] - al[i]) for i in range(n - 1)],
                   *[-k * comp[i] + comp[i + 1] + q[i] - al[i] for i in range(n - 1)])
    s = ca.vertcat(x, q, pp, xi)
    return np.array(ca.Function("J", [s], [ca.jacobian(f, s)])(np.zeros(s.shape[0])))


@pytest.mark.parametrize("n", [2, 3, 5, 8])
def test_default_filter_frequency_is_twice_the_stability_boundary(n):
    from rabc.design.cfrabc import default_omega

    k, ze = 2.0, 1.5
    om = default_omega([k] * (n - 1), [ze] * (n - 1))
    assert np.ptp(om) == 0.0 and om[0] >= k / ze
    if n == 2:
        assert om[0] == k / ze  # Routh: the boundary is k/(2ζ)
    else:
        def abscissa(w):
            return np.max(np.linalg.eigvals(full_linear_loop(n, k, w, ze)).real)
        # the boundary is om/2: unstable just below it, stable above it
        assert abscissa(0.49 * om[0]) > 0 > abscissa(0.51 * om[0])
        assert abscissa(om[0]) < 0
    assert default_omega([200.0], [1.5]).tolist() == [200.0 / 1.5]  # Example 2, unchanged


@pytest.mark.parametrize("n", [2, 3, 5])
def test_omega_scale_follows_k_and_zeta_and_keeps_the_loop_stable(n):
    """``omega_scale`` multiplies the default frequency: above 0.5 the nominal loop (the
    whole Jacobian, written independently) is stable for any gain and damping."""
    from rabc.design.cfrabc import default_omega

    rng = np.random.default_rng(n)
    for k, ze in zip(10 ** rng.uniform(0.0, 2.5, 4), rng.uniform(0.5, 3.0, 4), strict=True):
        om = default_omega([k] * (n - 1), [ze] * (n - 1))[0]
        assert np.max(np.linalg.eigvals(full_linear_loop(n, k, 0.6 * om, ze)).real) < 0
        if n == 2:  # Routh: unstable below half the default
            assert np.max(np.linalg.eigvals(full_linear_loop(n, k, 0.45 * om, ze)).real) > 0
    law = CF(k=[200.0, 20.0], zeta=2.0, omega_scale=1.5).synthesize(example2.system())
    assert law.params.defaults["omega_n"].tolist() == [1.5 * 100.0]
    sc = loads(f'base = "{load("example2").sources[0]}"\nname = "cf"\n[controller]\n'
               'type = "cf-rabc"\nomega_scale = 2.0\n', name="cf.toml")
    assert sc.law().params.defaults["omega_n"].tolist() == [2.0 * 200.0 / 1.5]
    assert sc.with_values({"controller.k[0]": 300.0}).law().params.defaults[
        "omega_n"].tolist() == [2.0 * 300.0 / 1.5]  # a tuned gain moves the filter with it
    with pytest.raises(ValueError, match="give omega_n or omega_scale, not both"):
        CF(k=[200.0, 20.0], omega_n=300.0, omega_scale=2.0).synthesize(example2.system())
    with pytest.raises(ValueError, match="omega_scale must be > 0"):
        CF(k=[200.0, 20.0], omega_scale=0.0).synthesize(example2.system())


def r0_of(loop: ClosedLoop) -> np.ndarray:
    return np.asarray(loop.reference.derivatives(loop.plant.system.n)(0.0)).ravel()


@pytest.mark.parametrize("limits", [{}, {"xc_max": 0.05}])
def test_consistent_start_puts_each_filter_on_its_input(limits):
    """filter_start = "consistent" (the default): from a state off the manifold, each filter
    starts at the virtual control the law computes there, x_{i+1,c}(0) = α_i⁰(0) (through
    the smooth limit L tanh(α/L) when limited), at rest, with ξ(0) = 0 and the estimates as
    given; "rest" keeps the given state."""
    n = 4
    loop = chain_loop(n, **limits)
    law = loop.law
    x0 = np.array([0.3, -0.2, 0.4, 0.1])
    xi0 = law.xi0.copy()
    xi0[law.states["xi"].slice] = 0.7  # a given ξ is replaced as well
    s0 = loop.initial_state(x0, xi0)
    assert (s0[:n] == x0).all()
    xi = s0[n:]
    ev = law.evaluate(0.0, x0, xi, r0_of(loop))
    alpha = np.array([ev[f"alpha{i + 1}"] for i in range(n - 1)])
    target = 0.05 * np.tanh(alpha / 0.05) if limits else alpha
    np.testing.assert_allclose(xi[law.states["xc"].slice], target, rtol=1e-12, atol=1e-15)
    assert np.abs(alpha).min() > 0.05  # off the manifold, and the limit binds when set
    assert (xi[law.states["xc_dot"].slice] == 0).all() and (xi[law.states["xi"].slice] == 0).all()
    est = slice(0, law.states["xc"].offset)
    assert (xi[est] == law.xi0[est]).all()
    res = loop.simulate(5.0, x0=x0)
    cert = certify(loop, res)
    assert res.success and cert.ok, cert.message
    rest = chain_loop(n, filter_start="rest", **limits)
    assert rest.law.init is None
    assert (rest.initial_state(x0, xi0) == np.concatenate([x0, xi0])).all()


def test_filter_start_from_toml():
    head = 'base = "example2"\nname = "x"\n[controller]\ntype = "cf-rabc"\n'
    assert loads(head).law().init is not None
    assert loads(head + 'filter_start = "rest"\n').law().init is None
    with pytest.raises(ParameterError, match="filter_start must be one of 'consistent', 'rest'"):
        loads(head + 'filter_start = "zero"\n').law()


def test_consistent_start_in_sampled_runs_campaign_draws_and_the_export(tmp_path):
    """The start is formed where every run's state is: a sampled run, a run with a drawn
    x(0) and the C export's initial state all start on the law."""
    from rabc.cli import main
    from rabc.deploy.context import _c_array
    from rabc.scenarios.runner import ScenarioRunner

    loop = chain_loop(3)
    x0 = [0.2, 0.1, -0.3]
    s0 = loop.initial_state(x0)
    res = simulate_sampled(loop, 0.005, Ts=1e-3, x0=x0)
    names = loop.law.state_names
    assert [res[nm][0] for nm in names] == s0[3:].tolist()

    path = tmp_path / "cf.toml"
    path.write_text('base = "example2"\nname = "cf"\n[plant]\nx0 = [0.1, -0.2]\n'
                    '[controller]\ntype = "cf-rabc"\n')
    run = ScenarioRunner(load(path), certificate=False, sampled=None)
    r = run.run({"plant.x0[0]": 0.3}, t_final=0.01).result
    law = run.loop.law
    alpha1 = law.evaluate(0.0, [0.3, -0.2], law.xi0, r0_of(run.loop))["alpha1"]
    assert r["x2c"][0] == pytest.approx(alpha1, rel=1e-12) and abs(alpha1) > 1.0

    assert main(["export-c", str(path), "--out", str(tmp_path / "c"), "--no-report"]) == 0
    start = run.loop.initial_state()[2:]
    assert start[law.states.index("xc")] != 0.0
    text = "".join(f.read_text() for f in (tmp_path / "c").glob("*.[ch]"))
    assert _c_array(tuple(start), "double") in text


def test_eighth_order_chain_from_the_benchmarks_start():
    """The chain of benchmarks/scaling/chain.py at n = 8 from its own start (x on RABC's
    manifold): with the filters at rest the loop leaves the state bound at once; started on the law
    it stays bounded and tracks (benchmarks/designs/cf_rabc.py, ``start``, measures n = 3 … 8)."""
    from benchmarks.designs.cf_rabc import start

    rows = {r["filter_start"]: r for r in start(orders=[8])["rows"]}
    assert not rows["rest"]["success"] and rows["rest"]["t_end"] < 0.1
    ok = rows["consistent"]
    assert ok["success"] and ok["t_end"] == 20.0
    assert ok["max_e_10_20"] < 0.02  # the reference's amplitude is 0.2


def test_eighth_order_chain_runs_and_tracks_with_the_default_filters():
    """The chain of benchmarks/scaling/chain.py at n = 8 (k_i = 1): the default filters
    (ω ≈ 118) keep the compiled closed loop stable and tracking from a start on the filter's
    manifold set by hand (x_2(0) = x_{2,c}(0) = ẏ_d(0), the other filters at rest); the filters at
    20 rad/s, below the boundary, diverge."""
    from benchmarks.scaling.chain import chain_loop as bench_chain
    from benchmarks.scaling.chain import chain_spec, chain_system

    n, base = 8, chain_spec()
    spec = CF(**{nm: getattr(base, nm) for nm in SHARED}, filter_start="rest")
    rows = {}
    for label, s in (("default", spec), ("slow", spec.with_(omega_n=20.0))):
        loop = bench_chain(n, s.synthesize(chain_system(n)))
        x0, xi0 = np.zeros(n), loop.law.xi0.copy()
        x0[1] = xi0[loop.law.state_names.index("x2c")] = 0.1
        res = loop.simulate(20.0, x0=x0, xi0=xi0)
        m = res.time >= 10.0
        rows[label] = (res, float(np.max(np.abs(res.signals["z1"][m]))) if m.any() else np.inf)
    res, err = rows["default"]
    assert res.success and res.time[-1] == 20.0
    assert err < 0.02  # the reference's amplitude is 0.2
    slow, err_slow = rows["slow"]
    assert (not slow.success) or err_slow > 1.0
