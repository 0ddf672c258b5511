"""Sampled-data simulation: ZOH, noise, quantisation, saturation, delay, errors, command line."""

import csv
import dataclasses
import re

import numpy as np
import pytest
from edits import edit
from scipy.integrate import solve_ivp

from rabc import (
    ControllerRuntime,
    Discretisation,
    SampledOptions,
    load_scenario,
    plots,
    simulate_sampled,
    ts_sweep,
)
from rabc.cli import main
from rabc.scenarios import packaged
from rabc.study import example1, example2


@pytest.fixture(scope="module")
def loop2():
    return example2.loop("rabc")


@pytest.fixture(scope="module")
def cont2(loop2):
    return loop2.simulate(80.0, rtol=1e-10, atol=1e-12)


def test_example2_at_1ms_tracks_within_3x_of_continuous(loop2, cont2):
    # the explicit plant integrator keeps this test short; CVODES is checked against it below
    res = simulate_sampled(loop2, 80.0, Ts=1e-3, plant_integrator="rk4")
    assert res.success, res.message
    e_s, e_c = res.max_abs_error(50, 80), cont2.max_abs_error(50, 80)
    assert e_s <= 3 * e_c, (e_s, e_c)
    # what it is, measured: ≈ 4.71e-5 against 4.69e-5 (the guards account for the difference)
    assert e_s == pytest.approx(4.71e-5, rel=0.01)
    nog = simulate_sampled(loop2, 80.0, Ts=1e-3, plant_integrator="rk4", guard=False)
    assert abs(nog.max_abs_error(50, 80) / e_c - 1) < 0.005


def test_one_period_integrates_the_plants_own_ode(loop2):
    # one period from the same state: both plant integrators, and an independent solver of
    # the plant's ODE (loop.plant.function()) with the command the run held
    rtol, atol = 1e-12, 1e-14
    K = 10  # CVODES against DOP853 at rtol/10, in units of CVODES's own tolerance
    ode = loop2.plant.function()
    pp = loop2.plant.params.pack()
    rng = np.random.default_rng(0)
    for _ in range(5):
        x0 = rng.normal(0, 1, 2)
        xi0 = loop2.law.xi0 + rng.uniform(0, 2, loop2.law.n_states)
        kw = dict(Ts=1e-3, x0=x0, xi0=xi0, rtol=rtol, atol=atol)
        cv = simulate_sampled(loop2, 1e-3, **kw)
        rk = simulate_sampled(loop2, 1e-3, plant_integrator="rk4", **kw)
        assert cv.success and rk.success
        v = cv["v"][0]
        assert rk["v"][0] == v  # the same command: the controller step is shared
        sol = solve_ivp(lambda t, x, v=v: np.asarray(ode(t, x, v, pp)[0]).ravel(), (0.0, 1e-3), x0,
                        method="DOP853", rtol=rtol / 10, atol=atol / 10)
        ref = sol.y[:, -1]
        a = np.array([cv["x1"][-1], cv["x2"][-1]])
        b = np.array([rk["x1"][-1], rk["x2"][-1]])
        assert np.all(np.abs(a - ref) <= K * (rtol * np.abs(ref) + atol)), (a - ref, v)
        # RK4 with 4 fixed steps per period: its truncation error, not a tolerance
        np.testing.assert_allclose(b, a, rtol=1e-10, atol=1e-12)


def test_cvodes_and_rk4_whole_runs_agree_in_what_a_run_is_judged_by(loop2):
    # the closed loop chatters through the dead-zone inverse (ε = 0.1) and amplifies
    # round-off along the trajectory (v differs by O(1) at some samples), so compare the
    # tracking metrics rather than the trajectories
    a = simulate_sampled(loop2, 8.0, Ts=1e-3)
    b = simulate_sampled(loop2, 8.0, Ts=1e-3, plant_integrator="rk4")
    assert a.options.plant_integrator == "cvodes" and b.options.plant_integrator == "rk4"
    assert a.max_abs_error(2, 8) == pytest.approx(b.max_abs_error(2, 8), rel=0.01)
    assert a.max_abs_error() == pytest.approx(b.max_abs_error(), rel=0.01)


def test_sampled_converges_to_continuous_at_first_order(loop2):
    cont = loop2.simulate(4.0, dt=4e-3, rtol=1e-11, atol=1e-13)
    gaps = []
    for Ts in (4e-3, 1e-3, 2.5e-4):
        r = simulate_sampled(loop2, 4.0, Ts=Ts, guard=False, plant_integrator="rk4")
        step = round(4e-3 / Ts)
        gaps.append(np.max(np.abs(r["z1"][::step] - cont["z1"])))
    # halving Ts four times divides the gap by about four (a zero-order hold is first order)
    assert gaps[0] / gaps[1] > 2.5 and gaps[1] / gaps[2] > 2.5, gaps


def test_zero_order_hold_and_the_recorded_samples(loop2):
    res = simulate_sampled(loop2, 0.5, Ts=1e-2, substeps=5, plant_integrator="rk4")
    assert res.time.size == 50 * 5 + 1
    np.testing.assert_allclose(np.diff(res.time), 2e-3)
    v = res["v"][:-1].reshape(50, 5)
    assert np.all(v == v[:, :1])  # held over each period
    np.testing.assert_allclose(res["z1"], res["x1"] - res["yd"])
    s = res.extra["samples"]
    assert s["x_meas"].shape == (50, 2) and s["xi"].shape == (51, 5)
    np.testing.assert_array_equal(s["x_meas"][:, 0], res["x1"][:-1:5])  # no noise: exact
    # the settings of the run are its options
    assert isinstance(res.options, SampledOptions)
    assert (res.options.Ts, res.options.substeps, res.options.plant_integrator) == (
        1e-2, 5, "rk4")
    assert "sampled" not in res.extra


def test_the_run_is_the_stepping_controller_on_the_measurements(loop2):
    res = simulate_sampled(loop2, 2.0, Ts=2e-3, method="rk4", noise=1e-4, seed=3,
                           plant_integrator="rk4")
    s = res.extra["samples"]
    ctrl = ControllerRuntime.from_loop(loop2, Discretisation(2e-3, "rk4"))
    for k, (t, x) in enumerate(zip(s["t"], s["x_meas"], strict=True)):
        assert ctrl.step(t, x) == pytest.approx(s["v_cmd"][k], rel=1e-12, abs=1e-12)
        np.testing.assert_allclose(ctrl.state, s["xi"][k + 1], rtol=1e-12, atol=1e-12)


def test_noise_is_seeded_and_has_the_requested_spread(loop2):
    kw = dict(Ts=1e-3, plant_integrator="rk4")
    a = simulate_sampled(loop2, 1.0, noise=[1e-3, 2e-3], seed=7, **kw)
    b = simulate_sampled(loop2, 1.0, noise=[1e-3, 2e-3], seed=7, **kw)
    c = simulate_sampled(loop2, 1.0, noise=[1e-3, 2e-3], seed=8, **kw)
    np.testing.assert_array_equal(a["v"], b["v"])
    assert not np.array_equal(a["v"], c["v"])
    dev = a["x1_meas"][:-1] - a["x1"][:-1]
    assert np.std(dev) == pytest.approx(1e-3, rel=0.1)
    assert np.std(a["x2_meas"][:-1] - a["x2"][:-1]) == pytest.approx(2e-3, rel=0.1)
    z = simulate_sampled(loop2, 1.0, noise=0.0, **kw)
    n = simulate_sampled(loop2, 1.0, **kw)
    np.testing.assert_array_equal(z["v"], n["v"])
    # the same settings as an options object, and keywords over an options object
    opts = SampledOptions(noise=[1e-3, 2e-3], seed=7, **kw)
    np.testing.assert_array_equal(simulate_sampled(loop2, 1.0, options=opts)["v"], a["v"])
    over = simulate_sampled(loop2, 1.0, options=opts, seed=8)
    np.testing.assert_array_equal(over["v"], c["v"])
    assert a.options == opts and over.options == opts.replace(seed=8)


def test_quantisation_saturation_and_delay(loop2):
    kw = dict(Ts=1e-3, plant_integrator="rk4")
    q = simulate_sampled(loop2, 1.0, quantisation=1e-3, **kw)
    xm = q.extra["samples"]["x_meas"]
    np.testing.assert_allclose(xm / 1e-3, np.round(xm / 1e-3), atol=1e-9)
    sat = simulate_sampled(loop2, 5.0, saturation=4.0, **kw)
    assert np.max(np.abs(sat["v"])) <= 4.0
    assert np.max(np.abs(sat["v_cmd"])) > 4.0  # the controller asked for more
    d = simulate_sampled(loop2, 1.0, delay=True, **kw)
    s = d.extra["samples"]
    applied = d["v"][:-1]
    assert applied[0] == 0.0
    np.testing.assert_array_equal(applied[1:], s["v_cmd"][:-1])


def test_a_too_slow_sample_rate_fails_with_a_message(loop2):
    res = simulate_sampled(loop2, 20.0, Ts=1e-2, plant_integrator="rk4")
    assert not res.success
    assert "unstable" in res.message and "t = " in res.message
    assert 0 < res.time[-1] < 20.0


def test_bad_input_names_the_parameter(loop2):
    for Ts in (0.0, -1e-3):
        with pytest.raises(ValueError, match="Ts must be > 0"):
            simulate_sampled(loop2, 1.0, Ts=Ts)
    with pytest.raises(ValueError, match=r"Ts = 0\.003 does not divide t_final = 1"):
        simulate_sampled(loop2, 1.0, Ts=3e-3)
    r = simulate_sampled(loop2, 1.0, Ts=3e-3, truncate=True, plant_integrator="rk4")
    assert r.extra["samples"]["t"].size == 333 and r.time[-1] == pytest.approx(0.999)
    with pytest.raises(ValueError, match=r"noise .*standard deviation.* must be >= 0"):
        simulate_sampled(loop2, 1.0, Ts=1e-3, noise=-1e-3)
    with pytest.raises(ValueError, match="noise must have length 2"):
        simulate_sampled(loop2, 1.0, Ts=1e-3, noise=[1e-3, 1e-3, 1e-3])
    with pytest.raises(ValueError, match="quantisation"):
        simulate_sampled(loop2, 1.0, Ts=1e-3, quantisation=0.0)
    with pytest.raises(ValueError, match="saturation must be > 0"):
        simulate_sampled(loop2, 1.0, Ts=1e-3, saturation=-2.0)
    with pytest.raises(ValueError, match="method must be one of"):
        simulate_sampled(loop2, 1.0, Ts=1e-3, method="heun")
    with pytest.raises(ValueError, match="plant_integrator"):
        simulate_sampled(loop2, 1.0, Ts=1e-3, plant_integrator="idas")
    with pytest.raises(TypeError, match=r"unknown simulation option.*dt"):
        simulate_sampled(loop2, 1.0, Ts=1e-3, dt=0.1)
    with pytest.raises(TypeError, match="options must be a SampledOptions"):
        simulate_sampled(loop2, 1.0, options={"Ts": 1e-3})


def read_csv(path) -> dict:
    with open(path, newline="") as fh:
        rows = list(csv.reader(fh))
    cols = np.array([[float(v) for v in row] for row in rows[1:]]).T
    return dict(zip(rows[0], cols, strict=True))


@pytest.fixture
def short_example2(tmp_path):
    """Example 2's scenario file with a 0.5 s horizon."""
    text = packaged("example2").read_text()
    assert "t_final = 80.0" in text
    path = tmp_path / "short2.toml"
    path.write_text(edit(text, "t_final = 80.0", "t_final = 0.5"))
    return path


def test_command_line_sampled_options(short_example2, tmp_path, capsys):
    out = tmp_path / "out"
    args = ["simulate", str(short_example2), "--out", str(out)]
    # the sampled-data options on the command line are those of a run from Python
    assert main([*args, "--sample-time", "2e-3", "--noise", "1e-4", "--quantisation", "1e-5",
                 "--saturation", "50", "--delay", "--seed", "4", "--method", "rk4"]) == 0
    assert "continuous run" in capsys.readouterr().out
    assert (out / "sampled_vs_continuous.png").stat().st_size > 1000
    got = read_csv(out / "signals.csv")
    opts = SampledOptions(Ts=2e-3, method="rk4", delay=True, noise=1e-4, quantisation=1e-5,
                          saturation=50.0, seed=4)
    want = simulate_sampled(load_scenario(short_example2).loop(), 0.5, options=opts)
    assert want.success and want.extra["samples"]["t"].size == 250
    np.testing.assert_array_equal(got["time"], want.time)
    for nm in ("x1", "x2", "v", "v_cmd", "x1_meas", "x2_meas"):
        np.testing.assert_array_equal(got[nm], want[nm], err_msg=nm)
    # without --sample-time the run is continuous (no sampled signals, no comparison)
    out_c = tmp_path / "cont"
    assert main(["simulate", str(short_example2), "--out", str(out_c)]) == 0
    assert "continuous run" not in capsys.readouterr().out
    assert "v_cmd" not in read_csv(out_c / "signals.csv")
    assert not (out_c / "sampled_vs_continuous.png").exists()
    # errors name the command-line option
    for extra, msg in ((["--noise", "1e-3", "--delay"], "--noise, --delay need.* --sample-time"),
                       (["--sample-time", "1e-3", "--noise", "-1"], "--noise .* must be >= 0"),
                       (["--sample-time", "0"], "--sample-time must be > 0")):
        assert main([*args, *extra]) == 2
        err = capsys.readouterr().err
        assert err.startswith("rabc simulate: error: ")
        assert len(err.strip().splitlines()) == 1
        assert re.search(msg, err), (extra, err)


def test_example1_and_the_figures(tmp_path):
    loop1 = example1.loop("rabc")
    cont = loop1.simulate(2.0)
    s = simulate_sampled(loop1, 2.0, Ts=1e-3, plant_integrator="rk4")
    assert s.success and s.max_abs_error(1, 2) < 3 * cont.max_abs_error(1, 2)
    fig = plots.fig_sampled_vs_continuous(s, cont, window=(1.0, 2.0))
    plots.save(fig, tmp_path / "cmp.png")
    sw = ts_sweep(loop1, [1e-3, 2e-3], t_final=2.0, window=(1.0, 2.0), continuous=cont,
                  plant_integrator="rk4")
    assert sw.max_abs_error.shape == (2,) and all(sw.success)
    assert np.all(np.isfinite(sw.max_abs_deviation)) and np.all(sw.max_abs_deviation > 0)
    assert sw.rows()[0].ratio_to_continuous == pytest.approx(sw.max_abs_error[0] / sw.continuous)
    plots.save(plots.fig_ts_sweep(sw), tmp_path / "sweep.png")
    assert (tmp_path / "cmp.png").stat().st_size > 1000
    assert (tmp_path / "sweep.png").stat().st_size > 1000


def test_the_period_cache_key_holds_every_setting_that_shapes_the_period():
    """The key is derived from the options: a setting that shapes the period Function changes
    it, one that is an input or read between calls does not. A new field must be added here."""
    from rabc.simulation.sampled import NOT_IN_PERIOD, _key

    base = SampledOptions()
    shaping = {"Ts": 2e-3, "method": "rk4", "guard": False, "delay": True, "substeps": 2,
               "plant_integrator": "rk4", "rtol": 1e-9, "atol": 1e-11, "rk_steps": 8,
               "max_steps": 10, "compiled": False, "quantisation": 1e-3, "saturation": 5.0,
               "rate_limit": 2.0, "inverse_width": 3.0, "noise": 1e-3}
    inputs = {"seed": 3, "truncate": True, "state_bound": 10.0, "timeout": 5.0}
    fields = {f.name for f in dataclasses.fields(SampledOptions)}
    assert set(shaping) | set(inputs) == fields and set(inputs) == NOT_IN_PERIOD
    for name, value in shaping.items():
        assert _key(base.replace(**{name: value})) != _key(base), name
    for name, value in inputs.items():
        assert _key(base.replace(**{name: value})) == _key(base), name
    # the quantisation step and the actuator limit are inputs: only whether they are set counts
    assert _key(base.replace(saturation=5.0)) == _key(base.replace(saturation=7.0))
    assert _key(base.replace(quantisation=1e-3)) == _key(base.replace(quantisation=1e-4))
    # the slew limit and the noise's size too (the noise's presence shapes the inverse)
    assert _key(base.replace(rate_limit=2.0)) == _key(base.replace(rate_limit=3.0))
    assert _key(base.replace(noise=1e-3)) == _key(base.replace(noise=1e-4))
