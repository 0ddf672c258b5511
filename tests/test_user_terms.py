"""What users read and type: constants in regressors, the plant's state names in outputs and
messages, output folders, a controller type in any spelling, CasADi's silence on a diverging
sampled run, and the native integrator's notice."""

from __future__ import annotations

import csv
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from edits import edit

import rabc
from rabc.cli import main
from rabc.design import CONTROLLER_TYPES, controller_spec, controller_type
from rabc.scenarios import ScenarioError, ScenarioRunner, load, loads, packaged
from rabc.simulation import native
from rabc.study import example1, example2

ROOT = Path(__file__).resolve().parents[1]


def short(name: str = "example2", t_final: float = 2.0) -> str:
    return edit(packaged(name).read_text(), "t_final = 80.0", f"t_final = {t_final}")


def heading(text: str) -> str:
    """Example 2 with its states named ``psi, r`` (a heading and a yaw rate)."""
    text = edit(text, 'states = ["x1", "x2"]', 'states = ["psi", "r"]')
    return edit(text, 'phi = ["0", "-x2"]', 'phi = ["0", "-r"]')


# -- constants in phi ------------------------------------------------------------------------
def with_T(text: str, T: float = 1.0) -> str:
    text = edit(text, 'phi = ["0", "-x2"]', 'phi = ["0", "-x2 / T"]')
    return edit(text, "constants = { d_amp = 0.5 }", f"constants = {{ d_amp = 0.5, T = {T} }}")


def test_phi_may_use_the_constants():
    """``-x2 / T`` with ``T = 1`` is Example 2's ``-x2``: the same run, bit for bit."""
    base = short(t_final=3.0)
    got = loads(with_T(base), "T.toml").simulate().result
    ref = loads(base, "ref.toml").simulate().result
    assert got.success and ref.success
    np.testing.assert_array_equal(got.states, ref.states)


def test_a_drawn_constant_of_phi_changes_the_plant_only():
    """The controller keeps ``T`` as written (its nominal model); the plant runs with the
    drawn ``T = 2``: ``θ (-x2 / 2)`` is the plant of a file with ``θ = 1.5`` and ``phi = -x2``,
    whose controller is the same."""
    base = short(t_final=3.0)
    drawn = ScenarioRunner(loads(with_T(base), "T.toml")).run({"plant.constants.T": 2.0}).result
    ref = loads(edit(base, "true = 3.0", "true = 1.5"), "ref.toml").simulate().result
    assert drawn.success and ref.success
    np.testing.assert_allclose(drawn.states, ref.states, rtol=0, atol=1e-12)
    nominal = loads(with_T(base), "T.toml").simulate().result
    assert np.max(np.abs(nominal.signals["x2"] - drawn.signals["x2"])) > 1e-6  # it did change


def test_an_unknown_name_in_phi_is_still_refused():
    with pytest.raises(ScenarioError, match=r"plant\.theta\.sigma\.phi\[1\].*unknown name 'T'"):
        loads(edit(short(), 'phi = ["0", "-x2"]', 'phi = ["0", "-x2 / T"]'), "bad.toml")


# -- the plant's state names -----------------------------------------------------------------
def _header(folder: Path) -> list[str]:
    with open(folder / "signals.csv", newline="") as fh:
        return next(csv.reader(fh))


def test_signals_csv_uses_the_plant_state_names(tmp_path):
    f = tmp_path / "heading.toml"
    f.write_text(heading(short()))
    assert main(["simulate", str(f), "--out", str(tmp_path / "c")]) == 0
    head = _header(tmp_path / "c")
    assert head[:3] == ["time", "psi", "r"] and "x1" not in head and "x2" not in head
    assert main(["simulate", str(f), "--out", str(tmp_path / "s"), "--sample-time", "0.01"]) == 0
    head = _header(tmp_path / "s")
    assert {"psi", "r", "psi_meas", "r_meas", "z1_meas", "v_cmd"} <= set(head)
    assert not {"x1", "x2", "x1_meas", "x2_meas"} & set(head)
    # the numbers are the unnamed file's
    assert main(["simulate", "example2", "--t-final", "2", "--out", str(tmp_path / "p")]) == 0
    named = np.loadtxt(tmp_path / "c" / "signals.csv", delimiter=",", skiprows=1)
    plain = np.loadtxt(tmp_path / "p" / "signals.csv", delimiter=",", skiprows=1)
    np.testing.assert_array_equal(named, plain)
    assert _header(tmp_path / "p")[:3] == ["time", "x1", "x2"]


def test_a_state_named_like_another_signal_keeps_its_position(tmp_path):
    text = edit(short(), 'states = ["x1", "x2"]', 'states = ["p", "u"]')
    text = edit(text, 'phi = ["0", "-x2"]', 'phi = ["0", "-u"]')
    f = tmp_path / "clash.toml"
    f.write_text(text)
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 0
    head = _header(tmp_path / "o")
    assert head[:3] == ["time", "p", "x2"] and head.count("u") == 1


def test_a_failure_names_the_plant_state():
    text = heading(short())
    sc = loads(edit(text, "[simulation]", "[simulation]\nstate_bound = { r = 1e-3 }"), "h.toml")
    res = sc.simulate().result
    assert not res.success
    assert res.message.startswith("state r left the bound ±0.001"), res.message


# -- output folders --------------------------------------------------------------------------
@pytest.mark.parametrize("name, folder", [
    ("ship", "ship-sampled-Ts0.1"),
    ("ship-sampled", "ship-sampled-Ts0.1"),
    ("ship_Sampled", "ship_Sampled-Ts0.1"),
    ("ship-Ts0.1", "ship-Ts0.1-sampled"),
])
def test_a_sampled_run_folder_repeats_no_word(tmp_path, capsys, monkeypatch, name, folder):
    monkeypatch.chdir(tmp_path)
    f = tmp_path / "f.toml"
    text = edit(short(t_final=1.0), 'name = "example2"', f'name = "{name}"')
    f.write_text(edit(text, "[simulation]", "[simulation]\nsample_time = 0.1"))
    assert main(["check", str(f)]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert any(ln.endswith(f"writes to {Path('rabc-out') / folder}") for ln in lines), lines


# -- one controller type, any spelling -------------------------------------------------------
@pytest.mark.parametrize("spelling", ["cf-rabc", "cf_rabc", "CF-RABC", "CF_RABC", "CFRABC",
                                      "Cf Rabc"])
def test_every_spelling_of_a_type_is_one_type(spelling):
    assert controller_type(spelling) == "cf-rabc"


@pytest.mark.parametrize("spelling", ["rac", "RAC", "Rac"])
def test_the_registry_builds_any_spelling(spelling):
    spec = controller_spec(spelling, alpha=6.0)
    assert type(spec) is CONTROLLER_TYPES["rac"] and spec.name == "rac"


def test_unknown_types_are_still_refused():
    assert controller_type("cfr-abc1") is None
    with pytest.raises(rabc.ParameterError, match="unknown controller type 'rabc2'"):
        controller_spec("rabc2")
    with pytest.raises(ScenarioError, match=r"controller\.type: must be one of .*'rabc2'"):
        loads(edit(short(), 'type = "rabc"', 'type = "rabc2"'), "bad.toml")


def test_a_scenario_type_in_capitals_and_one_label_shown(tmp_path, capsys):
    f = tmp_path / "caps.toml"
    f.write_text(edit(short(), 'type = "rabc"', 'type = "RABC"'))
    assert load(f).controller_type == "rabc"
    assert main(["check", str(f)]) == 0
    assert "controller: RABC; gain condition (53)" in capsys.readouterr().out
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 0
    assert "example2 RABC: max|e|" in capsys.readouterr().out


def test_cf_rabc_is_shown_as_cf_rabc_everywhere(tmp_path, capsys):
    doc = (ROOT / "docs" / "cf-rabc.md").read_text()
    toml = doc.split("```toml", 1)[1].split("```", 1)[0].split("\n", 1)[1]
    f = tmp_path / "cf.toml"
    f.write_text(toml.replace('type = "cf-rabc"', 'type = "cf_rabc"'))
    sc = load(f)
    assert sc.controller_type == "cf-rabc"
    assert main(["check", str(f)]) == 0
    [line] = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("controller:")]
    assert line.startswith("controller: CF-RABC;"), line
    assert rabc.Result(np.zeros(1), {}, controller="cf_rabc").controller_label == "CF-RABC"


def test_the_paper_examples_take_any_spelling():
    assert example1.loop("RABC").law.name == example1.loop("rabc").law.name
    assert example2.loop("Rabc1").law.name == "rabc1"


# -- a diverging sampled run: one message, no CasADi dump ------------------------------------
def blow_up() -> str:
    """Example 1 with its state named ``psi``, ``φ = psi³`` and ``x0 = 1e6``: the plant's
    right-hand side overflows in the first sample period."""
    t = edit(short("example1"), 'states = ["x1"]', 'states = ["psi"]')
    t = edit(t, 'phi = ["(1 - exp(-x1)) / (1 + exp(-x1))"]', 'phi = ["psi^3"]')
    return edit(t, "x0 = [0.0]", "x0 = [1e6]")


def test_a_diverging_sampled_run_says_what_diverged_and_prints_nothing(capsys):
    loop = loads(blow_up(), "blow.toml").loop()
    capsys.readouterr()
    res = rabc.simulate_sampled(loop, 1.0, Ts=0.01, plant_integrator="cvodes")
    err = capsys.readouterr().err
    assert err == "", err[:500]
    assert res.status == rabc.Status.INTEGRATOR_FAILURE
    assert res.message.startswith("plant integrator failed in the sample period from t = 0 s "
                                  "to 0.01 s (CV_"), res.message
    assert "the largest state at t = 0 s was psi = 1e+06" in res.message
    assert "try a smaller Ts, lower gains k or adaptation rates" in res.message


@pytest.mark.parametrize("Ts, t_fail", [(0.08, 1.76), (0.1, 1.9)])
def test_a_sampled_run_that_diverges_later_names_its_period(capsys, Ts, t_fail):
    """Example 1 with an unmodelled ``x^5`` escapes in finite time at these Ts; the period
    named is the first that fails: a run to its start succeeds, and the failed run keeps every
    sample up to it (at Ts = 0.1 s the runs are integrated two periods at a time, and the
    failing pair's first period is kept)."""
    text = edit(short("example1"), 'disturbance = ["d_amp * sin(t)"]', 'disturbance = ["x1^5"]')
    loop = loads(text, "escape.toml").loop()
    capsys.readouterr()
    res = rabc.simulate_sampled(loop, 2.0, Ts=Ts, plant_integrator="cvodes")
    assert capsys.readouterr().err == ""
    assert res.status == rabc.Status.INTEGRATOR_FAILURE
    assert res.message.startswith(f"plant integrator failed in the sample period from "
                                  f"t = {t_fail:g} s to {t_fail + Ts:g} s"), res.message
    before = rabc.simulate_sampled(loop, t_fail, Ts=Ts, plant_integrator="cvodes", truncate=True)
    assert before.success and before.time[-1] == pytest.approx(t_fail)
    assert res.time[-1] == pytest.approx(t_fail)
    np.testing.assert_array_equal(res.signals["x1"], before.signals["x1"])


def test_the_cli_on_a_diverging_sampled_run_writes_a_few_lines(tmp_path):
    f = tmp_path / "blow.toml"
    f.write_text(blow_up())
    p = subprocess.run([sys.executable, "-m", "rabc", "simulate", str(f), "--sample-time",
                        "0.01", "--out", str(tmp_path / "o")], capture_output=True, text=True,
                       timeout=600)
    assert p.returncode == 1, p.stderr[-2000:]
    assert len(p.stderr) < 1000, p.stderr[:2000]
    assert "Input 0" not in p.stderr and "CasADi -" not in p.stderr
    assert "the largest state at t = 0 s was psi = 1e+06" in p.stdout


# -- the native integrator's notice ----------------------------------------------------------
def test_the_notice_is_given_once_per_process_at_the_users_line(tmp_path, monkeypatch):
    monkeypatch.setenv("RABC_SUNDIALS_DIR", str(tmp_path))
    monkeypatch.setenv("RABC_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(native, "_NOTICED", set())
    loop = example1.loop("rabc")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        loop.simulate(0.5)
        loop.simulate(0.5)
    notes = [w for w in caught if issubclass(w.category, rabc.NativeIntegratorWarning)]
    assert len(notes) == 1, [str(w.message) for w in notes]
    assert notes[0].filename == __file__  # this test's own line, not rabc's source
    assert str(notes[0].message).startswith("SUNDIALS CVODES was not found: continuous runs "
                                            "use CasADi's CVODES instead")


def test_the_cli_prints_the_notice_as_one_line(tmp_path):
    env = {**__import__("os").environ, "RABC_SUNDIALS_DIR": str(tmp_path),
           "RABC_CACHE_DIR": str(tmp_path / "cache")}
    p = subprocess.run([sys.executable, "-m", "rabc", "simulate", "example1", "--t-final", "1",
                        "--out", str(tmp_path / "o")], capture_output=True, text=True, env=env,
                       timeout=600)
    assert p.returncode == 0, p.stderr
    lines = [ln for ln in p.stderr.splitlines() if "SUNDIALS" in ln]
    assert lines == [ln for ln in p.stderr.splitlines() if ln.strip()], p.stderr
    assert len(lines) == 1 and lines[0].startswith("rabc simulate: warning: SUNDIALS CVODES "
                                                   "was not found: "), p.stderr
    assert "NativeIntegratorWarning" not in p.stderr and ".py:" not in p.stderr


def test_quiet_holds_only_its_own_threads_output_and_restores_stderr(capsys):
    import threading

    from rabc.simulation.failures import quiet

    real = sys.stderr
    with quiet():
        sys.stderr.write("kept\n")  # a block that ends normally passes it on
    with pytest.raises(RuntimeError), quiet():
        sys.stderr.write("dropped\n")
        raise RuntimeError
    go, inside = threading.Event(), threading.Event()

    def other():  # writes while the main thread is inside a block
        inside.wait()
        sys.stderr.write("other thread\n")
        go.set()

    t = threading.Thread(target=other)
    t.start()
    with pytest.raises(RuntimeError), quiet():
        inside.set()
        go.wait()
        raise RuntimeError
    t.join()
    assert sys.stderr is real
    assert capsys.readouterr().err == "kept\nother thread\n"
