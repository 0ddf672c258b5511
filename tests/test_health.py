"""Actuator-health and identifiability metrics, the health warnings, and what uses them.

The metrics of ``metrics.csv`` are checked against the documented definitions computed here
from ``signals.csv`` and the scenario's own equations (not from rabc's metric code, nor from
its plant Function).
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from rabc.analysis.health import REVERSALS_PER_MIN_MAX, SATURATION_SHARE_MAX, health_warnings
from rabc.campaign import Backend, run_campaign
from rabc.cli import main
from rabc.errors import ParameterError
from rabc.scenarios import ScenarioRunner, loads, packaged
from rabc.simulation.health import per_estimate_names
from rabc.simulation.metrics import (
    EXCITATION_MIN,
    HEALTH_METRICS,
    METRIC_NAMES,
    Metrics,
    metric_values,
)

#: Example 1 with a second unknown parameter whose regressor x1³ stays near 1e-6 while the
#: output tracks 0.01 sin t: the run carries almost nothing of it.
UNIDENTIFIABLE = (packaged("example1").read_text()
                  .replace('name = "example1"', 'name = "unidentifiable"')
                  .replace("[plant.deadzone]", '[plant.theta.alpha]\ntrue = 1.0\nmin = 0.0\n'
                                               'max = 5.0\nphi = ["x1^3"]\n\n[plant.deadzone]')
                  .replace('expression = "atan(sin(t)) * (1 - exp(-0.01*t^3))"',
                           'expression = "0.01 * sin(t)"')
                  .replace("Gamma = 500.0", "Gamma = [500.0, 500.0]")
                  .replace("theta_hat0 = 0.5", "theta_hat0 = [0.5, 0.5]"))


def _read(path: Path) -> dict[str, np.ndarray]:
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {k: np.array([float(r[j]) for r in rows[1:]]) for j, k in enumerate(rows[0])}


def _metrics_row(path: Path) -> dict[str, float]:
    with open(path, newline="") as f:
        row = next(csv.DictReader(f))
    return {k: float(v) for k, v in row.items() if k in HEALTH_METRICS or "[" in k}


def _rms(a):
    return math.sqrt(float(np.mean(np.asarray(a) ** 2)))


def _expected(sig: dict[str, np.ndarray], *, Ts: float | None, limit: float | None,
              t_final: float, boxes: dict[str, tuple[float, float]],
              terms: dict[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, float]:
    """The documented definitions, from the columns of signals.csv."""
    t = sig["time"]
    if Ts is None:  # a continuous run: every point of the output grid
        k = np.ones(t.size, dtype=bool)
    else:  # the sample instants t_k = k Ts, k = 0 … N-1
        r = t / Ts
        k = (np.abs(r - np.round(r)) < 1e-6) & (t < t_final - Ts / 2)
    v, tk = sig["v"][k], t[k]
    out = {"saturation_share": float(np.mean(np.abs(v) >= limit * (1 - 1e-9))) if limit else 0.0}
    s = np.sign(v[v != 0])
    span = v.size * Ts if Ts is not None else tk[-1] - tk[0]
    out["reversals_per_min"] = np.count_nonzero(s[1:] != s[:-1]) / (span / 60)
    dv = np.abs(np.diff(v))
    out["tv_per_sample"] = dv.sum() / dv.size
    out["max_rate"] = float(np.max(dv / (Ts if Ts is not None else np.diff(tk))))
    for name in [c for c in sig if c.startswith(("theta_hat[", "Theta_hat[", "eta_hat["))]:
        gate = sig.get(f"adapt_gain[{_state_index(sig, name)}]")
        out[f"adaptation_active_share[{name}]"] = (1.0 if gate is None
                                                   else float(np.mean(gate[k] > 0)))
    for name, (lo, hi) in boxes.items():
        est = sig[name][k]
        tol = 1e-9 * max(abs(lo), abs(hi))
        out[f"at_bound_share[{name}]"] = float(np.mean((est >= hi - tol) | (est <= lo + tol)))
    for name, (term, channel) in terms.items():
        out[f"excitation[{name}]"] = _rms(term[k]) / _rms(channel[k])
    return out


def _state_index(sig, name: str) -> int:
    """The position of an estimate's law among the adaptation states (θ̂, then Θ̂, then η̂)."""
    order = [c for fam in ("theta_hat", "Theta_hat", "eta_hat") for c in sig
             if c.startswith(fam + "[")]
    return order.index(name)


def _compare(got: dict[str, float], want: dict[str, float]) -> None:
    assert set(got) == set(want)
    for k, w in want.items():
        assert got[k] == pytest.approx(w, rel=1e-12, abs=1e-12), k


SAMPLED_ADAPTED = (packaged("tune-example2").read_text()
                   .replace('base = "campaign-example2.toml"', f'base = "'
                            f'{packaged("campaign-example2")}"')
                   + '\n[controller.adaptation]\ndeadband = "auto"\n')
#: ... and a limit the command reaches in its first seconds
ADAPTED_LIMITED = SAMPLED_ADAPTED.replace("saturation = 20.0", "saturation = 4.0")


@pytest.mark.parametrize("case", ["tune-example2", "adapted", "example1"])
def test_the_health_metrics_of_metrics_csv_follow_their_definitions(tmp_path, case, capsys):
    argv = []
    if case == "adapted":  # dead-bands (the gates open and close), boxed η̂, a lower limit
        f = tmp_path / "adapted.toml"
        f.write_text(ADAPTED_LIMITED)
        src, Ts, limit = str(f), 1e-3, 4.0
    else:
        src = case
        Ts, limit = (1e-3, 20.0) if case == "tune-example2" else (None, None)
    out = tmp_path / "o"
    assert main(["simulate", src, "--out", str(out), "--t-final", "2", *argv]) == 0
    sig = _read(out / "signals.csv")
    x1, u = sig["x1"], sig["u"]
    if case == "example1":  # x' = u + a φ(x) + d, a = 1; symmetric dead-zone, η = b = 1
        phi = (1 - np.exp(-x1)) / (1 + np.exp(-x1))
        xdot = u + 1.0 * phi + sig["d1"]
        terms = {"a": (1.0 * phi, xdot), "eta[0]": (1.0 * sig["omega_reg[0]"], u)}
        boxes = {"theta_hat[0]": (0.0, 5.0), "Theta_hat[0]": (0.0, 30.0)}
    else:  # x2' = u - σ x2 + d2, σ = 3; η = [m_r b_r, m_l b_l] = [5, -3]
        x2 = sig["x2"]
        xdot2 = u - 3.0 * x2 + sig["d2"]
        terms = {"sigma": (-3.0 * x2, xdot2), "eta[0]": (5.0 * sig["omega_reg[0]"], u),
                 "eta[1]": (-3.0 * sig["omega_reg[1]"], u)}
        boxes = {"theta_hat[0]": (0.0, 10.0), "Theta_hat[0]": (0.0, 60.0),
                 "Theta_hat[1]": (0.0, 60.0)}
        # b_r <= 10, b_l >= -10: twice the wider breakpoint (a sampled file boxes η̂ without
        # the table too)
        if case in ("adapted", "tune-example2"):
            boxes |= {"eta_hat[0]": (0.0, 10.0), "eta_hat[1]": (-10.0, 0.0)}
    want = _expected(sig, Ts=Ts, limit=limit, t_final=2.0, boxes=boxes, terms=terms)
    got = _metrics_row(out / "metrics.csv")
    _compare(got, want)
    if case == "adapted":  # the gates were read, they did close at times; the limit was hit
        assert 0 < got["adaptation_active_share[theta_hat[0]]"] < 1
        assert got["saturation_share"] > 0
    if case != "example1":
        assert got["reversals_per_min"] > 0
    line = capsys.readouterr().out
    assert (got["saturation_share"] > SATURATION_SHARE_MAX) == ("on its limit" in line)
    assert (got["reversals_per_min"] > REVERSALS_PER_MIN_MAX) == ("reverses" in line)


@pytest.mark.parametrize("example", ["example1", "example2"])
def test_the_papers_continuous_examples_have_no_health_warning(tmp_path, capsys, example):
    assert main(["simulate", example, "--out", str(tmp_path / "o")]) == 0
    line = capsys.readouterr().out
    assert "certificate (Theorem 1) holds" in line and "health" not in line
    row = _metrics_row(tmp_path / "o" / "metrics.csv")
    assert health_warnings(row) == ()
    assert min(v for k, v in row.items() if k.startswith("excitation")) > 100 * EXCITATION_MIN


def test_the_sampled_tune_example_warns_of_its_reversals_and_keeps_exit_0(tmp_path, capsys):
    out = tmp_path / "o"
    assert main(["simulate", "tune-example2", "--out", str(out), "--t-final", "2"]) == 0
    row = _metrics_row(out / "metrics.csv")
    assert row["reversals_per_min"] > REVERSALS_PER_MIN_MAX  # the command chatters at ±20
    line = capsys.readouterr().out
    assert "health WARNING" in line
    assert f"reverses {row['reversals_per_min']:.0f} times a minute" in line


def test_an_unidentifiable_parameter_is_warned_about_and_the_others_are_not():
    sc = loads(UNIDENTIFIABLE)
    out = ScenarioRunner(sc, certificate=False).run(t_final=20.0)
    vals = metric_values(out.result)
    assert vals["excitation[alpha]"] < EXCITATION_MIN < vals["excitation[a]"]
    ws = health_warnings(vals)
    assert [(w.kind, w.subject) for w in ws] == [("unidentifiable", "alpha")]
    from rabc.analysis.verdict import verdict

    line = verdict(out, ScenarioRunner(sc).loop.law).line()
    assert "alpha is not identifiable from this run" in line


def test_metric_values_agree_with_the_metrics_row_and_take_a_window():
    sc = loads(UNIDENTIFIABLE)
    res = ScenarioRunner(sc, certificate=False).run(t_final=4.0).result
    whole = metric_values(res)
    row = dict(res.metrics().columns())
    assert set(METRIC_NAMES) <= set(whole)
    for k, v in whole.items():
        assert row[k] == v, k
    assert [k for k in whole if "[" in k] == list(per_estimate_names(ScenarioRunner(sc).loop))
    m = res.metrics()
    assert Metrics.from_json(m.to_json()) == m  # the campaign store keeps the health columns
    w = metric_values(res, (1.0, 3.0))
    assert w["max_abs_error"] == res.max_abs_error(1.0, 3.0)
    inside = (res.time >= 1.0 - 1e-12) & (res.time <= 3.0 + 1e-12)
    v = res["v"][inside]
    assert w["tv_per_sample"] == pytest.approx(np.abs(np.diff(v)).mean(), rel=1e-14)
    assert all(math.isnan(x) for x in metric_values(res, (1.0, 9.0)).values())  # past the end
    with pytest.raises(ParameterError, match="0 <= t0 < t1"):
        metric_values(res, (3.0, 1.0))


def test_a_campaign_counts_the_health_warnings_of_its_runs(tmp_path):
    text = SAMPLED_ADAPTED.replace("t_final = 80.0", "t_final = 0.5").replace(
        "runs = 200", "runs = 3")
    summary = run_campaign(loads(text), tmp_path, backend=Backend(workers=1), progress=False)
    from rabc.campaign.store import Store

    store = Store(tmp_path, readonly=True)
    try:
        rows = [r for r in store.rows() if r.ok]
    finally:
        store.close()
    direct = sum(r.metrics.column("reversals_per_min") > REVERSALS_PER_MIN_MAX for r in rows)
    assert summary.warnings["reversals"] == direct == 3
    assert "health warnings in 3 of the 3 runs" in summary.line()
    md = (tmp_path / "summary.md").read_text()
    assert "## Health warnings" in md and "| reversals | 3 |" in md


def test_a_tune_leaves_the_rate_of_an_unexcited_parameter_alone(tmp_path):
    pytest.importorskip("cma")
    from rabc.tuning import run_tune, tune_def
    from rabc.tuning.excitation import unexcited_gains

    text = UNIDENTIFIABLE.replace("t_final = 80.0", "t_final = 4.0") + """
[campaign]
runs = 2
seed = 1
[campaign.parameters]
"plant.deadzone.br" = { dist = "uniform", low = 0.8, high = 1.2 }
[tune]
seed = 2
train = 1
holdout = 1
generations = 1
popsize = 2
objective = { iae = 1.0 }
[tune.parameters]
"controller.Gamma[0]" = { low = 50.0, high = 5000.0, scale = "log" }
"controller.Gamma[1]" = { low = 50.0, high = 5000.0, scale = "log" }
"controller.k" = { low = 50.0, high = 200.0, scale = "log" }
[[tune.constraints]]
check = "no_failed_runs"
"""
    sc = loads(text)
    td = tune_def(sc)
    runner = ScenarioRunner(sc, sampled=None, certificate=False)
    skipped = unexcited_gains(td, runner, {"controller.Gamma[0]": 500.0,
                                           "controller.Gamma[1]": 500.0, "controller.k": 100.0})
    assert list(skipped) == ["controller.Gamma[1]"]
    assert "alpha has excitation" in skipped["controller.Gamma[1]"]
    result = run_tune(sc, tmp_path, backend=Backend(workers=1), progress=False)
    assert list(result.skipped) == ["controller.Gamma[1]"]
    kept = {"controller.Gamma[0]", "controller.k"}
    assert {p.path for p in result.definition.parameters} == kept
    assert all(set(c.values) == kept for g in result.history for c in g)


def test_the_windowed_health_columns_follow_their_definitions(tmp_path):
    # a window the file asks for gets the command's health metrics over it, as max |e| does
    f = tmp_path / "windowed.toml"
    f.write_text(f'base = "{packaged("tune-example2")}"\n'
                 '[metrics]\nwindows = [[50.0, 80.0], [1.0, 2.0]]\n')
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out), "--t-final", "2"]) == 0
    sig = _read(out / "signals.csv")
    inside = (sig["time"] >= 1.0 - 1e-12) & (sig["time"] <= 2.0 + 1e-12)
    want = _expected({k: c[inside] for k, c in sig.items()}, Ts=1e-3, limit=20.0, t_final=2.0,
                     boxes={}, terms={})
    with open(out / "metrics.csv", newline="") as fh:
        row = next(csv.DictReader(fh))
    got = {k: float(row[f"{k}_1_2"]) for k in HEALTH_METRICS}
    _compare(got, {k: want[k] for k in HEALTH_METRICS})
    assert got["tv_per_sample"] != float(row["tv_per_sample"])  # not the whole run's
