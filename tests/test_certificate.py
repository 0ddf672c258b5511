"""The Lyapunov certificate of Theorem 1: it holds for RABC, and it catches a broken design."""

import csv
import dataclasses
import re
import warnings

import casadi as ca
import numpy as np
import pytest

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    StrictFeedbackSystem,
    write_metrics_csv,
)
from rabc.analysis import Outcome
from rabc.analysis.certificate import certify
from rabc.design.gains import gain_condition
from rabc.design.rabc import GainConditionWarning
from rabc.plots import fig_certificate
from rabc.study import example1, example2

EPS = np.finfo(float).eps


# -- helpers ------------------------------------------------------------------------------
def chain_loop(n, *, tuning_correction=True, a3=1.0, k=5.0, d_amp=0.1, theta=0.5,
               Theta_max=10.0, force_certificate=False, **spec):
    """A chain of integrators with ``φ_i = tanh(x_i)`` and a small ``δ``, so (57) is tight."""
    system = StrictFeedbackSystem(
        n=n, phi=lambda x, t: [[ca.tanh(x[i])] for i in range(n)],
        theta_min=[0.0], theta_max=[2.0], deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    plant = Plant(system, theta=[theta], deadzone=DeadZone(1.0, 1.0, 0.2, -0.1), x0=[0.0] * n,
                  disturbance=lambda x, t, c: [c["A"] * ca.sin(t)] * n, constants={"A": d_amp})
    law = RABC(k=k, c=1.0, k_s=1.0, Gamma=2.0, gamma=1.0, M=1.0, eps=0.05,
               delta=Delta(a3, 1.0, 1.0), Theta_max=Theta_max,
               tuning_correction=tuning_correction, **spec).synthesize(system)
    if force_certificate:
        law = dataclasses.replace(law, certificate_applies=True)
    return ClosedLoop(plant, law, Reference(lambda t: 0.5 * ca.sin(t)))


def flip_adaptation(loop, state):
    """The same loop with the sign of one adaptation law flipped (a broken controller)."""
    law = loop.law
    f = law.function
    args = [ca.MX.sym(nm, f.size1_in(i)) for i, nm in enumerate(f.name_in())]
    v, xi_dot, sig = f(*args)
    sign = np.ones(law.n_states)
    sign[law.state_names.index(state)] = -1.0
    g = ca.Function(f.name(), args, [v, xi_dot * ca.DM(sign), sig], f.name_in(), f.name_out())
    return ClosedLoop(loop.plant, dataclasses.replace(law, function=g), loop.reference)


def proof_identity(result, cert):
    """``V̇`` as the proof of Theorem 1 writes it once every cancellation has been made:
    ``-ZᵀΛZ + Σ c_i z_i (Δ_i - α_is2,i) + Σ c_i Θ̃_i κ̇_i/(γ_i c_i)`` (hand-derived, independent
    of the certificate's chain rule)."""
    p = result.params
    n = len(p["k"])
    z = np.array([result[f"z{i + 1}"] for i in range(n)])
    Th = np.array([result[f"Theta_hat[{i}]"] for i in range(n)])
    dl = np.array([result[f"delta{i + 1}"] for i in range(n)])
    k, c, ks = (np.array(p[nm])[:, None] for nm in ("k", "c", "k_s"))
    ZLZ = np.sum(k * c * z**2, 0) - np.sum(c[:-1] * z[:-1] * z[1:], 0)
    robust = ks * z * Th**2 / (ks * z * np.tanh(z / dl) * Th + dl)
    smooth = np.arange(n)[:, None] <= n - 3
    kappa_rate = np.where(smooth, z * np.tanh(z / dl), np.abs(z))
    return (-ZLZ + np.sum(c * z * (cert.Delta - robust), 0)
            + np.sum((Th - cert.Theta[:, None]) * c * kappa_rate, 0))


# -- the paper's examples -----------------------------------------------------------------
@pytest.fixture(scope="module")
def paper_runs():
    out = {}
    for ex, mod in ((1, example1), (2, example2)):
        loop = mod.loop("rabc")
        res = loop.simulate(mod.T_FINAL, options=mod.scenario().options)
        out[ex] = (loop, res, certify(loop, res))
    return out


@pytest.mark.parametrize("ex", [1, 2])
def test_certificate_holds_for_the_paper_examples(paper_runs, ex):
    _, res, cert = paper_runs[ex]
    assert res.success, res.message
    # step and RHS budgets: measured now (CasADi 3.8.2, rtol 1e-8, atol 1e-10, compiled and
    # interpreted alike) 7857 steps / 11524 evaluations for example 1 and 13261 / 19117 for
    # example 2; 1.5 times that leaves room for other platforms' rounding, not for a slowdown
    nsteps, nfev = {1: (7857, 11524), 2: (13261, 19117)}[ex]
    assert res.stats.nsteps <= 1.5 * nsteps and res.stats.nfev <= 1.5 * nfev, res.stats
    assert cert.applies and cert.ok, cert.message
    assert cert.violations == []
    assert np.all(cert.margin_57 >= -cert.tol_57) and np.all(cert.margin_58 >= -cert.tol_58)
    row = Outcome(res, cert).metrics().certificate
    assert row.ok is True
    assert row.worst_margin == cert.worst_margin > 0
    assert row.assumption_violations == ""
    assert row.gain_lambda_min == cert.lambda_min > 0
    print(f"Example {ex}: worst margin of (57) {cert.worst_margin:.4g} at "
          f"t = {cert.worst_time:.4g} s; (58) growth used {cert.peak_growth_58:.4g}; "
          f"Θ = {cert.Theta.round(4).tolist()}; V(0) = {cert.V[0]:.4g}, V(80) = {cert.V[-1]:.4g}")


@pytest.mark.parametrize("ex", [1, 2])
def test_chain_rule_equals_the_proofs_identity(paper_runs, ex):
    # every cancellation of the proof happens in the implementation, to rounding
    _, res, cert = paper_runs[ex]
    dev = np.abs(cert.V_dot - proof_identity(res, cert))
    assert np.all(dev <= 64 * EPS * cert.scale), np.max(dev / cert.scale)


def test_certificate_columns_reach_metrics_csv(paper_runs, tmp_path):
    _, res, cert = paper_runs[2]
    write_metrics_csv(tmp_path / "metrics.csv", [Outcome(res, cert).metrics()])
    with open(tmp_path / "metrics.csv", newline="") as fh:
        row = next(csv.DictReader(fh))
    assert row["certificate_ok"] == "True"
    assert float(row["certificate_worst_margin"]) > 0
    assert 0 <= float(row["certificate_worst_time"]) <= 80
    assert row["assumption_violations"] == ""


@pytest.mark.parametrize("ex", [1, 2])
def test_the_cumulative_bound_is_reported_as_the_growth_it_allows(paper_runs, ex):
    """(58) is an equality at t = 0 and nearly one just after; what carries information is the
    share of the allowed growth V_n used: (V(t) − V(0)) / (bound(t) − V(0)), over t > 0."""
    _, res, cert = paper_runs[ex]
    V, B = cert.V, cert.bound_58
    direct = (V[1:] - V[0]) / (B[1:] - V[0])
    assert np.isnan(cert.growth_58[0])
    np.testing.assert_allclose(cert.growth_58[1:], direct, rtol=1e-12, atol=0)
    assert cert.peak_growth_58 == np.max(direct) <= 1.0
    assert Outcome(res, cert).metrics().column("certificate_growth_58") == cert.peak_growth_58
    if ex == 1:  # V_n rises (Θ̂ overshoots): the peak is at the end, far below the bound
        assert cert.peak_time_58 == 80.0 and 1e-6 < cert.peak_growth_58 < 1e-3
    else:  # V_n only falls: the share is negative throughout
        assert cert.peak_growth_58 < 0 and V[-1] < V[0]


def test_V_dot_integrates_to_the_change_of_V():
    # V̇ comes from the chain rule, V from its definition: ∫V̇ must converge to ΔV with the
    # grid (trapezoid rule, second order; a factor 2 is left for the kinks of |z|)
    loop = example2.loop("rabc")
    errors = []
    for dt in (4e-3, 1e-3):
        res = loop.simulate(2.0, dt=dt, rtol=1e-10, atol=1e-12)
        cert = certify(loop, res)
        integral = np.concatenate([[0.0], np.cumsum(0.5 * (cert.V_dot[1:] + cert.V_dot[:-1])
                                                     * np.diff(cert.time))])
        errors.append(np.max(np.abs(cert.V - cert.V[0] - integral)))
    assert errors[1] < errors[0] / 8, errors
    assert errors[1] < 1e-5 * np.max(cert.V), errors


# -- a broken design is caught ------------------------------------------------------------
def test_third_order_with_tuning_correction_holds():
    loop = chain_loop(3)
    res = loop.simulate(5.0)
    cert = certify(loop, res)
    assert res.success and cert.ok, cert.message
    dev = np.abs(cert.V_dot - proof_identity(res, cert))
    assert np.all(dev <= 64 * EPS * cert.scale)


def test_third_order_without_tuning_correction_is_caught():
    loop = chain_loop(3, tuning_correction=False)
    res = loop.simulate(5.0)
    # the design itself says no certificate applies ...
    plain = certify(loop, res)
    assert not plain.applies and "tuning-function correction ρ_i" in plain.message
    assert res.metrics().certificate is None and Outcome(res, plain).metrics().certificate.ok \
        is None
    # ... and evaluating it anyway shows why
    forced = chain_loop(3, tuning_correction=False, force_certificate=True)
    res = forced.simulate(5.0)
    cert = certify(forced, res)
    assert res.success
    assert not cert.ok and not cert.bounds_hold
    assert cert.worst_margin < -1e3 * cert.tol_57[np.argmin(cert.margin_57)]
    assert "(57) fails" in cert.message
    assert Outcome(res, cert).metrics().column("certificate_ok") is False
    print(cert.message)


def test_flipped_adaptation_sign_is_caught():
    loop = chain_loop(2)
    res = loop.simulate(5.0)
    assert certify(loop, res).ok
    broken = flip_adaptation(loop, "vartheta[0]")
    res = broken.simulate(5.0)
    cert = certify(broken, res)
    assert res.success and not cert.ok and not cert.bounds_hold
    assert "(57) fails" in cert.message
    bad = cert.margin_57 < -cert.tol_57
    assert bad.sum() > 10
    print(cert.message)


def test_paper_delta_leaves_room_for_a_flipped_sign_the_identity_does_not():
    # With the paper's δ = 5000/(t²+1) the bound (57) has a slack of Σ c_i δ_i/k_si >= 49 over
    # the first 10 s, and a flipped θ̂ law stays inside it: the inequality alone holds, and the
    # whole worst margin is δ's allowance. The identity of the θ̂ law catches it.
    broken = flip_adaptation(example2.loop("rabc"), "vartheta[0]")
    res = broken.simulate(10.0, options=example2.scenario().options)
    cert = certify(broken, res)
    assert res.success and cert.bounds_hold and cert.worst_margin > 40
    assert cert.allowance_share == 1.0
    assert not cert.ok and not cert.identities_hold
    assert len(cert.identity_failures) == 1
    assert cert.identity_failures[0].startswith("the θ̂ law [0] (vartheta[0]) differs")
    assert "the law does not implement the design" in cert.message


# -- what the certificate assumes -------------------------------------------------------
def test_theta_outside_its_box_is_an_assumption_violation():
    loop = chain_loop(1)
    res = loop.simulate(2.0, params={"theta": [3.0]})  # box [0, 2]
    cert = certify(loop, res)
    assert cert.bounds_hold  # (57) and (58) are identities; the box is for the conclusion
    assert not cert.ok
    assert cert.violations == ["θ[0] = 3 lies outside its box [0, 2]"]
    assert Outcome(res, cert).metrics().certificate.assumption_violations == \
        "θ[0] = 3 lies outside its box [0, 2]"


def test_lumped_uncertainty_above_Theta_max_is_an_assumption_violation():
    loop = chain_loop(1, d_amp=2.0, Theta_max=0.5)
    res = loop.simulate(2.0)
    cert = certify(loop, res)
    assert cert.bounds_hold and not cert.ok
    assert len(cert.violations) == 1
    assert re.fullmatch(r"Θ_1 = sup\|Δ_1\| = [0-9.]+ \(at t = [0-9.]+ s\) exceeds "
                        r"Theta_max\[0\] = 0\.5", cert.violations[0])
    assert cert.Delta_sup[0] > 0.5


def test_Theta_below_its_lower_bound_is_raised_to_it():
    loop = chain_loop(1, d_amp=0.01, Theta_min=5.0, Theta_hat0=5.0)
    res = loop.simulate(1.0)
    cert = certify(loop, res)
    assert cert.Delta_sup[0] < 5.0 and cert.Theta[0] == 5.0
    assert cert.ok, cert.message


def test_failed_gain_condition_is_an_assumption_violation():
    with pytest.warns(GainConditionWarning):
        loop = chain_loop(2, k=0.1)
    res = loop.simulate(1.0)
    cert = certify(loop, res)
    assert not cert.ok and cert.lambda_min < 0
    assert any(v.startswith("gain condition (53) fails: λ_min(Λ) = -0.4 <= 0")
               for v in cert.violations)


def test_run_overrides_of_the_gains_are_checked_too():
    loop = chain_loop(2)
    res = loop.simulate(1.0, params={"k": [0.1, 0.1]})
    cert = certify(loop, res)
    assert any("gain condition (53) fails" in v for v in cert.violations)


def test_a_run_that_stopped_early_is_not_certified():
    loop = chain_loop(1)
    res = loop.simulate(2.0, max_steps=40)
    assert not res.success
    cert = certify(loop, res)
    assert not cert.ok and "the run stopped early (step budget exhausted" in cert.message


# -- controllers the theorem does not cover ----------------------------------------------
@pytest.mark.parametrize("mod,name,why", [
    (example1, "abc", "it has no robust terms and no Θ̂ (the ABC variant)"),
    (example2, "rabc1", "it does not compensate the dead-zone (the RABC1 variant)"),
])
def test_variants_say_no_certificate_applies(mod, name, why):
    loop = mod.loop(name)
    assert loop.law.certificate_applies is False
    res = loop.simulate(0.5)
    cert = certify(loop, res)
    assert not cert.applies and cert.ok is None
    assert cert.message == (
        f"no certificate applies to controller {name!r}: Theorem 1 covers RABC with robust "
        f"terms, dead-zone compensation and tuning functions, and {why}")
    row = Outcome(res, cert).metrics()
    assert row.column("certificate_ok") == "n/a"
    assert row.certificate.worst_margin is None and row.certificate.assumption_violations is None
    assert row.certificate.gain_lambda_min == cert.lambda_min  # (53) is part of these designs too
    with pytest.raises(ValueError, match=re.escape(cert.message)):
        fig_certificate(res, cert)


def test_certify_rejects_a_result_of_another_loop():
    res = example1.loop("rabc").simulate(0.2)
    with pytest.raises(ValueError, match=re.escape(
            "the result does not come from this loop: it has no signal 'x2'")):
        certify(example2.loop("rabc"), res)


# -- the gain condition at synthesis ------------------------------------------------------
def test_gain_warning_names_lambda_min_and_the_gain_to_raise():
    msg = ("gain condition (53) fails: λ_min(Λ) = -0.4 <= 0, so Λ is not positive definite "
           "and Theorem 1 does not apply; any one of these alone satisfies it, the others held: "
           "raise k[0] (k1) above 2.5, e.g. k1 = 3.8; raise k[1] (k2) above 2.5, e.g. k2 = 3.8; "
           "set c[0] (c1) between 0 and 0.04, e.g. c1 = 0.02; raise c[1] (c2) above 25, "
           "e.g. c2 = 38")
    with pytest.warns(GainConditionWarning, match=re.escape(msg)):
        example2.rabc(k=[0.1, 0.1]).synthesize(example2.system())
    with pytest.raises(ValueError, match=re.escape(msg)):
        example2.rabc(k=[0.1, 0.1], strict=True).synthesize(example2.system())
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        example2.rabc(k=[2.6, 0.1]).synthesize(example2.system())  # above the threshold


# -- the figure ---------------------------------------------------------------------------
def test_certificate_figure(paper_runs):
    _, res, cert = paper_runs[1]
    fig = fig_certificate(res, cert)
    top, mid, bottom = fig.axes
    assert "holds" in top.get_title()
    # scales a reader can follow: log for V and for the slack of (57), linear for (58)
    assert [a.get_yscale() for a in fig.axes] == ["log", "log", "linear"]
    np.testing.assert_array_equal(mid.lines[1].get_ydata(), cert.tol_57)
    np.testing.assert_array_equal(bottom.lines[0].get_ydata(), cert.growth_58)
    # every symbol is defined in a legend
    legends = " ".join(t.get_text() for a in fig.axes for t in a.get_legend().get_texts())
    for words in ("Lyapunov function (54)", "bound (58)", "slack of (57)", "S$: the size of",
                  "at most 1"):
        assert words in legends, legends


def test_a_controller_can_say_why_no_certificate_applies():
    loop = example1.loop("abc")
    law = dataclasses.replace(loop.law, certificate_reason="it is a test double.")
    other = ClosedLoop(loop.plant, law, loop.reference)
    cert = certify(other, other.simulate(0.1))
    assert cert.message == "no certificate applies to controller 'abc': it is a test double."


def _lambda_min(k, c, g):
    return gain_condition(k, c, g).lambda_min


@pytest.mark.parametrize("k, c, g", [
    ([0.1, 0.1], [1.0, 1.0], None),
    ([3.0, 3.0, 3.0], [1.0, 1.0, 1.0], [1.0, 12.0, 50.0]),
    ([8.0, 2.0, 5.0, 1.0], [1.0, 0.5, 2.0, 1.0], [3.0, 1.0, 4.0, 1.0]),
])
def test_every_lever_of_the_gain_condition_is_named_and_each_suggestion_satisfies_it(k, c, g):
    gc = gain_condition(k, c, g)
    assert not gc.ok
    levers = {(lv.name, lv.index): lv for lv in gc.levers()}
    n = len(k)
    for name in ("k", "c"):
        for i in range(n):
            # an independent reference: λ_min(Λ) on a dense log grid of this one lever
            grid = np.geomspace(1e-4, 1e4, 4001)
            ok = []
            for v in grid:
                vals = {"k": list(k), "c": list(c)}
                vals[name][i] = v
                ok.append(_lambda_min(vals["k"], vals["c"], g) > 0)
            ok = np.array(ok)
            lv = levers.get((name, i))
            if lv is None:
                assert not ok.any(), (name, i)
                continue
            assert ok.any(), (name, i)
            inside = (grid > lv.lo) & (grid < lv.hi)
            assert np.array_equal(ok[~np.isclose(grid, lv.lo, rtol=1e-2)
                                     & ~np.isclose(grid, lv.hi, rtol=1e-2)],
                                  inside[~np.isclose(grid, lv.lo, rtol=1e-2)
                                         & ~np.isclose(grid, lv.hi, rtol=1e-2)]), (name, i)
            # the suggested value, applied alone, satisfies (53), and the message names it
            vals = {"k": list(k), "c": list(c)}
            vals[name][i] = lv.value
            assert _lambda_min(vals["k"], vals["c"], g) > 0, lv
            assert f"{name}{i + 1} = {lv.value:.6g}" in gc.message()


# -- the certification cases: every term of the proof can show ----------------------------
@pytest.fixture(scope="module")
def certification_runs():
    from rabc.study import certification

    out = {}
    for name in certification.CONTROLLERS:
        loop = certification.loop_for(name)
        out[name] = (loop, certify(loop, loop.simulate(certification.T_FINAL)))
    return out


@pytest.mark.parametrize("name", ["rabc", "cf_rabc"])
def test_certification_cases_hold_with_every_identity(certification_runs, name):
    _, cert = certification_runs[name]
    assert cert.ok and cert.identities_hold, cert.message
    # errors (and, for CF-RABC, each step's), θ̂, Θ̂, η̂, their projections, filters, ξ
    expected = 1 + 2 + 3 + 2 + 7 + (3 + 2 + 2 if name == "cf_rabc" else 0)
    assert cert.identity_residual.shape == (expected, cert.time.size)
    assert np.all(np.abs(cert.identity_residual) <= cert.identity_tol)
    # the slack is reported in its two parts, and the loop decreases V_n by itself mostly
    assert cert.allowance_57.shape == cert.decrease_57.shape == cert.time.shape
    assert 0.0 <= cert.allowance_needed < 0.7
    assert "δ's allowance" in cert.message


def test_identity_names_the_part_that_fails():
    # a halved gain inside the law, the parameters unchanged: (57) reads k from the parameters,
    # the identity of the errors sees the gain the law used
    loop = chain_loop(2)
    law = loop.law
    f = law.function
    args = [ca.MX.sym(nm, f.size1_in(i)) for i, nm in enumerate(f.name_in())]
    P = law.params.split(args[4])
    halved = ca.vertcat(*[0.5 * e if nm == "k" else e for nm in law.params.names
                          for e in P[nm]])
    g = ca.Function(f.name(), args, f(*args[:4], halved), f.name_in(), f.name_out())
    broken = ClosedLoop(loop.plant, dataclasses.replace(law, function=g), loop.reference)
    cert = certify(broken, broken.simulate(3.0))
    assert not cert.ok and not cert.identities_hold
    assert [m.split(" differs")[0] for m in cert.identity_failures] == [
        "the errors' part of V̇ (Σ c_i z_i dz_i/dt)"]


def _faults():
    from benchmarks.designs.mutations import FAULTS

    return FAULTS


@pytest.mark.parametrize("fault", _faults(), ids=lambda f: f"{f.design}: {f.name}")
def test_certificate_catches_fault(fault):
    # each fault of the mutation benchmark, in a copy of the design's module: the certificate
    # alone fails on the certification case
    from benchmarks.designs.mutations import mutant_spec
    from rabc.simulation.options import SimOptions
    from rabc.study import certification

    base = certification.controllers()[fault.design]
    spec = mutant_spec(fault, **{k: getattr(base, k) for k in base.__dataclass_fields__})
    loop = certification.loop_for(fault.design, spec)
    res = loop.simulate(certification.T_FINAL, options=SimOptions(compiled=False))
    assert not certify(loop, res).ok


def test_certificate_function_has_no_repeated_subexpression():
    """The certificate's outputs share the loop's graph and the errors' derivatives: each
    common subexpression is computed once (eliminating them again changes nothing)."""
    from rabc.analysis.certificate import _symbolic
    from rabc.study import certification

    for name in certification.CONTROLLERS:
        f = _symbolic(certification.loop_for(name))
        x = f.sx_in()
        again = ca.Function("again", x, f.call(x), {"cse": True})
        assert again.n_instructions() == f.n_instructions()
