"""What the command line says and how it exits: the verdict of a run, by check; exit statuses
(0 all held, 1 a run failed or a check did not hold, 2 bad input, 130 interrupted); refusals
that leave nothing behind; a campaign's summary and interruption."""

from __future__ import annotations

import csv
import re
from pathlib import Path

import pytest
from edits import edit

from rabc.campaign import worker
from rabc.cli import build_parser, main
from rabc.scenarios import packaged


def short(name: str = "example2", t_final: float = 2.0, extra_sim: str = "") -> str:
    text = packaged(name).read_text()
    return edit(text, "t_final = 80.0", f"t_final = {t_final}{extra_sim}")


def metrics_row(out: Path) -> dict:
    with open(out / "metrics.csv", newline="") as fh:
        return next(csv.DictReader(fh))


def test_a_run_whose_checks_hold_says_so_by_name_and_exits_0(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(short())
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert re.search(r"integration ok \(\d+ steps\)", line), line
    assert re.search(r"gain condition \(53\) holds \(λ_min\(Λ\) = [0-9.]+\)", line), line
    assert re.search(r"certificate \(Theorem 1\) holds \(worst margin of \(57\) [0-9.e+-]+ at "
                     r"t = [0-9.]+ s; growth used of \(58\) [0-9.e+-]+\)", line), line


def test_a_failed_check_is_named_with_its_numbers_and_exits_1_with_outputs(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(edit(short(), "k = [200.0, 20.0]", "k = [0.1, 0.1]"))
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 1
    cap = capsys.readouterr()
    line = cap.out.splitlines()[0]
    assert "integration ok" in line
    assert re.search(r"gain condition \(53\) FAILS \(λ_min\(Λ\) = -[0-9.]+ <= 0.*raise k\[0\] "
                     r"\(k1\) above [0-9.]+, e.g. k1 = [0-9.]+; .*c\[0\] \(c1\)", line), line
    assert re.search(r"certificate \(Theorem 1\) FAILS \(.*assumptions violated: .*the gain "
                     r"condition \(53\)", line), line
    assert "exit status 1; every output was written" in cap.err
    assert metrics_row(out)["certificate_ok"] == "False"
    assert {p.name for p in out.iterdir()} >= {"metrics.csv", "signals.csv", "control.png"}


def test_a_run_that_stops_early_exits_1(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(short(extra_sim="\nstate_bound = 1e-6"))
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 1
    line = capsys.readouterr().out.splitlines()[0]
    assert re.search(r"integration STOPPED EARLY \(state x\d left the bound", line), line
    assert "certificate (Theorem 1) not checked (the run did not finish)" in line


def test_a_controller_without_a_certificate_says_it_does_not_apply(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(edit(short(), 'type = "rabc"', 'type = "rabc1"'))
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 0
    line = capsys.readouterr().out.splitlines()[0]
    assert "certificate (Theorem 1) does not apply (" in line, line


def test_a_sampled_run_counts_samples_has_its_own_folder_and_no_certificate(
        tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "s.toml"
    f.write_text(short())
    assert main(["simulate", str(f)]) == 0
    assert main(["simulate", str(f), "--sample-time", "1e-3"]) == 0
    out = capsys.readouterr().out
    line = [ln for ln in out.splitlines() if ln.startswith("example2 RABC")][-1]
    assert "integration ok (2000 samples of Ts = 0.001 s)" in line, line
    assert ("certificate (Theorem 1) does not apply (Theorem 1 is about the continuous-time "
            "loop; this is a sampled-data run)") in line
    cont = tmp_path / "rabc-out" / "example2"
    samp = tmp_path / "rabc-out" / "example2-sampled-Ts0.001"
    assert (cont / "metrics.csv").is_file() and (samp / "sampled_vs_continuous.png").is_file()
    assert not (cont / "sampled_vs_continuous.png").exists()
    rc, rs = metrics_row(cont), metrics_row(samp)
    assert int(rc["nsteps"]) > 0 and "samples" not in rc
    assert rs["samples"] == "2000" and rs["nsteps"] == ""


@pytest.mark.parametrize("argv, message", [
    (["--noise", "1e-3"], "--noise need(s) --sample-time"),
    (["--sample-time", "-1e-3"], "--sample-time must be > 0"),
    (["--sample-time", "1e-3", "--quantisation", "0"], "--quantisation"),
])
def test_refused_options_leave_no_folder(tmp_path, capsys, argv, message):
    f = tmp_path / "s.toml"
    f.write_text(short())
    out = tmp_path / "deep" / "o"
    assert main(["simulate", str(f), "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and len(err.splitlines()) == 1, err
    assert not (tmp_path / "deep").exists()


def test_a_refused_scenario_leaves_no_folder(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "s.toml"
    f.write_text(edit(short(), "k = [200.0, 20.0]", "k = [200.0, -20.0]"))
    assert main(["simulate", str(f)]) == 2
    assert "controller.k" in capsys.readouterr().err
    assert not (tmp_path / "rabc-out").exists()


def _campaign(tmp_path: Path, runs: int = 4, extra_sim: str = "") -> Path:
    f = tmp_path / "c.toml"
    f.write_text(f'base = "example2.toml"\nname = "small"\n[simulation]\nt_final = 1.0'
                 f'{extra_sim}\n[campaign]\nruns = {runs}\nseed = 3\n[campaign.parameters]\n'
                 '"plant.deadzone.br" = { dist = "uniform", low = 4.0, high = 6.0 }\n')
    return f


def test_a_campaign_in_which_no_run_succeeded_exits_1(tmp_path, capsys):
    f = _campaign(tmp_path, extra_sim="\nstate_bound = 1e-6")
    code = main(["campaign", str(f), "--out", str(tmp_path / "o"), "--workers", "1",
                 "--no-progress", "--no-compile"])
    cap = capsys.readouterr()
    assert code == 1
    assert "small: 0 ok, 4 failed, 0 errors (state_bound 4) of 4 runs" in cap.out, cap.out
    assert "no run of 4 reached t_final" in cap.err


def test_an_interrupted_campaign_says_what_is_saved_and_how_to_resume(tmp_path, capsys,
                                                                     monkeypatch):
    f = _campaign(tmp_path, runs=5)
    real, calls = worker.run_one, []

    def interrupt_at_third(r, idx, values):
        calls.append(idx)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(r, idx, values)

    monkeypatch.setattr("rabc.campaign.runner.run_one", interrupt_at_third)
    out = tmp_path / "o"
    argv = ["campaign", str(f), "--out", str(out), "--workers", "1", "--no-progress",
            "--no-compile"]
    assert main(argv) == 130
    err = capsys.readouterr().err
    assert (f"rabc campaign: interrupted; 2 of 5 runs are saved in {out / 'campaign.sqlite'}; "
            "run the same command again to resume") in err, err
    monkeypatch.setattr("rabc.campaign.runner.run_one", real)
    assert main(argv) == 0
    assert "5 ok, 0 failed, 0 errors of 5 runs (3 simulated now" in capsys.readouterr().out


def test_version(capsys):
    import rabc

    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"rabc {rabc.__version__}"
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", rabc.__version__)


def test_the_simulate_figures_name_estimates_and_the_sampled_settings(tmp_path, capsys):
    from matplotlib.image import imread

    f = tmp_path / "s.toml"
    f.write_text(short())
    out = tmp_path / "o"
    argv = ["simulate", str(f), "--out", str(out), "--sample-time", "1e-3", "--noise", "1e-5",
            "--saturation", "20", "--delay"]
    assert main(argv) == 0
    assert imread(out / "sampled_vs_continuous.png").shape[0] > 500
    from rabc import plots, simulate_sampled
    from rabc.scenarios import loads

    sc = loads(short(), "s.toml")
    loop = sc.loop()
    s = simulate_sampled(loop, 2.0, Ts=1e-3, noise=1e-5, saturation=20.0, delay=True)
    fig = plots.fig_sampled_vs_continuous(s, sc.simulate(loop).result)
    assert ("Ts = 0.001 s, euler, noise σ = 1e-05, |v| ≤ 20, one-sample delay"
            in fig.axes[0].get_title())
    est = plots.fig_estimates(s, aliases={"theta_hat[0]": r"$\hat\sigma$"})
    assert est.axes[0].get_ylabel() == r"$\hat\theta_1$ = $\hat\sigma$"


# -- sampled-data scenarios ---------------------------------------------------------------------
SAMPLED = ("\nsample_time = 1e-3\nnoise = 1e-4\nsaturation = 20.0\nplant_integrator = \"rk4\""
           "\nnoise_seed = 5")


def test_a_sampled_data_scenario_runs_sampled_everywhere(tmp_path, capsys):
    from rabc.scenarios import loads

    sc = loads(short(extra_sim=SAMPLED), "s.toml")
    assert (sc.sampled.Ts, sc.sampled.noise, sc.sampled.saturation, sc.sampled.seed) == (
        1e-3, 1e-4, 20.0, 5)
    run = sc.simulate()
    res = run.result
    assert res.stats.samples == 2000 and run.certificate is None
    assert res.options.describe() == "Ts = 0.001 s, euler, noise σ = 0.0001, |v| ≤ 20"
    assert sc.simulate(continuous=True).result.stats.samples == 0
    f = tmp_path / "s.toml"
    f.write_text(short(extra_sim=SAMPLED))
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 0
    line = capsys.readouterr().out.splitlines()[1]
    assert "integration ok (2000 samples of Ts = 0.001 s, 8000 plant steps)" in line, line
    assert "certificate (Theorem 1) does not apply" in line


def test_a_sampled_campaign_repeats_and_gives_each_run_its_own_noise(tmp_path, capsys):
    from rabc.campaign import worker

    f = _campaign(tmp_path, runs=3, extra_sim=edit(SAMPLED, "noise_seed = 5", ""))
    argv = ["campaign", str(f), "--workers", "1", "--no-progress", "--no-compile", "--out"]
    assert main(argv + [str(tmp_path / "a")]) == 0
    assert main(argv + [str(tmp_path / "b")]) == 0
    capsys.readouterr()
    import sqlite3

    def metrics(folder):
        con = sqlite3.connect(folder / "campaign.sqlite")
        rows = con.execute("SELECT metrics FROM runs ORDER BY idx").fetchall()
        con.close()
        return rows

    a, b = metrics(tmp_path / "a"), metrics(tmp_path / "b")
    assert a == b  # the same file gives the same runs
    from rabc.scenarios import load

    sc = load(f)
    seeds = [worker.noise_seed(sc, i) for i in range(3)]
    assert len(set(seeds)) == 3  # each run its own noise
    assert '"samples": 1000' in a[0][0]


@pytest.mark.parametrize("extra, pattern", [
    ("\nnoise = 1e-4", r"simulation\.noise: needs sample_time"),
    ("\nsample_time = 3e-3", r"simulation\.sample_time: must divide t_final = 2"),
    ("\nsample_time = 1e-3\nmethod = \"rk5\"", r"simulation\.method: must be one of 'euler', "
                                                r"'rk4', got 'rk5'; did you mean 'rk4'\?"),
    ("\nsample_time = 1e-3\nnoise = -1.0", r"simulation\.noise: must be >= 0"),
    ("\nsample_time = 1e-3\ndelay = 1", r"simulation\.delay: must be true or false"),
])
def test_bad_sampled_data_settings_are_refused_with_their_key(tmp_path, capsys, extra, pattern):
    f = tmp_path / "s.toml"
    f.write_text(short(extra_sim=extra))
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err
    assert re.search(pattern, err), err
    assert not (tmp_path / "o").exists()


def test_every_command_s_help_ends_with_its_exit_statuses():
    sub = next(a for a in build_parser()._actions if a.dest == "command")
    assert len(sub.choices) >= 9
    for name, parser in sub.choices.items():
        text = parser.format_help()
        tail = text[text.index("\nexit status:\n"):]
        assert [ln[:5] for ln in tail.splitlines()[1:] if ln[:1].isdigit()] == [
            "0    ", "1    ", "2    ", "130  "], (name, tail)
        words = " ".join(tail.split())
        assert "2 bad input (a file, an option, a value): nothing was run" in words, name
        assert "an internal error of rabc (a bug)" in words, name


def test_check_validates_a_file_says_what_it_would_run_and_writes_nothing(
        tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["check", "tune-example2", "--t-final", "8"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0] == ("tune-example2: a valid scenario (tune-example2.toml ← "
                      "campaign-example2.toml ← example2.toml)")
    assert "controller: RABC; gain condition (53): holds (λ_min(Λ) = 20)" in out
    assert any(ln.startswith("rabc simulate: sampled data to t_final = 8 s: the controller "
                             "every Ts = 0.001 s (euler)") for ln in out), out
    assert any(ln.startswith("rabc campaign: 200 runs drawing plant.deadzone.br") for ln in out)
    assert any(ln.startswith("rabc tune: 7 controller fields") for ln in out), out
    f = tmp_path / "s.toml"
    f.write_text(edit(short(), "k = [200.0, 20.0]", "k = [0.1, 0.1]"))
    assert main(["check", str(f)]) == 0  # (53) is a finding of a run, not bad input
    assert "gain condition (53): does NOT hold: λ_min(Λ) = -" in capsys.readouterr().out
    f.write_text(edit(short(), "k = [200.0, 20.0]", "k = [200.0, 20.0, 3.0]"))
    assert main(["check", str(f)]) == 2
    assert re.match(r"rabc check: error: .*s\.toml:\d+:\d+: controller\.k", capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s.toml"]


def test_t_final_on_the_command_line_replaces_the_file_s(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(short(t_final=2.0))
    assert main(["simulate", str(f), "--out", str(tmp_path / "o"), "--t-final", "0.5"]) == 0
    assert float(metrics_row(tmp_path / "o")["t_final"]) == 0.5
    c = _campaign(tmp_path, runs=2)
    argv = ["campaign", str(c), "--out", str(tmp_path / "c"), "--workers", "1", "--no-progress",
            "--no-compile"]
    assert main([*argv, "--t-final", "0.5"]) == 0
    assert "t_final = 0.5 s" in (tmp_path / "c" / "summary.md").read_text()
    capsys.readouterr()
    assert main(argv) == 2  # the store holds the runs to 0.5 s: they are not mixed
    assert "changed: scenario.simulation.t_final: 0.5 -> 1.0" in capsys.readouterr().err
    # a horizon the file's sample time does not divide is refused, naming the option
    f.write_text(short(t_final=2.0, extra_sim="\nsample_time = 0.5"))
    assert main(["simulate", str(f), "--out", str(tmp_path / "r"), "--t-final", "0.75"]) == 2
    assert re.match(r"rabc simulate: error: --t-final 0\.75 does not fit the file: .*s\.toml:"
                    r"\d+:\d+: simulation\.sample_time: must divide t_final = 0\.75",
                    capsys.readouterr().err)
    assert not (tmp_path / "r").exists()
