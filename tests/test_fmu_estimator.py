"""The FMU with an estimator inside: FMPy's validation, the measured outputs as inputs, and a
closed loop through FMPy that equals the stepping controller with the same estimator."""

import shutil

import numpy as np
import pytest
from test_fmu import open_fmu, plant_step

from rabc import ControllerRuntime, Discretisation, export_fmu
from rabc.deploy.observer import deploy_estimator
from rabc.estimation import Measurement, build_estimator
from rabc.study import example2

fmpy = pytest.importorskip("fmpy", reason="FMPy is the optional extra rabc[fmu]")
from fmpy import read_model_description  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="building an FMU needs a C compiler")


def test_an_fmu_with_the_ekf_validates_and_runs_as_the_stepping_controller(tmp_path):
    """Example 2 measuring x1 only, EKF, 10 s at 1 kHz: the FMU's command equals the stepping
    controller's to the bit; fmi2Reset restarts the estimator as well."""
    loop = example2.loop("rabc")
    Ts, N = 1e-3, 10_000
    meas = Measurement(("x1",), 1e-4)
    dep = deploy_estimator(build_estimator(loop.law.system, meas, Ts), loop.law)
    path = export_fmu(loop.law, tmp_path, reference=loop.reference,
                      discretisation=Discretisation(Ts), report=False, estimator=dep)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["y[1]"]
    assert "x1" in next(v for v in md.modelVariables if v.name == "y[1]").description
    fmu, vr, _ = open_fmu(path)
    ctrl = ControllerRuntime.from_loop(loop, Discretisation(Ts), estimator=dep)
    step = plant_step(loop, Ts)
    rng = np.random.default_rng(5)
    x = np.array(loop.plant.x0, dtype=float)
    V, Vpy, X = np.empty(N), np.empty(N), np.empty((N, 2))
    Y = np.empty(N)
    for k in range(N):
        t = k * Ts
        X[k] = x
        Y[k] = x[0] + 1e-4 * rng.standard_normal()
        fmu.setReal([vr["y[1]"]], [Y[k]])
        V[k] = fmu.getReal([vr["v"]])[0]
        Vpy[k] = ctrl.step(t, [Y[k]])
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=Ts)
        x = np.asarray(step(t, x, V[k])).ravel()
    assert np.array_equal(V, Vpy)
    T = np.arange(N) * Ts
    e = X[:, 0] - np.asarray(loop.reference(T)).ravel()
    assert np.abs(e[T >= 5]).max() < 1e-2  # the loop closes on the estimate and tracks
    fmu.reset()  # back to the start: the same first commands from the same readings
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    again = []
    for k in range(50):
        fmu.setReal([vr["y[1]"]], [Y[k]])
        again.append(fmu.getReal([vr["v"]])[0])
        fmu.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
    assert np.array_equal(np.array(again), V[:50])
    fmu.terminate()
    fmu.freeInstance()


def test_export_fmu_of_a_scenario_with_an_ekf(tmp_path, capsys):
    """`rabc export-fmu` of a file with [measurement] and [estimator]: y[1] is the input, the
    FMU validates, and its README (with the resources measured) says so."""
    from importlib.resources import files as package_files

    from rabc.cli import main

    (tmp_path / "example2.toml").write_text(
        (package_files("rabc.scenarios") / "example2.toml").read_text())
    path = tmp_path / "rig.toml"
    path.write_text('base = "example2.toml"\nname = "encoder-rig"\n[simulation]\n'
                    't_final = 5.0\nsample_time = 1e-3\n[measurement]\noutputs = ["x1"]\n'
                    'noise = [1e-4]\n[estimator]\ntype = "ekf"\n')
    out = tmp_path / "fmu"
    assert main(["export-fmu", str(path), "--out", str(out)]) == 0
    capsys.readouterr()
    assert validate_fmu(str(out / "rabc.fmu")) == []
    md = read_model_description(str(out / "rabc.fmu"))
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["y[1]"]
    readme = (out / "README.md").read_text()
    assert "| 1 | `y[1]` | input | continuous | measured output x1" in readme
    assert "| one step |" in readme  # measured with the estimator inside
