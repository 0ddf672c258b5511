"""C export: strict compilation, equality with Python over a full sampled run, no hidden state."""

import importlib.util
import shutil
import subprocess

import numpy as np
import pytest

from rabc.cli import main
from rabc.codegen import CFLAGS, export_c
from rabc.paper import example1, example2
from rabc.runtime import ControllerRuntime
from rabc.sampled import simulate_sampled

gcc = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(gcc is None, reason="gcc is not installed")


def _build(folder, target):
    srcs = [f"{target}.c", "rabc.c", "rabc_step_casadi.c"]
    cmd = [gcc, *CFLAGS.split(), "-o", str(folder / target), *srcs, "-lm"]
    out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return folder / target


def _replay(exe, rows) -> np.ndarray:
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    return np.array([[float(v) for v in line.split()] for line in out.stdout.splitlines()])


def _agree(a, b, tol=1e-9):
    """|a − b| ≤ tol, or ≤ tol·|b| (absolute or relative), entrywise."""
    err = np.abs(a - b)
    ok = (err <= tol) | (err <= tol * np.abs(b))
    return bool(ok.all()), float(np.max(np.minimum(err, err / np.maximum(np.abs(b), 1e-300))))


@pytest.fixture(scope="module")
def loop2():
    return example2.loop("rabc")


@needs_gcc
def test_c_step_equals_python_over_a_full_sampled_run_of_example2(loop2, tmp_path):
    export_c(loop2.law, tmp_path, reference=loop2.reference, Ts=1e-3, method="euler")
    _build(tmp_path, "main")  # the example loop compiles with the strict flags ...
    assert subprocess.run([str(tmp_path / "main")], capture_output=True).returncode == 0
    replay = _build(tmp_path, "replay")  # ... and so does the check
    # the full 80 s sampled run (plant by RK4 to keep the test short: the controller's
    # inputs are recorded, and only they matter here)
    res = simulate_sampled(loop2, 80.0, Ts=1e-3, plant_integrator="rk4")
    assert res.success
    s = res.extra["samples"]
    rows = np.column_stack([s["t"], s["x_meas"]])
    assert rows.shape == (80_000, 3)
    c_out = _replay(replay, rows)
    py_run = np.column_stack([s["v_cmd"], s["xi"][1:]])
    ctrl = ControllerRuntime.from_loop(loop2, 1e-3, "euler")
    stepped = []
    for t, x in zip(s["t"], s["x_meas"]):
        v = ctrl.step(t, x)
        stepped.append([v, *ctrl.state])
    stepped = np.array(stepped)
    ok, worst = _agree(c_out, stepped)
    print(f"C vs Python stepping object: worst abs-or-rel difference {worst:.3g}")
    assert ok, f"C and the Python stepping object differ by {worst:.3g}"
    ok, worst = _agree(c_out, py_run)
    assert ok, f"C and the sampled run differ by {worst:.3g}"


@needs_gcc
def test_rk4_export_with_the_reference_as_an_input(loop2, tmp_path):
    export_c(loop2.law, tmp_path, reference=None, Ts=2e-3, method="rk4")
    replay = _build(tmp_path, "replay")
    _build(tmp_path, "main")
    res = simulate_sampled(loop2, 10.0, Ts=2e-3, method="rk4", noise=1e-4,
                           plant_integrator="rk4")
    s = res.extra["samples"]
    R = np.asarray(loop2.reference.derivatives(2).map(s["t"].size)(s["t"][None, :])).T
    c_out = _replay(replay, np.column_stack([s["t"], s["x_meas"], R]))
    py = np.column_stack([s["v_cmd"], s["xi"][1:]])
    ok, worst = _agree(c_out, py)
    assert ok, worst


@needs_gcc
def test_example1_exports_and_the_code_keeps_no_state(tmp_path):
    loop1 = example1.loop("rabc")
    files = export_c(loop1.law, tmp_path, reference=loop1.reference)
    assert {f.name for f in files} == {"rabc_step_casadi.c", "rabc_step_casadi.h", "rabc.h",
                                       "rabc.c", "main.c", "replay.c", "Makefile", "README.md"}
    for name in ("rabc.c", "rabc_step_casadi.c"):
        src = (tmp_path / name).read_text()
        assert "malloc" not in src and "calloc" not in src
    subprocess.run([gcc, *CFLAGS.split(), "-c", "rabc.c", "rabc_step_casadi.c"], cwd=tmp_path,
                   check=True)
    nm = shutil.which("nm")
    if nm:  # no writable globals: nothing in .data or .bss
        for obj in ("rabc.o", "rabc_step_casadi.o"):
            syms = subprocess.run([nm, obj], cwd=tmp_path, capture_output=True, text=True,
                                  check=True).stdout.split("\n")
            kinds = {line.split()[-2] for line in syms if len(line.split()) >= 2}
            assert not kinds & {"D", "d", "B", "b", "C"}, (obj, kinds)
    make = shutil.which("make")
    if make:
        subprocess.run([make, "-s"], cwd=tmp_path, check=True, capture_output=True)
        out = subprocess.run([str(tmp_path / "example")], capture_output=True, text=True)
        assert out.returncode == 0 and "1000 samples" in out.stdout


def test_a_non_empty_folder_is_refused_unless_forced(loop2, tmp_path):
    (tmp_path / "notes.txt").write_text("keep me")
    with pytest.raises(ValueError, match="exists and is not empty.*--force"):
        export_c(loop2.law, tmp_path, reference=loop2.reference)
    export_c(loop2.law, tmp_path, reference=loop2.reference, force=True)
    assert (tmp_path / "notes.txt").read_text() == "keep me"
    assert (tmp_path / "rabc.h").exists()
    with pytest.raises(ValueError, match="Ts must be > 0"):
        export_c(loop2.law, tmp_path / "x", Ts=0.0)
    with pytest.raises(ValueError, match="prefix must be a C identifier"):
        export_c(loop2.law, tmp_path / "y", prefix="1abc")
    assert not (tmp_path / "x").exists()


def test_export_c_command(tmp_path, capsys):
    out = tmp_path / "ctrl"
    assert main(["export-c", "example2", "--out", str(out)]) == 0
    assert "wrote 8 files" in capsys.readouterr().out
    assert main(["export-c", "example2", "--out", str(out)]) == 2
    assert "exists and is not empty" in capsys.readouterr().err
    assert main(["export-c", "example2", "--out", str(out), "--force", "--method", "rk4",
                 "--prefix", "ctl"]) == 0
    assert "int ctl_step(" in (out / "ctl.h").read_text()
    assert main(["export-c", "example2", "--out", str(tmp_path / "z"),
                 "--sample-time", "-1"]) == 2
    assert "--sample-time must be > 0" in capsys.readouterr().err
    assert main(["export-c", "no-such-scenario.toml", "--out", str(tmp_path / "w")]) == 2
    if importlib.util.find_spec("rabc.scenario") is None:
        assert "give example1 or example2" in capsys.readouterr().err
