"""The sampled loop at a board's rate: boxed estimates, the rate limit, and their refusals."""

from __future__ import annotations

import numpy as np
import pytest
from edits import edit

import rabc
from rabc.analysis.health import health_warnings
from rabc.cli import main
from rabc.design.rates import rate_check, robust_gain_crossing
from rabc.model.deadzone import smooth_inverse
from rabc.scenarios import ScenarioError, loads, packaged
from rabc.simulation.metrics import metric_values
from rabc.study import example2


def example2_text(t_final: float = 2.0) -> str:
    return edit(packaged("example2").read_text(), "t_final = 80.0", f"t_final = {t_final}")


SAMPLED = ("t_final = 2.0", "t_final = 2.0\nsample_time = 0.01")


# -- every estimate boxed ------------------------------------------------------------------
def test_a_sampled_file_boxes_the_deadzone_estimates_without_the_adaptation_table():
    cont = loads(example2_text(), "c.toml").deadzone_model()
    samp = loads(edit(example2_text(), *SAMPLED), "s.toml").deadzone_model()
    assert cont.eta_min is None  # the paper's law, unprojected
    # the default bounds br_max = -bl_min = 2 max(br, -bl) = 10, times the known slopes 1
    assert samp.eta_min.tolist() == [0.0, -10.0] and samp.eta_max.tolist() == [10.0, 0.0]


def test_unset_eta_widths_follow_the_default_box():
    text = edit(edit(example2_text(), *SAMPLED), "width_eta = 0.1\n", "")
    law = loads(text, "s.toml").law()
    assert np.allclose(law.params.defaults["width_eta"], [0.1, 0.1])  # 1 % of 10


def test_the_estimates_stay_in_their_default_box_in_a_sampled_run():
    # noise drives the unboxed estimates to 65 and -62 over this run (true: 5 and -3)
    text = edit(edit(example2_text(20.0), "t_final = 20.0",
                     "t_final = 20.0\nsample_time = 0.001\nnoise = 1e-3"),
                "width_eta = 0.1\n", "")
    res = loads(text, "s.toml").simulate().result
    assert res.success
    for j, (lo, hi) in enumerate(((0.0, 10.0), (-10.0, 0.0))):
        e = res[f"eta_hat[{j}]"]
        assert lo - 0.1 <= e.min() and e.max() <= hi + 0.1  # the box and its 1 % width


@pytest.mark.parametrize("old, new, where", [
    ("true = 3.0", "true = 12.0", r"plant\.theta\.sigma\.true: .*outside the box"),
    ("model = \"known_slopes\"                  # unknown eta = [m_r b_r, m_l b_l]",
     "model = \"known_slopes\"\n[controller.adaptation]\nbr_max = 4.0\nbl_min = -6.0",
     r"controller\.adaptation\.br_max: br_max = 4 is below br = 5"),
    ("width_theta = 0.1 ", "width_theta = 10.0 ",
     r"controller\.width_theta: width_theta\[0\] = 10 is not below the span 10"),
    ("width_Theta = 0.1 ", "width_Theta = 70.0 ", r"controller\.width_Theta: "),
])
def test_a_box_that_excludes_the_value_or_a_width_as_wide_as_its_box_is_refused(old, new, where):
    text = example2_text()
    if "adaptation" in new:  # the table goes under [controller]
        text = edit(text, old, "model = \"known_slopes\"")
        text = edit(text, "width_eta = 0.1\n",
                    "width_eta = 0.1\n[controller.adaptation]\nbr_max = 4.0\nbl_min = -6.0\n")
    else:
        text = edit(text, old, new)
    with pytest.raises(ScenarioError, match=where):
        loads(text, "bad.toml")


def test_a_width_eta_as_wide_as_the_default_box_is_refused():
    text = edit(edit(example2_text(), *SAMPLED), "width_eta = 0.1", "width_eta = 10.0")
    with pytest.raises(ScenarioError, match=r"controller\.width_eta: width_eta\[0\] = 10"):
        loads(text, "bad.toml")


# -- the rate limit ------------------------------------------------------------------------
def test_the_rate_limit_bounds_every_step_of_the_applied_command():
    loop = example2.loop("rabc")
    Ts, rate = 1e-2, 20.0
    free = rabc.simulate_sampled(loop, 5.0, Ts=Ts)
    lim = rabc.simulate_sampled(loop, 5.0, Ts=Ts, rate_limit=rate, saturation=8.0)
    steps = lambda r: np.abs(np.diff(np.concatenate([[0.0], r["v"][:-1]])))  # noqa: E731
    assert steps(free).max() > 5 * rate * Ts  # the premise: the free command steps further
    assert lim.success and steps(lim).max() <= rate * Ts * (1 + 1e-12)
    assert np.abs(lim["v"]).max() <= 8.0
    # the controller's own output is not limited: the limit acts at the plant's input
    assert np.abs(np.diff(lim["v_cmd"][:-1])).max() > rate * Ts


@pytest.mark.parametrize("value", [0.0, -1.0])
def test_a_rate_limit_not_above_zero_is_refused_by_name(value):
    with pytest.raises(ValueError, match="rate_limit"):
        rabc.SampledOptions(Ts=1e-2, rate_limit=value)
    text = edit(example2_text(), *SAMPLED)
    text = edit(text, "sample_time = 0.01", f"sample_time = 0.01\nrate_limit = {value}")
    with pytest.raises(ScenarioError, match=r"simulation\.rate_limit: must be > 0"):
        loads(text, "bad.toml")


def test_rate_limit_needs_a_sample_time():
    text = edit(example2_text(), "t_final = 2.0", "t_final = 2.0\nrate_limit = 5.0")
    with pytest.raises(ScenarioError, match=r"simulation\.rate_limit: needs sample_time"):
        loads(text, "bad.toml")


# -- the dead-zone inverse under noise ----------------------------------------------------------
def _reversals(v: np.ndarray) -> int:
    nz = np.sign(v[v != 0])
    return int(np.count_nonzero(nz[1:] != nz[:-1]))


def _paper_inverse(res, eps: float) -> np.ndarray:
    th = np.array([res[f"theta_d_hat[{k}]"][:-1] for k in range(4)])
    return np.array([float(smooth_inverse(u, th[:, i], eps))
                     for i, u in enumerate(res["u_d"][:-1])])


def test_without_noise_the_sampled_command_is_the_papers_inverse():
    loop = example2.loop("rabc")
    res = rabc.simulate_sampled(loop, 2.0, Ts=1e-3)
    eps = float(loop.law.params.defaults["eps"][0])
    assert np.allclose(res["v_cmd"][:-1], _paper_inverse(res, eps), rtol=1e-12, atol=1e-12)


def test_with_noise_the_inverse_widens_and_hunts_less():
    loop = example2.loop("rabc")
    kw = dict(Ts=1e-3, noise=1e-4, saturation=20.0, plant_integrator="rk4", seed=1)
    paper = rabc.simulate_sampled(loop, 5.0, **kw)  # the default: the paper's inverse
    wide = rabc.simulate_sampled(loop, 5.0, inverse_width=3.0, **kw)
    eps = float(loop.law.params.defaults["eps"][0])
    assert np.allclose(paper["v_cmd"][:-1], _paper_inverse(paper, eps), rtol=1e-12,
                       atol=1e-12)
    assert not np.allclose(wide["v_cmd"][:-1], _paper_inverse(wide, eps))
    assert paper.success and wide.success
    assert _reversals(wide.extra["samples"]["v_cmd"]) < 0.5 * _reversals(
        paper.extra["samples"]["v_cmd"])


def test_a_negative_inverse_width_is_refused_by_name():
    with pytest.raises(ValueError, match="inverse_width"):
        rabc.SampledOptions(Ts=1e-2, inverse_width=-1.0)


# -- adaptation never silently frozen -------------------------------------------------------------
def test_a_gate_that_never_opened_says_what_would_open_it():
    text = edit(example2_text(), *SAMPLED)
    text = edit(text, "width_eta = 0.1\n", "width_eta = 0.1\n[controller.adaptation]\n"
                                           "deadband = 5.0\n")
    sc = loads(edit(text, "sample_time = 0.01", "sample_time = 0.001"), "frozen.toml")
    res = sc.simulate().result
    vals = metric_values(res)
    assert vals["adaptation_active_share[theta_hat[0]]"] == 0  # the premise: it never opened
    ws = [w for w in health_warnings(vals) if w.kind == "gate_never_open"]
    assert ws, "the frozen gate is reported"
    msg = ws[0].message
    assert f"max |e| = {vals['max_abs_error']:.3g}" in msg and "deadband below" in msg


def test_an_estimate_pinned_on_its_box_says_how_to_free_it():
    res = rabc.simulate(example2.loop("rabc"), 2.0)
    ws = [w for w in health_warnings(metric_values(res)) if w.kind == "pinned_estimate"]
    assert ws and "widen the box" in ws[0].message


# -- the loop's rates against the sample rate ------------------------------------------------------
def test_the_robust_gain_crossing_is_where_the_gain_meets_the_sample_rate():
    ks, th, a3, a1, a2, Ts = 2.0, 7.0, 300.0, 0.5, 1.5, 0.05
    t = robust_gain_crossing(ks, th, a3, a1, a2, 0.0, Ts)
    delta = a3 / (a1 * t * t + a2)
    assert ks * th ** 2 / delta == pytest.approx(1 / Ts, rel=1e-12)
    assert robust_gain_crossing(ks, th, a3, a1, a2, ks * th ** 2 * Ts, Ts) is None


def test_rate_check_names_what_does_not_fit_and_what_to_change():
    text = edit(example2_text(80.0), "t_final = 80.0", "t_final = 80.0\nsample_time = 0.1")
    lines = rate_check(loads(text, "s.toml").law(), 0.1, 80.0)
    assert any(ln.startswith("gain k[1] = 200 /s") for ln in lines)
    robust = [ln for ln in lines if "robust term" in ln]
    assert robust and "delta_min >= 360" in robust[0]  # k_s Θ_max² Ts = 1 · 60² · 0.1
    floored = edit(text, "M = 50.0", "M = 50.0\ndelta_min = 400.0")
    assert not [ln for ln in rate_check(loads(floored, "s.toml").law(), 0.1, 80.0)
                if "robust term" in ln]


def test_check_prints_the_rates_of_a_sampled_scenario(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(edit(example2_text(80.0), "t_final = 80.0",
                         "t_final = 80.0\nsample_time = 0.1"))
    assert main(["check", str(path)]) == 0
    out = capsys.readouterr().out
    assert "rates against Ts = 0.1 s:" in out and "passes 1/Ts at t = 3.59 s" in out


# -- the shipped 10 Hz example ------------------------------------------------------------------
def test_the_shipped_heading_autopilot_fits_its_sample_rate_and_keeps_its_limits(capsys):
    assert main(["check", "ship-heading"]) == 0
    assert ("rates against Ts = 0.1 s: every gain, robust gain and filter frequency fits"
            in capsys.readouterr().out)
    sc = loads(edit(packaged("ship-heading").read_text(), "t_final = 300.0", "t_final = 60.0")
               .replace("windows = [[150.0, 300.0]]", "windows = []"), "ship.toml")
    res = sc.simulate().result
    assert res.success and sc.sampled.Ts == 0.1
    v = res.extra["samples"]["v_cmd"]
    applied = res["v"][:-1]
    assert np.abs(applied).max() <= 0.6 and np.abs(v).max() > 0  # the limit holds
    steps = np.abs(np.diff(np.concatenate([[0.0], applied])))
    assert steps.max() <= 0.1 * 0.1 * (1 + 1e-12)  # the slew limit holds


def test_the_command_line_refuses_a_rate_limit_not_above_zero(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["simulate", "example2", "--sample-time", "1e-3", "--rate-limit", "0",
                 "--out", str(out)]) == 2
    assert "--rate-limit" in capsys.readouterr().err and not out.exists()
