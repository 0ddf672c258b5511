"""The shipped rig of docs/tutorial-encoder.md: the DC-motor arm read by an encoder and a
current sensor, its speed from the EKF. The tutorial's numbers come from the full 20 s run
(its snippet checks them); this runs the first 3 s."""

import shutil
import subprocess
from importlib.resources import files as package_files
from math import pi

import numpy as np
import pytest

from rabc import load_scenario, simulate_sampled


@pytest.fixture(scope="module")
def sc():
    return load_scenario("dc-motor-encoder")


def test_the_file_declares_the_rig_of_the_tutorial(sc):
    m = sc.measurement
    assert m.outputs == ("q", "i") and "w" not in m.outputs      # the speed is not measured
    assert m.quantisation[0] == pytest.approx(2 * pi / 4096, rel=1e-15)  # 4096 counts / rev
    assert m.noise[1] > 0 and m.quantisation[1] > 0               # a noisy, quantised current
    assert sc.estimator.type == "ekf"
    assert sc.sampled.Ts == 1e-3 and sc.sampled.saturation == 6.0


def test_its_start_tracks_near_the_exact_state_loop(sc):
    T = 3.0
    enc = sc.simulate(certificate=False, t_final=T).result
    exact = simulate_sampled(sc.loop(), T, options=sc.sampled)  # the law reads x(t_k)
    assert enc.success and exact.success
    m = enc.metrics([(2.0, T)])
    # the angle estimate within one encoder count, the command off its limit
    assert m.column("estimation_max_error[q]") <= 2 * pi / 4096
    assert m.column("saturation_share") <= 0.05
    assert enc.max_abs_error(2.0, T) <= 2 * exact.max_abs_error(2.0, T)
    # the speed is reconstructed, not read: no reading of w, an estimate and its deviation
    assert "x2_meas" not in enc.signals and np.all(np.isfinite(enc["x2_sd"]))


@pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc is not installed")
@pytest.mark.parametrize("outputs", ['["q", "i"]', '["sin(q)", "i"]'],
                         ids=["encoder", "inclinometer"])
def test_its_c_export_replays_the_sampled_run_bit_for_bit(tmp_path, capsys, outputs):
    """`rabc export-c` of the rig (and of the rig with an output that is an expression of
    the states): its replay of the run's readings gives the run's commands and estimates."""
    from rabc.cli import main
    from rabc.deploy import CFLAGS

    text = (package_files("rabc.scenarios") / "dc-motor-encoder.toml").read_text()
    text = text.replace("t_final = 20.0", "t_final = 1.0").replace(
        'outputs = ["q", "i"]', f"outputs = {outputs}")
    path = tmp_path / "rig.toml"
    path.write_text(text)
    out = tmp_path / "export"
    assert main(["export-c", str(path), "--out", str(out), "--no-report"]) == 0
    capsys.readouterr()
    res = load_scenario(str(path)).simulate(certificate=False).result
    assert res.success, res.message
    smp, est = res.extra["samples"], res.extra["estimation"]
    srcs = ["replay.c", "rabc.c", "rabc_step_casadi.c", "rabc_estimate_casadi.c"]
    subprocess.run(["gcc", *CFLAGS.split(), "-o", "replay", *srcs, "-lm"], cwd=out, check=True)
    rows = np.column_stack([smp["t"], est["y"]])
    text_in = "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"
    proc = subprocess.run([str(out / "replay")], input=text_in, capture_output=True, text=True,
                          check=True)
    c_out = np.array([[float(v) for v in ln.split()] for ln in proc.stdout.splitlines()])
    nxi = smp["xi"].shape[1]
    assert np.array_equal(c_out[:, 0], smp["v_cmd"])
    assert np.array_equal(c_out[:, 1 + nxi:4 + nxi], est["x_hat"])


def test_its_fmu_with_an_expression_output_validates(tmp_path, capsys):
    """`rabc export-fmu` of the rig read through an inclinometer (``sin(q)``) and the current:
    the two readings are the FMU's inputs and it passes FMPy's validation."""
    fmpy = pytest.importorskip("fmpy")
    from fmpy.validation import validate_fmu

    from rabc.cli import main

    text = (package_files("rabc.scenarios") / "dc-motor-encoder.toml").read_text()
    path = tmp_path / "rig.toml"
    path.write_text(text.replace('outputs = ["q", "i"]', 'outputs = ["sin(q)", "i"]'))
    out = tmp_path / "fmu"
    assert main(["export-fmu", str(path), "--out", str(out), "--no-report"]) == 0
    capsys.readouterr()
    assert validate_fmu(str(out / "rabc.fmu")) == []
    md = fmpy.read_model_description(str(out / "rabc.fmu"))
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["y[1]", "y[2]"]
    assert "measured output sin(q)" in (out / "README.md").read_text()
