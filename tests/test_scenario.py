"""Scenario files: the shipped examples, building, drawing values, and one-line errors."""

from __future__ import annotations

import csv
import re
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
from edits import edit

import rabc
from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    SimOptions,
    Status,
    StrictFeedbackSystem,
)
from rabc.cli import main
from rabc.scenarios import ScenarioError, ScenarioRunner, load, loads, packaged
from rabc.simulation.budget import Budget

ROOT = Path(__file__).resolve().parents[1]
SIM = {"dt": 0.01, "rtol": 1e-8, "atol": 1e-10}
REF = lambda t: ca.atan(ca.sin(t)) * (1 - ca.exp(-0.01 * t**3))  # noqa: E731


# -- the paper's examples, defined in Python here, independently of the shipped files ------
def example1_python() -> ClosedLoop:
    sys1 = StrictFeedbackSystem(
        n=1, phi=lambda x, t: [[(1 - ca.exp(-x[0])) / (1 + ca.exp(-x[0]))]],
        theta_min=[0.0], theta_max=[5.0], deadzone=DeadZoneModel.symmetric(1.0))
    plant = Plant(sys1, theta=[1.0], deadzone=DeadZone(1.0, 1.0, 1.0, -1.0), x0=[0.0],
                  disturbance=lambda x, t, c: [c["d_amp"] * ca.sin(t)],
                  constants={"d_amp": 0.6})
    spec = RABC(k=100.0, c=1.0, k_s=1.0, eps=0.01, delta=Delta(5000.0, 1.0, 1.0),
                Theta_min=0.0, Theta_max=30.0, theta_hat0=0.5, Theta_hat0=0.5, eta_hat0=0.0,
                Gamma=500.0, gamma=500.0, M=100.0)
    return ClosedLoop(plant, spec.synthesize(sys1), Reference(REF))


def example2_python() -> ClosedLoop:
    sys2 = StrictFeedbackSystem(
        n=2, phi=lambda x, t: [[0.0 * x[0]], [-x[1]]], theta_min=[0.0], theta_max=[10.0],
        deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    plant = Plant(sys2, theta=[3.0], deadzone=DeadZone(1.0, 1.0, 5.0, -3.0), x0=[0.0, 0.0],
                  disturbance=lambda x, t, c: [0.0 * t, c["d_amp"] * ca.sin(t)],
                  constants={"d_amp": 0.5})
    spec = RABC(k=[200.0, 20.0], c=[1.0, 1.0], k_s=[1.0, 1.0], eps=0.1,
                delta=Delta(5000.0, 1.0, 1.0), Theta_min=0.0, Theta_max=60.0, theta_hat0=0.0,
                Theta_hat0=0.0, eta_hat0=0.0, Gamma=80.0, gamma=[15.0, 7.0], M=50.0)
    return ClosedLoop(plant, spec.synthesize(sys2), Reference(REF))


@pytest.mark.parametrize("name, python, window, expected", [
    ("example1", example1_python, (70, 80), 8.03e-05),
    ("example2", example2_python, (50, 80), 4.69e-05),
])
def test_shipped_examples_match_the_python_definitions(name, python, window, expected):
    sc = load(name)
    assert sc.options == SimOptions(**SIM) and sc.t_final == 80.0
    new = sc.simulate().result
    old = python().simulate(80.0, **SIM)
    assert new.success and old.success
    m_new, m_old = new.metrics().columns(), old.metrics().columns()
    # the same columns, in order; θ's excitation is named by the file's name for θ ("a")
    names = dict(zip(sc.loop().plant.system.theta_names,
                     python().plant.system.theta_names, strict=True))
    rename = {f"excitation[{a}]": f"excitation[{b}]" for a, b in names.items()}
    assert [rename.get(k, k) for k, _ in m_new] == [k for k, _ in m_old]
    for (k, v), (_, w) in zip(m_old, m_new, strict=True):
        if isinstance(v, float):
            # the same expression graph: equal far below the integrator tolerance
            assert w == pytest.approx(v, rel=1e-9, abs=1e-15), k
    assert new.max_abs_error(*window) == pytest.approx(expected, rel=5e-3)


def test_paper_modules_load_the_shipped_files():
    from rabc.study import example1, example2

    assert example1.scenario().name == "example1" and example2.scenario().name == "example2"
    assert example1.system().theta_names == ("a",)
    assert example2.system().theta_names == ("sigma",)
    assert example2.plant().constants == {"d_amp": 0.5}
    assert example2.rabc().gamma == [15.0, 7.0]
    assert not example1.abc().robust and not example2.rabc1().compensate_deadzone
    assert set(example1.controllers()) >= {"rabc", "abc"}
    assert example1.T_FINAL == example2.T_FINAL == 80.0
    with pytest.raises(ValueError, match="no controller"):
        example2.loop("nope")


# -- running a scenario file -----------------------------------------------------------------
def short(name: str = "example2", t_final: float = 2.0) -> str:
    text = packaged(name).read_text()
    return edit(text, "t_final = 80.0", f"t_final = {t_final}")


def test_simulate_command_writes_outputs(tmp_path, capsys):
    f = tmp_path / "ex2.toml"
    f.write_text(short())
    out = tmp_path / "out"
    assert main(["simulate", str(f), "--out", str(out)]) == 0
    names = {p.name for p in out.iterdir()}
    assert {"metrics.csv", "signals.csv", "reference.png", "tracking_error.png",
            "control.png", "estimates.png"} <= names
    header = (out / "signals.csv").read_text().splitlines()[0].split(",")
    assert header[0] == "time" and "z1" in header and "v" in header
    with open(out / "metrics.csv", newline="") as fh:
        [row] = list(csv.DictReader(fh))
    assert (row["scenario"], row["controller"], row["success"], row["status"],
            row["t_final"]) == ("example2", "rabc", "True", "success", "2.0")
    # the file's [metrics] windows are columns; a 2 s run covers none of them: empty cells
    for col in ("max_abs_error_0_10", "max_abs_error_50_80", "max_abs_error_70_80"):
        assert row[col] == "", col
    assert float(row["max_abs_error"]) > 0 and row["certificate_ok"] == "True"
    if "signals.parquet" in names:
        pq = pytest.importorskip("pyarrow.parquet")
        t = pq.read_table(out / "signals.parquet")
        assert t.num_rows == 201 and "z1" in t.column_names
    assert "example2 RABC" in capsys.readouterr().out


def test_shipped_name_resolves(tmp_path):
    assert load("example1").order == 1
    assert load("example2.toml").order == 2
    with pytest.raises(ValueError, match="not found"):
        load(tmp_path / "missing.toml")


def test_base_file_and_override(tmp_path):
    (tmp_path / "child.toml").write_text(
        'base = "example2.toml"\nname = "child"\n[simulation]\nt_final = 1.5\n'
        '[plant.deadzone]\nbr = 4.0\n')
    sc = load(tmp_path / "child.toml")
    assert sc.name == "child" and sc.t_final == 1.5 and sc.deadzone["br"] == 4.0
    assert sc.deadzone["bl"] == -3.0  # from the base
    assert sc.fingerprint() != load("example2").fingerprint()


# -- one built loop, other values ------------------------------------------------------------
@pytest.mark.parametrize("path, value, old, new", [
    ("plant.deadzone.br", 4.2, "br = 5.0", "br = 4.2"),
    ("plant.theta.sigma.true", 2.5, "true = 3.0", "true = 2.5"),
    ("plant.constants.d_amp", 0.7, "d_amp = 0.5", "d_amp = 0.7"),
    ("plant.x0[1]", 0.2, "x0 = [0.0, 0.0]", "x0 = [0.0, 0.2]"),
    ("controller.k[1]", 30.0, "k = [200.0, 20.0]", "k = [200.0, 30.0]"),
    ("controller.delta.a3", 100.0, "a3 = 5000.0", "a3 = 100.0"),
    ("controller.theta_hat0", 1.5, "theta_hat0 = 0.0", "theta_hat0 = 1.5"),
    ("plant.theta.sigma.max", 8.0, "max = 10.0", "max = 8.0"),
])
def test_runner_equals_a_fresh_build(path, value, old, new):
    """Drawing a value on the built loop gives the run of a file that sets it."""
    base = short(t_final=3.0)
    assert base.count(old) == 1
    runner = ScenarioRunner(loads(base, "base.toml"))
    got = runner.run({path: value}).result
    fresh = loads(edit(base, old, new), "fresh.toml").simulate().result
    assert got.success and fresh.success
    np.testing.assert_allclose(got.signals["z1"], fresh.signals["z1"], rtol=0, atol=1e-13)
    assert runner.loop is runner.loop  # never rebuilt
    assert got.metrics().max_abs_error == pytest.approx(fresh.metrics().max_abs_error,
                                                        rel=1e-12)


def test_with_values_checks_the_drawn_value():
    sc = load("example2")
    with pytest.raises(ScenarioError, match=r"plant\.deadzone\.br: must be >= 0"):
        sc.with_values({"plant.deadzone.br": -1.0})
    with pytest.raises(ValueError, match=r"did you mean 'plant\.deadzone\.br'"):
        sc.with_values({"plant.deadzone.bx": 1.0})
    with pytest.raises(ValueError, match="cannot be drawn"):
        sc.with_values({"simulation.t_final": 1.0})
    with pytest.raises(ValueError, match="single number"):
        sc.with_values({"controller.eps[0]": 1.0})


# -- generic controller section --------------------------------------------------------------
def test_controller_keys_are_the_spec_fields(monkeypatch):
    from rabc.design import registry

    @dataclass(frozen=True)
    class Tuned(RABC):
        """A registered controller type with one more field."""

        boost: float = 1.0

        def synthesize(self, system):
            return super().synthesize(system)

    monkeypatch.setitem(registry.CONTROLLER_TYPES, "tuned", Tuned)
    text = edit(short(), 'type = "rabc"', 'type = "tuned"\nboost = 2.0')
    sc = loads(text, "t.toml")
    assert isinstance(sc.controller(), Tuned) and sc.controller().boost == 2.0
    with pytest.raises(ScenarioError, match="did you mean 'boost'"):
        loads(edit(text, "boost = 2.0", "bost = 2.0"), "t.toml")


def test_a_field_the_type_fixes_is_a_clean_error():
    text = edit(short(), 'type = "rabc"', 'type = "abc"\nrobust = true')
    with pytest.raises(ScenarioError, match=r"t\.toml:\d+:\d+: controller: type 'abc'"):
        loads(text, "t.toml").controller()


# -- malformed and hostile files: one line, file:line:col, the key, no traceback -------------
def _bad(tmp_path, text: str, capsys) -> str:
    f = tmp_path / "bad.toml"
    f.write_text(text)
    code = main(["simulate", str(f), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err
    return err.strip()


def _line_of(text: str, needle: str) -> int:
    return next(i for i, ln in enumerate(text.splitlines(), 1) if needle in ln)


CASES = [
    # (description, edit of the Example 2 file, expected pattern, the line's marker)
    ("missing section", lambda t: t[:t.index("[controller]")] + t[t.index("[simulation]"):],
     r"missing table \[controller\]", None),
    ("missing key", lambda t: edit(t, "order = 2\n", ""),
     r"plant: missing key 'order' in \[plant\]", "[plant]"),
    ("wrong type", lambda t: edit(t, "order = 2", 'order = "two"'),
     r"plant\.order: must be an integer, got a string 'two'", 'order = "two"'),
    ("wrong type in controller", lambda t: edit(t, "eps = 0.1", 'eps = "small"'),
     r"controller\.eps: must be a number, got a string", 'eps = "small"'),
    ("unknown key", lambda t: edit(t, "order = 2", "ordr = 2"),
     r"plant\.ordr: unknown key 'ordr' in \[plant\]; did you mean 'order'\?", "ordr = 2"),
    ("unknown controller key", lambda t: edit(t, "Gamma = 80.0", "Gama = 80.0"),
     r"controller\.Gama: unknown key 'Gama' .*did you mean 'Gamma'\?", "Gama = 80.0"),
    ("unknown top-level table", lambda t: t + "\n[simulaton]\nt_final = 1.0\n",
     r"simulaton: unknown key 'simulaton' at the top level; did you mean 'simulation'\?",
     "[simulaton]"),
    ("__import__", lambda t: edit(t, 'phi = ["0", "-x2"]',
                                  'phi = ["0", "__import__(\'os\').system(\'x\')"]'),
     r"plant\.theta\.sigma\.phi\[1\]: the name '__import__' is not allowed", "__import__"),
    ("().__class__", lambda t: edit(t, '"d_amp * sin(t)"', '"().__class__"'),
     r"plant\.disturbance\[1\]: attribute access \('\.__class__'\) is not allowed",
     "().__class__"),
    ("unknown function", lambda t: edit(t, '"-x2"', '"-x2 + foo(x1)"'),
     r"plant\.theta\.sigma\.phi\[1\]: unknown function 'foo'", "foo(x1)"),
    ("twenty thousand characters", lambda t: edit(t, '"-x2"', '"' + "x2+" * 6_666 + 'x2"'),
     r"plant\.theta\.sigma\.phi\[1\]: regressor φ_2 is 20,000 characters long; the limit "
     r"is 10,000", "x2+x2+"),
    ("strict-feedback form", lambda t: edit(t, 'phi = ["0", "-x2"]', 'phi = ["x2", "-x2"]'),
     r"plant\.theta\.sigma\.phi\[0\]: regressor φ_1 uses x2, a later state: in strict-feedback "
     r"form step 1 sees x1 and t only",
     'phi = ["x2"'),
    ("bad dead-zone sign", lambda t: edit(t, "bl = -3.0", "bl = 3.0"),
     r"plant\.deadzone\.bl: must be <= 0, got 3", "bl = 3.0"),
    ("invalid TOML", lambda t: edit(t, "order = 2", "order = = 2"),
     r"invalid TOML", "order = = 2"),
    ("unknown controller type", lambda t: edit(t, 'type = "rabc"', 'type = "rabcc"'),
     r"controller\.type: must be one of .*did you mean 'rabc'\?", 'type = "rabcc"'),
    ("chunks is no simulation setting",
     lambda t: edit(t, "t_final = 1.0", "t_final = 1.0\nchunks = 4"),
     r"simulation\.chunks: unknown key 'chunks' in \[simulation\]", "chunks = 4"),
    ("bad metrics window", lambda t: edit(t, "[[0.0, 10.0],", "[[10.0, 0.0],"),
     r"metrics\.windows: windows\[0\] = \[10, 0\] must satisfy 0 <= t0 < t1",
     "windows = [[10.0, 0.0]"),
    ("outside its box", lambda t: edit(t, "theta_hat0 = 0.0", "theta_hat0 = 20.0"),
     r"controller\.theta_hat0: theta_hat0\[0\] = 20 lies outside its box \[0, 10\]",
     "theta_hat0 = 20.0"),
]


@pytest.mark.parametrize("what, spoil, pattern, marker", CASES, ids=[c[0] for c in CASES])
def test_malformed_and_hostile_files(tmp_path, capsys, monkeypatch, what, spoil, pattern,
                                    marker):
    text = spoil(edit(packaged("example2").read_text(), "t_final = 80.0", "t_final = 1.0"))

    def refuse(self, *args, **kwargs):
        raise AssertionError("a refused file was simulated")

    monkeypatch.setattr(ClosedLoop, "simulate", refuse)  # refused before any run
    err = _bad(tmp_path, text, capsys)
    assert re.search(pattern, err), err
    m = re.match(r"rabc simulate: error: (.*bad\.toml):(\d+):(\d+): ", err)
    assert m, err
    if marker is not None:
        line = int(m.group(2))
        assert line == _line_of(text, marker), (line, err)
    assert len(err) < 400


def test_expression_error_points_at_the_character(tmp_path, capsys):
    text = edit(short(), '"-x2"', '"-x2 + foo(x1)"')
    err = _bad(tmp_path, text, capsys)
    line = _line_of(text, "foo(x1)")
    col = text.splitlines()[line - 1].index("foo") + 1
    assert f"bad.toml:{line}:{col}:" in err


def test_hostile_file_through_the_real_cli(tmp_path):
    f = tmp_path / "hostile.toml"
    f.write_text(edit(short(), '"-x2"', '"__import__(\'os\').system(\'touch pwned\')"'))
    proc = subprocess.run([sys.executable, "-m", "rabc", "simulate", str(f), "--out",
                           str(tmp_path / "o")], capture_output=True, text=True, cwd=tmp_path,
                          timeout=120)
    assert proc.returncode == 2
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr
    assert "hostile.toml:" in proc.stderr and "'__import__' is not allowed" in proc.stderr
    assert not (tmp_path / "pwned").exists()


# -- the tutorial's scenario runs as documented ----------------------------------------------
def test_tutorial_scenario_runs_as_documented():
    doc = (ROOT / "docs" / "tutorial-scenario.md").read_text()
    blocks = re.findall(r"```toml[^\n]*\n(.*?)```", doc, re.S)
    first = loads(blocks[0], "motor-arm.toml")
    assert first.order == 3
    r = first.simulate().result
    assert r.success, r.message
    # the numbers the tutorial quotes, as it rounds them
    quoted = re.search(r"max\|e\|\s+over\s+\[30, 40\]\s+s\s+is\s+([0-9.e-]+[0-9])", doc)
    assert quoted and float(quoted.group(1)) == pytest.approx(r.max_abs_error(30, 40), rel=0.02)
    tuned = re.search(r"drops\s+to\s+([0-9.e-]+[0-9])", doc)
    changes = re.findall(r"^(\w+) = (.*)$", blocks[1], re.M)
    text = blocks[0]
    for key, value in changes:
        text = re.sub(rf"^{key} = .*$", f"{key} = {value}", text, count=1, flags=re.M)
    r2 = loads(text, "motor-arm.toml").simulate().result
    assert r2.success
    assert tuned and float(tuned.group(1)) == pytest.approx(r2.max_abs_error(30, 40), rel=0.02)


def test_name_cannot_leave_the_output_folder(tmp_path, capsys):
    err = _bad(tmp_path, edit(short(), 'name = "example2"', 'name = "../../etc"'), capsys)
    assert re.search(r"bad\.toml:\d+:8: name: must be 1 to 100 letters", err)
    assert loads(edit(short(), 'name = "example2"\n', ""), "my file.toml").name == "my_file"


def test_runs_reuse_one_loop_and_one_integrator(monkeypatch):
    """Many runs with other values must not build (and keep) new loops or integrators: one
    built loop, and one integrator object for one horizon and grid (memory stays flat; CasADi's
    CVODES: the native driver keeps no integrator object between runs)."""
    sc = loads(short(t_final=3.0), "s.toml")
    runner = ScenarioRunner(sc, options=sc.options.replace(integrator="casadi"))
    loop = runner.loop
    built = []
    init = ClosedLoop.__init__

    def counting_init(self, *args, **kwargs):
        built.append(self)
        init(self, *args, **kwargs)

    monkeypatch.setattr(ClosedLoop, "__init__", counting_init)
    used = []
    integrator = loop.integrator

    def spy(*args, **kwargs):
        used.append(integrator(*args, **kwargs))
        return used[-1]

    monkeypatch.setattr(loop, "integrator", spy)
    for br in (4.0, 4.5, 5.5, 6.0):
        assert runner.run({"plant.deadzone.br": br, "controller.k[1]": 10 * br}).success
    assert runner.loop is loop and not built  # values only: the loop was never rebuilt
    assert len(used) == 4 and all(F is used[0] for F in used)
    # another horizon or grid is another integrator; back to the first, the same object again
    assert runner.run({"plant.deadzone.br": 4.0}, t_final=2.0).success
    assert runner.run({"plant.deadzone.br": 4.0}, dt=0.05).success
    assert runner.run({"plant.deadzone.br": 4.0}).success
    assert used[4] is not used[0] and used[5] is not used[0] and used[4] is not used[5]
    assert used[6] is used[0] and not built
    opts = runner.options
    grid = np.linspace(0.0, 3.0, 301)
    m, cap = Budget(opts.max_steps, None, 3.0).plan(300)  # one session: the whole grid
    assert m == 300
    assert integrator(0.0, grid[1:], opts.rtol, opts.atol, cap, opts.compiled) is used[0]


# -- [simulation] and [metrics] --------------------------------------------------------------
def test_simulation_table_is_a_sim_options():
    text = edit(short(), "atol = 1e-10", "atol = 1e-9\nmax_steps = 50000\n"
                                           "state_bound = 1000.0\ndt = 0.02")
    text = edit(text, "dt = 0.01\n", "")
    sc = loads(text, "s.toml")
    assert sc.t_final == 2.0
    assert sc.options == SimOptions(dt=0.02, rtol=1e-8, atol=1e-9, max_steps=50_000,
                                    state_bound=1000.0)
    run = sc.simulate()
    res = run.result
    assert res.success and res.options == sc.options and res.time.size == 101
    # a run's overrides change that run only
    fast = sc.simulate(dt=0.05, certificate=False)
    assert fast.result.options == sc.options.replace(dt=0.05) and fast.result.time.size == 41
    assert fast.certificate is None and run.certificate is not None
    assert sc.options.dt == 0.02
    with pytest.raises(TypeError, match="chunks"):
        sc.simulate(chunks=4)
    # `chunks` is no [simulation] key any more (one CVODES session per run)
    with pytest.raises(ScenarioError, match=r"s\.toml:\d+:\d+: simulation\.chunks: unknown key "
                                            r"'chunks' in \[simulation\]") as info:
        loads(edit(short(), "dt = 0.01", "dt = 0.01\nchunks = 4"), "s.toml")
    assert info.value.name == "simulation.chunks"
    with pytest.raises(ScenarioError, match=r"simulation\.max_steps: must be an integer"):
        loads(edit(short(), "dt = 0.01", "dt = 0.01\nmax_steps = 2.5"), "s.toml")


def with_windows(windows: str, t_final: float = 2.0) -> str:
    text = short(t_final=t_final)
    old = "windows = [[0.0, 10.0], [50.0, 80.0], [70.0, 80.0]]"
    assert text.count(old) == 1
    return edit(text, old, f"windows = {windows}")


def test_metrics_windows_are_columns():
    sc = loads(with_windows("[[0.5, 1.5], [1.0, 3.0]]"), "w.toml")
    assert sc.windows == ((0.5, 1.5), (1.0, 3.0))
    res = sc.simulate().result
    m = res.metrics(sc.windows)
    assert m.column("max_abs_error_0.5_1.5") == m.window(0.5, 1.5) \
        == res.max_abs_error(0.5, 1.5) > 0
    assert m.window(1.0, 3.0) is None  # the 2 s run does not reach t = 3
    assert res.max_abs_error(0.5, 1.5) <= m.max_abs_error
    # the same scenario, run longer, covers the second window
    longer = ScenarioRunner(sc).run(t_final=3.0)
    assert longer.metrics(sc.windows).window(1, 3) == longer.result.max_abs_error(1.0, 3.0)
    # without [metrics], no window columns
    bare = loads(re.sub(r"^\[metrics\].*\nwindows = .*\n", "", short(), flags=re.M), "b.toml")
    assert "[metrics]" not in bare.data and bare.windows == ()
    assert loads(with_windows("[]"), "e.toml").windows == ()
    assert bare.windows == ()
    assert bare.simulate().metrics(bare.windows).windows == ()


def test_a_window_after_an_early_stop_is_empty(tmp_path):
    """A run stopped by its state bound covers its windows up to the stop only."""
    text = edit(with_windows("[[0.2, 0.8], [1.0, 2.0]]"), "atol = 1e-10",
                "atol = 1e-10\nstate_bound = 3.2")
    sc = loads(text, "w.toml")
    res = sc.simulate().result
    assert not res.success and res.status == Status.STATE_BOUND
    assert 1.0 < res.time[-1] < 2.0
    m = res.metrics(sc.windows)
    assert m.status == "state_bound" and m.success is False
    assert m.window(0.2, 0.8) == res.max_abs_error(0.2, 0.8)
    assert m.window(1.0, 2.0) is None
    rabc.write_metrics_csv(tmp_path / "m.csv", [m])
    with open(tmp_path / "m.csv", newline="") as fh:
        [row] = list(csv.DictReader(fh))
    assert row["max_abs_error_1_2"] == "" and float(row["max_abs_error_0.2_0.8"]) > 0
    assert row["status"] == "state_bound"


@pytest.mark.parametrize("windows, pattern", [
    ("[[1.0, 1.0]]", r"windows\[0\] = \[1, 1\] must satisfy 0 <= t0 < t1"),
    ("[[-1.0, 1.0]]", r"must satisfy 0 <= t0 < t1"),
    ("[[0.0, 1.0, 2.0]]", r"metrics\.windows\[0\]"),
    ("[0.0, 1.0]", r"metrics\.windows\[0\]"),
    ('"0 to 1"', r"metrics\.windows: must be an array of \[t0, t1\] pairs, got a string"),
])
def test_bad_metrics_windows_are_refused(windows, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        loads(with_windows(windows), "w.toml")


def test_state_bound_as_a_table_of_plant_states(tmp_path, capsys):
    text = edit(short(t_final=5.0), "t_final = 5.0", "t_final = 5.0\nstate_bound = { x1 = 0.05 }")
    sc = loads(text, "s.toml")
    assert dict(sc.options.state_bound) == {"x1": 0.05}
    r = sc.simulate().result
    assert not r.success and r.status == rabc.Status.STATE_BOUND, r.message
    assert "x1" in r.message and np.abs(r["x1"]).max() <= 0.05 * 1.05
    err = _bad(tmp_path, edit(text, "{ x1 = 0.05 }", "{ x9 = 1.0 }"), capsys)
    assert re.search(r"bad\.toml:\d+:\d+: simulation\.state_bound\.x9: is not a state of the "
                     r"plant \(the states are x1, x2\)", err), err
    err = _bad(tmp_path, edit(text, "{ x1 = 0.05 }", "{ x1 = -1.0 }"), capsys)
    assert "simulation.state_bound.x1" in err and "> 0" in err, err


# -- large and hostile files ------------------------------------------------------------------
def test_a_file_over_the_size_limit_is_refused_before_it_is_read(tmp_path, capsys):
    from rabc.scenarios.files import MAX_BYTES

    f = tmp_path / "big.toml"
    f.write_text(short().replace('name = "example2"', 'name = "big"\ndescription = "'
                                 + "a" * MAX_BYTES + '"', 1))
    code = main(["simulate", str(f), "--out", str(tmp_path / "o")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "Traceback" not in err
    assert f"big.toml: the file is {f.stat().st_size:,} bytes; a scenario file may have at most " \
           f"{MAX_BYTES:,} bytes" in err
    with pytest.raises(ScenarioError, match="may have at most"):
        loads("x" * (MAX_BYTES + 1))
    assert not (tmp_path / "o").exists()


def test_the_position_scanner_uses_memory_linear_in_the_text():
    """One string of 200 kB: the scanner's peak allocation is a small multiple of the text
    (the regular expressions keep no state per character)."""
    import tracemalloc

    from rabc.scenarios.positions import Positions

    for text in (f'a = "{"x" * 200_000}"\nb = 1\n', f"a = '{'x' * 200_000}'\nb = 1\n",
                 f'a = """\n{"x" * 200_000}"""\nb = 1\n', f"a = '''{'x' * 200_000}'''\nb = 1\n"):
        tracemalloc.start()
        p = Positions(text)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert p.value(("b",)) == (text.count("\n"), 5)
        assert peak < 2 * len(text), peak


def test_multi_line_strings_end_at_the_first_unescaped_triple_quote():
    import tomllib

    from rabc.scenarios.positions import Positions

    text = 'a = """x\\"""y"""\nb = \'\'\'q\'\'\'\'\nc = """z"""""\nd = 1\n'
    assert tomllib.loads(text) == {"a": 'x"""y', "b": "q'", "c": 'z""', "d": 1}
    p = Positions(text)
    assert [p.value((k,)) for k in "abcd"] == [(1, 5), (2, 5), (3, 5), (4, 5)]


@pytest.mark.parametrize("phi, pattern", [
    ("-x2**10**10", r"phi\[1\]: cannot evaluate: the exponent 1e\+10 is too large: the power "
                    r"is not finite once the base is >= 2 in magnitude"),
    ("-x2 * x1^(-2000)", r"phi\[1\]: cannot evaluate: the exponent -2000 is too large"),
    ("-x2 + log(x1)", r"phi\[1\]: is not finite where the run starts \(t = 0, x1 = 0, x2 = 0\): "
                      r"the value of log\(...\) is not finite"),
    ("-x2 + 1/t", r"phi\[1\]: is not finite where the run starts .*division by zero"),
])
def test_expressions_that_cannot_be_finite_are_refused_when_read(tmp_path, capsys, phi,
                                                                 pattern):
    text = edit(short(), 'phi = ["0", "-x2"]', f'phi = ["0", "{phi}"]')
    err = _bad(tmp_path, text, capsys)
    line = _line_of(text, phi)
    assert re.search(rf"bad\.toml:{line}:\d+: plant\.theta\.sigma\.{pattern}", err), err


def test_an_expression_that_overflows_during_a_run_is_reported_by_the_run(tmp_path, capsys):
    """Finite where the run starts, but not along it: the run stops, names the time and says
    so; the outputs up to there are written."""
    text = edit(short(t_final=5.0), 'phi = ["0", "-x2"]', 'phi = ["0", "-x2 * exp(1e3 * t)"]')
    text = edit(text, "t_final = 5.0", "t_final = 5.0\nmax_steps = 20000")
    f = tmp_path / "s.toml"
    f.write_text(text)
    assert main(["simulate", str(f), "--out", str(tmp_path / "o")]) == 1
    line = capsys.readouterr().out.splitlines()[0]
    assert "integration STOPPED EARLY (" in line and " at t = " in line, line
    assert (tmp_path / "o" / "metrics.csv").is_file()


def test_a_controller_that_is_not_a_table_is_a_clean_error(tmp_path, capsys):
    text = "controller = 3\n" + re.sub(r"^\[controller\].*?(?=^\[)", "", short(),
                                       flags=re.S | re.M)
    assert re.search(r"bad\.toml:1:14: controller: must be a table, got an integer",
                     _bad(tmp_path, text, capsys))


# -- set-point references --------------------------------------------------------------------
HEADING = """
name = "heading"
[plant]
order = 3
states = ["psi", "r", "rudder"]
x0 = [-3.1, 0.0, 0.0]
constants = { T = 10.0, K = 0.5, Td = 2.0 }
known = ["0", "-r/T", "-rudder/Td"]
coupling = ["1", "K/T", "1/Td"]
[plant.theta.a]
true = 0.5
min = 0.0
max = 2.0
phi = ["0", "-r^3", "0"]
[plant.deadzone]
mr = 1.0
ml = 1.0
br = 0.02
bl = -0.02
model = "known_slopes"
[reference]
steps = [[0, 3.0], [10, -3.0]]
rate = 0.02
accel = 0.005
wrap = "pi"
[controller]
type = "rabc"
k = [0.5, 1.0, 2.0]
Theta_max = [0.01, 0.01, 0.05]
Gamma = 1.0
gamma = 0.1
M = 0.1
eps = 0.005
delta = { a3 = 0.01, a1 = 0.01, a2 = 1.0 }
[simulation]
t_final = 60.0
dt = 0.1
"""


def test_a_wrapped_setpoint_scenario_runs_the_short_way_round(tmp_path):
    import math
    f = tmp_path / "heading.toml"
    f.write_text(HEADING)
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 0
    with open(out / "signals.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    t = np.array([float(r["time"]) for r in rows])
    psi = np.array([float(r.get("psi", r.get("x1"))) for r in rows])  # the state's name or x1
    yd, z1 = (np.array([float(r[k]) for r in rows]) for k in ("yd", "z1"))
    # y_d starts at the multiple of 2π of 3.0 nearest ψ(0) = -3.1 and moves +0.283 rad to -3.0
    assert yd[0] == pytest.approx(3.0 - 2 * math.pi)
    assert yd[-1] == pytest.approx(-3.0) and np.all(np.diff(yd) >= -1e-12)
    assert np.abs(np.diff(yd) / np.diff(t)).max() <= 0.02 * (1 + 1e-6)
    # z1 is the wrapped heading error, and the ship settles on -3.0 rad
    wrapped = np.arctan2(np.sin(psi - yd), np.cos(psi - yd))
    np.testing.assert_allclose(z1, wrapped, atol=1e-12)
    assert abs(z1[0]) < 0.2 and np.abs(z1[t >= 40]).max() < 1e-3  # within 1 mrad
    # the same set-point without wrap goes the long way (6 rad back), from 3.0
    ref = loads(edit(HEADING, 'wrap = "pi"\n', ""), "h.toml").reference()
    assert float(ref(0.0)[0]) == 3.0 and float(ref(1000.0)[0]) == pytest.approx(-3.0)
    assert ref.moves[0].to - ref.moves[0].frm == pytest.approx(-6.0)


@pytest.mark.parametrize("old, new, pattern", [
    ("rate = 0.02\naccel = 0.005\n", "", r"reference: a set-point \(steps\) needs rate or accel"),
    ("steps = [[0, 3.0], [10, -3.0]]", 'steps = [[0, 3.0], [10, -3.0]]\nexpression = "t"',
     "reference: needs either expression .* or steps .*, not both"),
    ('wrap = "pi"', 'wrap = "tau"', r"reference\.wrap: must be one of 'pi'"),
    ("steps = [[0, 3.0], [10, -3.0]]", "steps = [[0, 3.0], [10, -3.0], [12, 0.0]]",
     r"reference\.steps: the move at t = 12 s starts before the previous one ends"),
    ("steps = [[0, 3.0], [10, -3.0]]", "steps = [[0, 3.0], [10]]",
     r"reference\.steps\[1\]: must .*2"),
])
def test_setpoint_refusals_name_the_key(old, new, pattern):
    with pytest.raises(ScenarioError, match=pattern):
        loads(edit(HEADING, old, new), "h.toml").loop()


def test_wrap_places_an_expression_reference_nearest_the_initial_heading():
    import math
    text = edit(HEADING, "steps = [[0, 3.0], [10, -3.0]]\nrate = 0.02\naccel = 0.005\n",
                'expression = "3.0 + 0.1 * sin(t)"\n')
    ref = loads(text, "h.toml").reference()
    assert float(ref(0.0)[0]) == pytest.approx(3.0 - 2 * math.pi)
    assert float(ref(1.0)[0]) == pytest.approx(3.0 + 0.1 * math.sin(1.0) - 2 * math.pi)
    ref = loads(edit(text, 'wrap = "pi"\n', ""), "h.toml").reference()
    assert float(ref(0.0)[0]) == 3.0
