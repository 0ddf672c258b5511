"""Gain tuning and sensitivity: the [tune] table, constraint handling, resuming after SIGKILL,
the tuned file, and Sobol indices that find the one parameter a metric depends on."""

from __future__ import annotations

import json
import os
import re
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import hold
import pytest
from edits import edit

from rabc.cli import main
from rabc.scenarios import load, loads, packaged

pytest.importorskip("cma")
pytest.importorskip("SALib")

import contextlib

from rabc.campaign import Backend
from rabc.tuning import Parameter, run_tune, tune_def
from rabc.tuning.sensitivity import run_sensitivity

#: A short continuous-time Example 2 with one uncertain plant value and a small tune.
SMALL = """base = "example2.toml"
name = "small"
[simulation]
t_final = 2.0
[campaign]
runs = 4
seed = 3
[campaign.parameters]
"plant.deadzone.br" = {{ dist = "uniform", low = 4.0, high = 6.0 }}
[tune]
seed = 5
train = {train}
holdout = 4
generations = {generations}
popsize = 4
objective = {{ iae = 1.0 }}
aggregate = "max"
[tune.parameters]
"controller.k[0]" = {{ low = {k0_low}, high = {k0_high}, scale = "log" }}
"controller.k[1]" = {{ low = {k1_low}, high = {k1_high}, scale = "log" }}
[[tune.constraints]]
check = "gain_condition"
[[tune.constraints]]
check = "no_failed_runs"
[[tune.constraints]]
metric = "max_abs_v"
max_ratio = 3.0
"""


def small(tmp_path: Path, name: str = "t.toml", **kw) -> Path:
    args = dict(train=3, generations=3, k0_low=50.0, k0_high=800.0, k1_low=5.0, k1_high=80.0)
    args.update(kw)
    f = tmp_path / name
    f.write_text(SMALL.format(**args))
    return f


def test_the_tune_table_is_checked_with_file_and_line(tmp_path):
    f = small(tmp_path)
    td = tune_def(load(f))
    assert [p.path for p in td.parameters] == ["controller.k[0]", "controller.k[1]"]
    assert td.describe_objective() == "worst case of iae"
    bad = edit(f.read_text(), '"controller.k[1]"', '"plant.deadzone.bl"')
    with pytest.raises(ValueError, match=r't\.toml:\d+:\d+: tune\.parameters\."plant\.deadzone'
                                         r'\.bl": only controller fields are tuned'):
        tune_def(loads(bad, "t.toml", base_dir=tmp_path))
    bad = edit(f.read_text(), 'metric = "max_abs_v"', 'metric = "max_abs_vv"')
    with pytest.raises(ValueError, match=r"tune\.constraints\[2\]\.metric: must be one of .*did "
                                         r"you mean 'max_abs_v'"):
        tune_def(loads(bad, "t.toml", base_dir=tmp_path))
    bad = edit(f.read_text(), "low = 50.0, high = 800.0", "low = 800.0, high = 50.0")
    with pytest.raises(ValueError, match=r"high = 50 must exceed low = 800"):
        tune_def(loads(bad, "t.toml", base_dir=tmp_path))


def test_a_tune_improves_its_objective_and_writes_a_runnable_file(tmp_path, capsys,
                                                                  monkeypatch):
    monkeypatch.chdir(tmp_path)  # nothing is written outside --out (cma logs nothing)
    # the plant in a base file of the user's, beside the tuned file's source
    (tmp_path / "proj").mkdir()
    (tmp_path / "proj" / "plant.toml").write_text(packaged("example2").read_text())
    f = small(tmp_path)
    original = edit(f.read_text(), 'base = "example2.toml"\n',
                    'base = "proj/plant.toml"   # the plant, kept by the tuned file\n')
    f.write_text(original)
    out = tmp_path / "o"
    code = main(["tune", str(f), "--out", str(out), "--workers", "1", "--no-progress"])
    cap = capsys.readouterr()
    assert code == 0, cap.err
    data = json.loads((out / "tune.json").read_text())
    base, tuned = data["baseline"], data["tuned"]
    assert tuned["train"]["objective"] < base["train"]["objective"]
    assert all(c["ok"] for c in tuned["train"]["constraints"])
    assert tuned["train"]["feasible"] and tuned["holdout"]["feasible"]
    tuned_file = out / "small-tuned.toml"
    assert {"small-tuned.toml", "tune.md", "convergence.png", "nominal.png"} <= {
        p.name for p in out.iterdir()}
    # the original, line for line, with only the tuned values, the name and base's path
    # (now relative to the tuned file's folder) changed, below a header of comments
    text = tuned_file.read_text()
    assert text.startswith("# Written by `rabc tune")
    body = text[text.index("\n\n") + 2:].splitlines()
    changed = [(a, b) for a, b in zip(original.splitlines(), body, strict=False) if a != b]
    tail = body[len(original.splitlines()):]  # the controller table, set in the base only
    assert changed == [
        ('base = "proj/plant.toml"   # the plant, kept by the tuned file',
         'base = "../proj/plant.toml"   # the plant, kept by the tuned file'),
        ('name = "small"', 'name = "small-tuned"')]
    k = [tuned["values"]["controller.k[0]"], tuned["values"]["controller.k[1]"]]
    assert tail == ["", "[controller]", f"k = [{k[0]!r}, {k[1]!r}]"]
    sc = load(tuned_file)
    assert [sc.numeric_fields()[f"controller.k[{i}]"] for i in (0, 1)] == k
    assert sc.sources == [str(tuned_file), "plant.toml"]
    monkeypatch.chdir(out)  # run as is, from its own folder and from elsewhere
    assert main(["simulate", "small-tuned.toml", "--out", str(tmp_path / "s")]) == 0
    monkeypatch.chdir(tmp_path)
    assert main(["simulate", str(tuned_file), "--out", str(tmp_path / "s")]) == 0
    assert "on 4 held-out draws" in cap.out
    assert sorted(p.name for p in tmp_path.iterdir()) == ["o", "proj", "s", "t.toml"]


@pytest.mark.parametrize(("low", "high", "scale", "x", "end"), [
    (0.005, 50.0, "log", 49.96, "high"),       # ε 49.96 of 50
    (1.0, 15.0, "linear", 14.97, "high"),      # a gain 14.97 of 15
    (1.0, 15.0, "linear", 14.85, None),        # 1.07 % of the width below the upper end
    (1.0, 15.0, "linear", 1.13, "low"),        # 0.93 % above the lower end
    (0.1, 1000.0, "log", 0.1 * 10 ** (4 * 0.0099), "low"),
    (0.1, 1000.0, "log", 0.1 * 10 ** (4 * 0.0101), None),
])
def test_a_value_within_one_percent_of_an_end_of_its_box_is_at_its_bound(low, high, scale,
                                                                        x, end):
    assert Parameter("controller.k[0]", low, high, scale).at_bound(x) == end


def test_a_tuned_value_at_the_edge_of_its_box_is_flagged_in_tune_md_and_on_the_terminal(
        tmp_path, capsys, monkeypatch):
    # which value is at its bound is the predicate's (tested above): here k[1] is, k[0] not
    monkeypatch.setattr(Parameter, "at_bound", lambda self, x, within=0.01:
                        "high" if self.path == "controller.k[1]" else None)
    f = small(tmp_path, train=1, generations=1)
    out = tmp_path / "o"
    assert main(["tune", str(f), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    err = capsys.readouterr().err
    assert re.fullmatch(r"rabc tune: warning: controller\.k\[1\] = [\d.]+ is at the upper end "
                        r"of its box \[5, 80\]: a better value may lie above it; widen the box "
                        r"in \[tune\.parameters\] and tune again\n", err), err
    md = (out / "tune.md").read_text()
    assert re.search(r"\| controller\.k\[1\] \| 20 \| [\d.]+ \| \[5, 80\], log — \*\*at its "
                     r"upper end\*\* \|", md), md
    assert re.search(r"\| controller\.k\[0\] \| 200 \| [\d.]+ \| \[50, 800\], log \|", md)
    assert md.count("- **At the edge of its box:** controller.k[1] = ") == 1
    assert "box:** controller.k[0]" not in md


def test_bounds_that_force_the_gain_condition_to_fail_give_no_tuned_controller(tmp_path,
                                                                              capsys):
    # Λ = [[k1, -1/2], [-1/2, k2]] (c = 1) is not positive definite for k1, k2 <= 0.2
    f = small(tmp_path, k0_low=0.05, k0_high=0.2, k1_low=0.05, k1_high=0.2)
    out = tmp_path / "o"
    assert main(["tune", str(f), "--out", str(out), "--workers", "1", "--no-progress"]) == 1
    cap = capsys.readouterr()
    assert "no candidate met every constraint in 3 generations" in cap.out
    assert "rabc tune: no candidate met every constraint" in cap.err
    assert not (out / "small-tuned.toml").exists()
    md = (out / "tune.md").read_text()
    assert "no tuned controller is written" in md
    assert "| gain condition (53): λ_min(Λ) > 0 | 0 of 12 candidates |" in md
    # no candidate failing (53) was simulated: only the baseline's and the held-out runs
    con = sqlite3.connect(out / "tune.sqlite")
    n = con.execute("SELECT count(*) FROM runs WHERE idx < 1000000000").fetchone()[0]
    con.close()
    assert n == 3  # the baseline's three training runs


def _result(out: Path) -> dict:
    data = json.loads((out / "tune.json").read_text())
    return {"values": data["tuned"]["values"], "objective": data["tuned"]["train"]["objective"],
            "evaluations": data["evaluations"]}


def test_a_tune_killed_with_sigkill_continues_and_reaches_the_same_result(tmp_path):
    f = small(tmp_path, train=3, generations=6)
    env = {**os.environ, "PYTHONPATH": hold.PYTHONPATH}
    argv = ["tune", str(f), "--workers", "1", "--no-progress", "--no-compile", "--out"]
    ref = tmp_path / "ref"
    subprocess.run([sys.executable, "-m", "rabc", *argv, str(ref)], env=env, check=True,
                   capture_output=True, timeout=600)
    out = tmp_path / "killed"
    stored = 3 + 2 * 4 * 3 + 2  # the baseline, two generations and a bit (with their checks)
    proc = subprocess.Popen(hold.command(stored, [*argv, str(out)]), env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                            start_new_session=True)
    try:
        hold.wait_until_held(proc, stored)
        os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=30)
    finally:
        with contextlib.suppress(ProcessLookupError):
            os.killpg(proc.pid, signal.SIGKILL)
        proc.stdout.close()
    assert not (out / "tune.json").exists()
    done = subprocess.run([sys.executable, "-m", "rabc", *argv, str(out)], env=env,
                          check=True, capture_output=True, text=True, timeout=600)
    assert _result(out) == _result(ref), done.stdout


def test_a_sampled_scenario_file_is_also_a_plain_campaign(tmp_path, capsys):
    """tune-example2 as a campaign: its [tune] table is ignored, the paper's gains run."""
    f = tmp_path / "c.toml"
    f.write_text('base = "tune-example2.toml"\nname = "tc"\n[simulation]\nt_final = 1.0\n'
                 "[campaign]\nruns = 2\n")
    assert main(["campaign", str(f), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--no-progress"]) == 0
    assert "tc: 2 ok, 0 failed, 0 errors of 2 runs" in capsys.readouterr().out
    td = tune_def(load("tune-example2"))
    assert len(td.parameters) == 7 and td.holdout == 200 and td.quantile == 0.9


def test_sobol_indices_find_the_one_parameter_a_metric_depends_on(tmp_path):
    """IAE depends on b_r; a declared constant no expression uses has no effect at all."""
    f = tmp_path / "s.toml"
    f.write_text('base = "example2.toml"\nname = "sens"\n[simulation]\nt_final = 5.0\n'
                 "[plant]\nconstants = { d_amp = 0.5, unused = 1.0 }\n"
                 "[campaign]\nruns = 1\nseed = 3\n[campaign.parameters]\n"
                 '"plant.deadzone.br" = { dist = "uniform", low = 3.0, high = 7.0 }\n'
                 '"plant.constants.unused" = { dist = "normal", mean = 1.0, std = 0.3 }\n')
    res = run_sensitivity(load(f), tmp_path / "o", metrics=("iae", "max_abs_error"),
                          samples=64, backend=Backend(workers=1), progress=False)
    assert res.runs == 64 * 4
    for m in ("iae", "max_abs_error"):
        s = res.indices[m]
        assert res.ranking[m][0] == "plant.deadzone.br"
        assert s["plant.deadzone.br"]["ST"] == pytest.approx(1.0, abs=0.1)
        assert abs(s["plant.constants.unused"]["ST"]) < 0.02
        assert abs(s["plant.constants.unused"]["S1"]) < 0.02
    assert main(["sensitivity", str(f), "--out", str(tmp_path / "o"), "--samples", "64",
                 "--metrics", "iae", "--workers", "1", "--no-progress"]) == 0  # resumed
    md = (tmp_path / "o" / "sensitivity.md").read_text()
    assert re.search(r"\| 1 \| `plant\.deadzone\.br` \| [01]\.\d+ ± ", md)


def test_sensitivity_refuses_what_sobol_indices_cannot_take(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text('base = "example2.toml"\nname = "sens"\n[simulation]\nt_final = 1.0\n'
                 "[campaign]\nruns = 1\nseed = 3\n[campaign.parameters]\n"
                 '"plant.deadzone.br" = { dist = "choice", values = [4.0, 5.0] }\n')
    assert main(["sensitivity", str(f), "--out", str(tmp_path / "o")]) == 2
    assert "a choice parameter takes discrete values" in capsys.readouterr().err
    assert main(["sensitivity", str(f), "--samples", "100"]) == 2
    assert "samples must be a power of 2" in capsys.readouterr().err


#: A limit on the command's largest rate of change that the file's gains meet (max_rate 40)
#: and high gains, which the objective (IAE) favours, do not (up to 89).
ACCEPTANCE = """[[tune.constraints]]
check = "acceptance"
min_share = 1.0
[acceptance]
max_rate = { max = 45.0 }
"""


def test_a_tune_keeps_only_candidates_whose_training_draws_pass_acceptance(tmp_path, capsys):
    f = small(tmp_path)
    f.write_text(f.read_text() + ACCEPTANCE)
    out = tmp_path / "o"
    code = main(["tune", str(f), "--out", str(out), "--workers", "1", "--no-progress"])
    cap = capsys.readouterr()
    assert code in (0, 1), cap.err
    store = sqlite3.connect(out / "tune.sqlite")
    n_acc = store.execute("SELECT count(*) FROM runs WHERE acceptance IS NOT NULL").fetchone()
    store.close()
    assert n_acc[0] > 0
    from rabc.tuning import run_tune

    res = run_tune(load(f), out, backend=Backend(workers=1), progress=False)  # from the store
    assert res.ran == 0
    cands = [c for gen in res.history for c in gen]
    for c in cands:  # the constraint against the runs' own max_rate (the metrics row)
        passing = [m is not None and m.column("max_rate") <= 45.0 for m in c.metrics]
        share = c.constraints[3]
        if c.metrics:
            assert share.value == pytest.approx(sum(passing) / len(passing))
        assert share.ok == (bool(passing) and all(passing))
        if c.feasible:
            assert all(passing)
    assert any(not c.constraints[3].ok for c in cands)  # the check refused some candidates
    assert res.best is not None and res.best.feasible
    md = (out / "tune.md").read_text()
    held = md.split("## Held-out draws")[1].split("## Training draws")[0]
    row = next(ln for ln in held.splitlines()
               if ln.startswith("| share of the draws that pass [acceptance] ≥ 1 |"))
    b, t = res.holdout["baseline"].constraints[3], res.holdout["tuned"].constraints[3]
    assert row.split(" | ")[1:3] == [f"{b.value:.4g}", f"{t.value:.4g}"]
    # without an [acceptance] table the check is refused at its key
    bare = f.read_text().split("[acceptance]")[0]
    f.write_text(bare)
    assert main(["tune", str(f), "--out", str(tmp_path / "o2")]) == 2
    err = capsys.readouterr().err
    assert re.search(r"tune\.constraints\[3\]\.check: needs the criteria of an \[acceptance\]",
                     err), err
    assert not (tmp_path / "o2").exists()


def test_sobol_indices_of_pass_or_fail_find_the_parameter_that_decides_it(tmp_path, capsys):
    f = tmp_path / "s.toml"
    text = ('base = "example2.toml"\nname = "sens"\n[simulation]\nt_final = 5.0\n'
            "[plant]\nconstants = { d_amp = 0.5, unused = 1.0 }\n"
            "[campaign]\nruns = 1\nseed = 3\n[campaign.parameters]\n"
            '"plant.deadzone.br" = { dist = "uniform", low = 3.0, high = 7.0 }\n'
            '"plant.constants.unused" = { dist = "uniform", low = 0.0, high = 2.0 }\n')
    f.write_text(text + "[acceptance]\nmax_abs_error = { max = 9e-4, window = [3, 5] }\n")
    res = run_sensitivity(load(f), tmp_path / "o", metrics=("acceptance",), samples=16,
                          backend=Backend(workers=1), progress=False)
    store = sqlite3.connect(tmp_path / "o" / "sensitivity.sqlite")
    passed = [json.loads(a)["criteria"][0]["passed"] for (a,) in store.execute(
        "SELECT acceptance FROM runs ORDER BY idx")]
    store.close()
    assert 0 < sum(passed) < len(passed) == 16 * 4  # b_r decides: some pass, some fail
    s = res.indices["acceptance"]
    assert res.ranking["acceptance"][0] == "plant.deadzone.br"
    assert s["plant.deadzone.br"]["ST"] > 0.6 and abs(s["plant.constants.unused"]["ST"]) < 0.05
    f.write_text(text)  # no [acceptance]: the output is refused, and says why
    assert main(["sensitivity", str(f), "--out", str(tmp_path / "o2"), "--samples", "16",
                 "--metrics", "acceptance"]) == 2
    assert "the output 'acceptance' needs an [acceptance] table" in capsys.readouterr().err


def test_the_ekf_tune_of_example2_validates_on_the_same_draws_and_noise():
    """tune-example2-ekf: the base file's tuned fields, training and held-out draws and noise
    seeds (so that both tunes compare on the same plants), the law reading an EKF, and an
    absolute limit on the chatter."""
    sc, base = load("tune-example2-ekf"), load("tune-example2")
    td, tb = tune_def(sc), tune_def(base)
    assert sc.estimator.type == "ekf" and base.estimator.type == "none"
    assert td.parameters == tb.parameters and td.objective == tb.objective
    for which, n in (("train", 24), ("holdout", 200)):
        assert td.plant_draws(which) == tb.plant_draws(which) and len(td.plant_draws(which)) == n
        assert [td.noise_seed(which, j) for j in range(n)] == \
            [tb.noise_seed(which, j) for j in range(n)]
    tv = [c for c in td.constraints if c.metric == "tv_v"]
    assert len(tv) == 1 and tv[0].max == pytest.approx(0.2 * 6.43e5) and tv[0].max_ratio is None
    assert {c.check for c in td.constraints} == {None, "gain_condition", "no_failed_runs",
                                                 "certificate"}


def _without(text: str, start: str) -> str:
    """``text`` up to the line that starts with ``start``."""
    return text[:text.index(start)]


def test_a_tune_without_constraints_minimises_the_objective_alone(tmp_path, capsys):
    f = small(tmp_path, train=2, generations=2)
    f.write_text(_without(f.read_text(), "[[tune.constraints]]"))
    out = tmp_path / "o"
    assert main(["tune", str(f), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    data = json.loads((out / "tune.json").read_text())
    assert data["tuned"]["train"]["objective"] <= data["baseline"]["train"]["objective"]
    assert "internal error" not in capsys.readouterr().err


def test_a_tune_of_one_field_searches_that_field_alone(tmp_path, capsys):
    f = small(tmp_path, train=2, generations=3)
    f.write_text(f.read_text().replace(
        '"controller.k[1]" = { low = 5.0, high = 80.0, scale = "log" }\n', ""))
    out = tmp_path / "o"
    assert main(["tune", str(f), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    data = json.loads((out / "tune.json").read_text())
    assert set(data["tuned"]["values"]) == {"controller.k[0]"}
    assert 50.0 <= data["tuned"]["values"]["controller.k[0]"] <= 800.0
    assert "internal error" not in capsys.readouterr().err
    # the candidates differ in the one field: the search moves along it
    result = run_tune(load(f), tmp_path / "again", backend=Backend(workers=1), progress=False)
    tried = {c.values["controller.k[0]"] for gen in result.history for c in gen}
    assert len(tried) == 3 * 4
    assert all(50.0 <= k <= 800.0 for k in tried)
