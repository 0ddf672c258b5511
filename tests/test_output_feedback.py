"""Sampled runs whose law reads an estimate: sensors on some states, EKF, high-gain observer."""

import numpy as np
import pytest

from rabc import EstimatorOptions, Measurement, simulate_sampled
from rabc.analysis.outcome import Outcome
from rabc.analysis.verdict import NOT_APPLICABLE, verdict
from rabc.errors import ParameterError
from rabc.scenarios import ScenarioError, load, loads
from rabc.simulation.metrics import metric_values
from rabc.study import example2

KW = {"Ts": 1e-3, "saturation": 20.0, "plant_integrator": "rk4", "seed": 3}
T = 2.0


@pytest.fixture(scope="module")
def loop():
    return example2.loop("rabc")


def _same(a, b):
    assert a.signals.keys() == b.signals.keys()
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), k


def test_no_estimator_is_bit_identical(loop):
    plain = simulate_sampled(loop, T, noise=1e-4, **KW)
    _same(plain, simulate_sampled(loop, T, noise=1e-4, estimator="none", **KW))
    _same(plain, simulate_sampled(loop, T, noise=1e-4, estimator=EstimatorOptions(), **KW))
    # a measurement of every state is [simulation] noise
    _same(plain, simulate_sampled(loop, T, measurement=Measurement(("x1", "x2"), 1e-4), **KW))


def test_scenario_with_explicit_none_is_bit_identical():
    base = ('base = "tune-example2.toml"\nname = "t"\n[simulation]\nt_final = 1.0\n'
            'sample_time = 1e-3\n')
    a = loads(base).simulate(certificate=False).result
    b = loads(base + '[estimator]\ntype = "none"\n').simulate(certificate=False).result
    _same(a, b)


@pytest.fixture(scope="module")
def ekf_x1(loop):
    return simulate_sampled(loop, T, measurement=Measurement(("x1",), 1e-4),
                            estimator=EstimatorOptions("ekf", disturbance=[0.0, 0.5]), **KW)


def test_ekf_run_logs_estimates_truth_and_readings(ekf_x1):
    r = ekf_x1
    assert r.success
    for nm in ("x1", "x2", "x1_hat", "x2_hat", "x1_sd", "x2_sd", "x1_meas", "nis"):
        assert r[nm].shape == r.time.shape
    assert "x2_meas" not in r.signals  # x2 is not measured
    # the readings are the true x1 plus noise of the declared size
    k = slice(0, None, r.options.substeps)
    y, x1 = r.extra["estimation"]["y"][:, 0], r["x1"][k][:-1]
    assert np.std(y - x1) == pytest.approx(1e-4, rel=0.1)
    # the law read the estimate: its own z1 is x̂1 − y_d at the samples
    np.testing.assert_allclose(r["z1_meas"][k][:-1], (r["x1_hat"] - r["yd"])[k][:-1],
                               atol=1e-12)


def test_estimation_metrics_from_the_signals(ekf_x1):
    r = ekf_x1
    vals = metric_values(r)
    k = slice(0, r.extra["samples"]["t"].size * r.options.substeps, r.options.substeps)
    err2 = r["x2_hat"][k] - r["x2"][k]
    assert vals["estimation_max_error[x2]"] == pytest.approx(np.max(np.abs(err2)))
    assert vals["estimation_rms_error[x2]"] == pytest.approx(np.sqrt(np.mean(err2 ** 2)))
    assert vals["mean_nis"] == pytest.approx(np.mean(r.extra["estimation"]["nis"]))
    w = metric_values(r, (1.0, 2.0))
    assert w["estimation_max_error[x2]"] <= vals["estimation_max_error[x2]"]
    assert "mean_nis" not in metric_values(simulate_sampled(example2.loop("rabc"), 0.1, **KW))


def test_noise_draws_are_seeded(loop, ekf_x1):
    again = simulate_sampled(loop, T, measurement=Measurement(("x1",), 1e-4),
                             estimator=EstimatorOptions("ekf", disturbance=[0.0, 0.5]), **KW)
    _same(ekf_x1, again)
    other = simulate_sampled(loop, T, measurement=Measurement(("x1",), 1e-4),
                             estimator=EstimatorOptions("ekf", disturbance=[0.0, 0.5]),
                             **{**KW, "seed": 4})
    assert not np.array_equal(other["x1_meas"], ekf_x1["x1_meas"])


def test_verdict_never_says_the_certificate_holds(loop, ekf_x1):
    checks = {c.name: c for c in verdict(Outcome(ekf_x1), loop.law).checks}
    cert = next(c for n, c in checks.items() if n.startswith("certificate"))
    assert cert.outcome == NOT_APPLICABLE and "does not cover" in cert.detail
    assert "holds" not in str(cert)


def test_high_gain_run(loop):
    r = simulate_sampled(loop, T, measurement=Measurement(("x1",), 1e-5),
                         estimator=EstimatorOptions("high-gain", epsilon=0.02), **KW)
    assert r.success and "nis" not in r.signals
    vals = metric_values(r, (1.0, 2.0))
    assert vals["estimation_max_error[x1]"] < 1e-3


def test_without_an_estimator_every_state_is_measured(loop):
    with pytest.raises(ParameterError, match="x2 is not measured"):
        simulate_sampled(loop, T, measurement=Measurement(("x1",), 1e-4), **KW)
    with pytest.raises(ParameterError, match="needs the sensors' noise"):
        simulate_sampled(loop, T, estimator="ekf", **KW)


SAMPLED = ('base = "example2.toml"\nname = "t"\n[simulation]\nt_final = 1.0\n'
           'sample_time = 1e-3\n')


@pytest.mark.parametrize("text, match", [
    (SAMPLED + '[measurement]\noutputs = ["x3"]\nnoise = [1e-4]\n[estimator]\ntype = "ekf"\n',
     r"measurement\.outputs\[0\]: 'x3' names no state; the states are x1, x2"),
    (SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [0.0]\n[estimator]\ntype = "ekf"\n',
     r"measurement\.noise\[0\]: must be > 0"),
    (SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\nquantisation = [-1e-3]\n'
     '[estimator]\ntype = "ekf"\n', r"measurement\.quantisation\[0\]: must be >= 0"),
    (SAMPLED + '[measurement]\noutputs = ["x2"]\nnoise = [1e-4]\n[estimator]\ntype = "ekf"\n',
     r"measurement\.outputs: .*x1 cannot be reconstructed"),
    (SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n',
     r"x2 is not measured"),
    ('base = "example2.toml"\nname = "t"\n[estimator]\ntype = "ekf"\n',
     r"estimator\.type: .*sample_time"),
    (SAMPLED + '[estimator]\ntype = "kalman"\n', r"estimator\.type"),
    (SAMPLED + '[estimator]\ntype = "ekf"\n', r"needs the sensors' noise"),
    (SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n[estimator]\ntype = "ekf"\n'
     'lumped = "yes"\n', r"estimator\.lumped: must be true or false"),
    (SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n[estimator]\ntype = "ekf"\n'
     'lumped_rate = -1.0\n', r"estimator\.lumped_rate: must be >= 0"),
])
def test_scenario_refuses_bad_tables(text, match):
    with pytest.raises(ScenarioError, match=match):
        loads(text)


def test_scenario_ekf_takes_q_from_the_declared_disturbance():
    from rabc.scenarios.measurement import run_settings
    sc = loads(SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n'
               '[estimator]\ntype = "ekf"\n')
    _, est = run_settings(sc)
    # example 2 declares d = [0, 0.5 sin t]: its largest |d_2| over the run's [0, 1] s
    assert est.disturbance == pytest.approx((0.0, 0.5 * np.sin(1.0)), abs=1e-6)
    assert load("tune-example2").estimator.type == "none"


def test_auto_deadband_takes_the_ekf_settled_covariance():
    """The band's noise is the EKF's settled standard deviation, checked against the discrete
    Riccati equation of Example 2's linear model (an independent solution)."""
    from scipy.linalg import expm, solve_discrete_are

    from rabc.scenarios.measurement import deadband_noise
    sc = loads(SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n'
               '[estimator]\ntype = "ekf"\ndisturbance = [0.0, 0.5]\nlumped = false\n'
               '[controller.adaptation]\ndeadband = "auto"\n')
    sd = np.asarray(deadband_noise(sc))
    Ts, sigma = 1e-3, 5.0  # θ at the middle of its box [0, 10]
    A = expm(np.array([[0.0, 1.0], [0.0, -sigma]]) * Ts)
    H, R, Q = np.array([[1.0, 0.0]]), np.array([[1e-8]]), np.diag([0.0, (0.5 * Ts) ** 2])
    Pm = solve_discrete_are(A.T, H.T, Q, R)                   # the prior's fixed point
    P = Pm - Pm @ H.T @ np.linalg.solve(H @ Pm @ H.T + R, H @ Pm)
    np.testing.assert_allclose(sd, np.sqrt(np.diag(P)), rtol=1e-3)
    assert sd[1] > 10 * 1e-4  # the velocity estimate is far noisier than the sensor
    # and the law is built with it
    assert np.allclose(sc.controller().adaptation.noise, sd)


def test_partial_outputs_default_to_the_lumped_state_and_the_auto_deadband():
    """From x1 only the EKF carries the lumped input d̂ (a random walk of the declared
    disturbance's rate, 0.5 cos t at most 0.5) and the law the automatic dead-band: the band's
    noise is the settled standard deviation of the augmented filter, checked against the
    discrete Riccati equation of [x1, x2, d] (an independent solution)."""
    from scipy.linalg import expm, solve_discrete_are

    from rabc.scenarios.measurement import deadband_noise, run_settings
    sc = loads(SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n'
               '[estimator]\ntype = "ekf"\n')
    _, est = run_settings(sc)
    assert est.lumped_rate == pytest.approx(0.5, rel=1e-9)
    Ts, sigma = 1e-3, 5.0
    A = expm(np.array([[0.0, 1.0, 0.0], [0.0, -sigma, 1.0], [0.0, 0.0, 0.0]]) * Ts)
    H, R = np.array([[1.0, 0.0, 0.0]]), np.array([[1e-8]])
    Q = np.diag([0.0, 0.0, (0.5 * Ts) ** 2])
    Pm = solve_discrete_are(A.T, H.T, Q, R)
    P = Pm - Pm @ H.T @ np.linalg.solve(H @ Pm @ H.T + R, H @ Pm)
    sd = np.asarray(deadband_noise(sc))
    np.testing.assert_allclose(sd, np.sqrt(np.diag(P))[:2], rtol=1e-3)
    assert np.allclose(sc.controller().adaptation.noise, sd)
    # every state measured: no lumped state, and the file's dead-band (none) is kept
    full = loads(SAMPLED + '[measurement]\noutputs = ["x1", "x2"]\nnoise = [1e-4, 1e-4]\n'
                 '[estimator]\ntype = "ekf"\n')
    assert not full.estimator.lumped_state(True)
    assert full.controller().adaptation is None
    # a file's deadband = 0 turns the default off
    off = loads(SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n'
                '[estimator]\ntype = "ekf"\n[controller.adaptation]\ndeadband = 0.0\n')
    ad = off.controller().adaptation
    assert np.all(np.asarray(ad.noise) == 0) and np.all(np.asarray(ad.deadband) == 0)


def test_cli_check_describes_the_sensors_and_refuses_unobservable_outputs(tmp_path, capsys,
                                                                          monkeypatch):
    from rabc.cli import main
    monkeypatch.chdir(tmp_path)
    good = SAMPLED + '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n[estimator]\ntype = "ekf"\n'
    (tmp_path / "good.toml").write_text(good)
    assert main(["check", "good.toml"]) == 0
    out = capsys.readouterr().out
    assert "sensors on x1 (σ = 0.0001), the law reads the EKF's estimate" in out
    (tmp_path / "bad.toml").write_text(good.replace('["x1"]', '["x2"]'))
    assert main(["check", "bad.toml"]) == 2
    err = capsys.readouterr().err
    assert "measurement.outputs" in err and "x1 cannot be reconstructed" in err
    assert "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["bad.toml", "good.toml"]


#: Example 2 with the model the filter uses matched: σ and the dead-zone known to the law
#: (its estimates start at the true values and adapt at a negligible rate), no disturbance,
#: no process noise in the filter; 10⁴ samples of 1 ms.
MATCHED = ('base = "example2.toml"\nname = "matched"\n'
           '[plant]\nconstants = { d_amp = 0.0 }\n'
           '[controller]\ntheta_hat0 = 3.0\neta_hat0 = [5.0, -3.0]\nGamma = 1e-12\n'
           'M = 1e-12\n'
           '[simulation]\nt_final = 10.0\nsample_time = 1e-3\nsaturation = 20.0\n'
           'plant_integrator = "rk4"\nnoise_seed = 11\n'
           '[estimator]\ntype = "ekf"\nq = [0.0, 0.0]\n')


@pytest.mark.parametrize("sensors, extra, m", [
    ('outputs = ["x1"]\nnoise = [1e-4]\n', "lumped_rate = 0.0\n", 1),     # + the lumped input
    ('outputs = ["x1"]\nnoise = [1e-4]\n', "lumped = false\n", 1),
    ('outputs = ["x1", "x2"]\nnoise = [1e-4, 3e-4]\nquantisation = [2e-4, 0.0]\n', "", 2),
])
def test_matched_model_mean_nis_in_the_chi2_band(sensors, extra, m):
    """The closed loop's mean NIS against the 95 % band of the mean of N χ²(m) draws."""
    from scipy.stats import chi2
    sc = loads(MATCHED + extra + "[measurement]\n" + sensors)
    r = sc.simulate(certificate=False).result
    nis = r.extra["estimation"]["nis"]
    N = nis.size
    assert N == 10_000 and r.success
    lo, hi = chi2.ppf([0.025, 0.975], N * m) / N
    assert lo <= nis.mean() <= hi, (lo, nis.mean(), hi)


def test_noise_aware_inverse_applies_when_the_law_reads_an_estimate():
    """inverse_width acts in the estimated period too (its σ_ud from the EKF's covariance):
    with a huge width the command is the even blend of the inverse's two branches, which the
    paper's inverse (ε = 0.1) is not on the same signals."""
    loop = example2.loop("rabc", eta_hat0=[5.0, -3.0])  # two branches 8 apart
    wide = simulate_sampled(loop, 0.2, measurement=Measurement(("x1",), 1e-4),
                            estimator="ekf", inverse_width=1e9, **KW)
    k = slice(0, None, wide.options.substeps)
    ud, v = wide["u_d"][k][:-1], wide["v_cmd"][k][:-1]
    t1, t2, t3, t4 = (wide[f"theta_d_hat[{j}]"][k][:-1] for j in range(4))
    blend = 0.5 * ((ud + t2) / t1 + (ud + t4) / t3)
    np.testing.assert_allclose(v, blend, rtol=1e-6, atol=1e-9)
    pr = 0.5 * (1 + np.tanh(ud / 0.1))
    paper = (ud + t2) / t1 * pr + (ud + t4) / t3 * (1 - pr)
    assert np.max(np.abs(paper - blend)) > 1.0


def test_a_filter_blind_to_the_disturbance_leaves_the_chi2_band():
    """The same loop with its disturbance 0.5 sin t back and a filter told of none: the mean
    NIS is above the band (the check can fail)."""
    from scipy.stats import chi2
    sc = loads(MATCHED.replace("d_amp = 0.0", "d_amp = 0.5") + "lumped = false\n"
               '[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n')
    nis = sc.simulate(certificate=False).result.extra["estimation"]["nis"]
    assert nis.mean() > chi2.ppf(0.975, nis.size) / nis.size
