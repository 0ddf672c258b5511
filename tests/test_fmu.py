"""The FMI 2.0 co-simulation FMU: FMPy's validation, and a closed loop driven through FMPy that
matches the Python stepping controller."""

import shutil
import subprocess
import zipfile

import casadi as ca
import numpy as np
import pytest
from test_codegen import failing_compiler, sampled_run, sampled_scenario

from rabc import ControllerRuntime, Discretisation, export_fmu
from rabc.cli import main
from rabc.deploy import CFLAGS
from rabc.deploy.fmu import MAX_SAMPLES
from rabc.study import example2

fmpy = pytest.importorskip("fmpy", reason="FMPy is the optional extra rabc[fmu]")
from fmpy import extract, read_model_description  # noqa: E402
from fmpy.fmi2 import FMU2Slave  # noqa: E402
from fmpy.validation import validate_fmu  # noqa: E402

pytestmark = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None,
                                reason="building an FMU needs a C compiler")


@pytest.fixture(scope="module")
def loop2():
    return example2.loop("rabc")


def plant_step(loop, Ts: float, substeps: int = 4) -> ca.Function:
    """``(t, x, v) -> x(t + Ts)``: the plant's own ODE by classical RK4 with v held."""
    f, pp = loop.plant.function(), loop.plant.params.pack()
    t, x, v = ca.SX.sym("t"), ca.SX.sym("x", loop.plant.system.n), ca.SX.sym("v")
    h, xk = Ts / substeps, x
    for j in range(substeps):
        tj = t + j * h
        k1 = f(tj, xk, v, pp)[0]
        k2 = f(tj + h / 2, xk + h / 2 * k1, v, pp)[0]
        k3 = f(tj + h / 2, xk + h / 2 * k2, v, pp)[0]
        k4 = f(tj + h, xk + h * k3, v, pp)[0]
        xk = xk + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("plant_step", [t, x, v], [xk])


def open_fmu(path, name="ctrl"):
    md = read_model_description(str(path))
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName=name)
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    return fmu, {v.name: v.valueReference for v in md.modelVariables}, md


def test_the_fmu_passes_fmpys_validation_and_declares_its_variables(loop2, tmp_path):
    path = export_fmu(loop2.law, tmp_path, reference=loop2.reference, report=False)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    by = {v.name: v for v in md.modelVariables}
    assert [v.name for v in md.modelVariables if v.causality == "input"] == ["x[1]", "x[2]"]
    assert [v.name for v in md.modelVariables if v.causality == "output"] == [
        "v", "u_d", "theta_hat[1]", "Theta_hat[1]", "Theta_hat[2]", "eta_hat[1]", "eta_hat[2]"]
    assert by["Ts"].variability == "fixed" and float(by["Ts"].start) == 1e-3
    p = loop2.law.params.unpack(loop2.law.params.pack())
    assert float(by["k[1]"].start) == p["k"][0] and by["k[1]"].variability == "tunable"
    assert float(by["Gamma[1]"].start) == p["Gamma"][0]
    names = set(zipfile_names(path))
    assert {"modelDescription.xml", "binaries/linux64/rabc.so", "sources/fmu.c",
            "sources/rabc_step_casadi.c", "sources/fmi2Functions.h"} <= names
    listed = md.buildConfigurations[0].sourceFileSets[0].sourceFiles
    assert {f"sources/{s}" for s in listed} <= names
    src = tmp_path / "unzipped"  # the sources rebuild the library on their own
    with zipfile.ZipFile(path) as z:
        z.extractall(src)
    cc = shutil.which("cc") or shutil.which("gcc")
    subprocess.run([cc, *CFLAGS.split(), "-fPIC", "-shared", "-o", "rebuilt.so", *listed, "-lm"],
                   cwd=src / "sources", check=True)
    readme = (tmp_path / "README.md").read_text()
    assert "| 0 | `Ts` | parameter | fixed |" in readme
    t0 = md.modelVariables[-1]  # the time origin, after the controller's parameters
    assert (t0.name, t0.causality, t0.variability, float(t0.start)) == (
        "t0", "parameter", "fixed", 0.0)
    assert f"| {t0.valueReference} | `t0` | parameter | fixed |" in readme
    assert "## Time origin and reset" in readme
    assert "from the discretisation given to the export" not in readme  # none was given
    assert ("`Ts` is a parameter fixed before the run, by default 0.001 s, from rabc's "
            "default: no discretisation given") in " ".join(readme.split())


def zipfile_names(path):
    with zipfile.ZipFile(path) as z:
        return z.namelist()


def test_a_closed_loop_through_fmpy_matches_the_python_stepping_controller(loop2, tmp_path):
    """Example 2, 80 s at 1 kHz: the plant integrated in Python, the controller the FMU."""
    Ts, N = 1e-3, 80_000
    fmu, vr, _ = open_fmu(export_fmu(loop2.law, tmp_path, reference=loop2.reference,
                                     discretisation=Discretisation(Ts), report=False))
    ctrl = ControllerRuntime.from_loop(loop2, Discretisation(Ts))
    step = plant_step(loop2, Ts)
    xs = [vr["x[1]"], vr["x[2]"]]
    outs = [vr["v"], vr["u_d"], vr["theta_hat[1]"]]
    x = np.array(loop2.plant.x0, dtype=float)
    worst, X = 0.0, np.empty((N, 2))
    for k in range(N):
        t = k * Ts
        X[k] = x
        fmu.setReal(xs, list(x))
        v, u_d, theta = fmu.getReal(outs)
        v_py = ctrl.step(t, x)
        sig = ctrl.signals()
        worst = max(worst, abs(v - v_py) / max(1.0, abs(v_py)),
                    abs(u_d - sig["u_d"]) / max(1.0, abs(sig["u_d"])),
                    abs(theta - sig["theta_hat[0]"]))
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=Ts)
        x = np.asarray(step(t, x, v)).ravel()
    fmu.terminate()
    fmu.freeInstance()
    assert worst <= 1e-12
    T = np.arange(N) * Ts
    e = X[:, 0] - np.asarray(loop2.reference(T)).ravel()
    assert np.abs(e[T >= 50]).max() < 1e-4  # and it tracks, as the paper's run does


def test_steps_longer_than_the_sample_and_tunable_gains(loop2, tmp_path):
    Ts = 1e-3
    fmu, vr, _ = open_fmu(export_fmu(loop2.law, tmp_path, reference=loop2.reference,
                                     discretisation=Discretisation(Ts), report=False))
    ctrl = ControllerRuntime.from_loop(loop2, Discretisation(Ts))
    x = [0.1, -0.2]
    fmu.setReal([vr["x[1]"], vr["x[2]"]], x)
    v0 = fmu.getReal([vr["v"]])[0]
    assert v0 == ctrl.step(0.0, x)
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=5 * Ts)  # five samples
    for k in range(1, 5):
        ctrl.step(k * Ts, x)  # inputs held over the communication step
    v5 = ctrl.step(5 * Ts, x)
    assert fmu.getReal([vr["v"]])[0] == v5
    fmu.doStep(currentCommunicationPoint=5 * Ts, communicationStepSize=Ts / 2)
    assert fmu.getReal([vr["v"]])[0] == v5  # between samples the output holds
    fmu.doStep(currentCommunicationPoint=5.5 * Ts, communicationStepSize=Ts / 2)
    assert fmu.getReal([vr["v"]])[0] == ctrl.step(6 * Ts, x)  # the next sample is due
    k_vr = vr["k[1]"]
    fmu.setReal([k_vr], [400.0])  # a tunable gain, changed during the run
    assert fmu.getReal([k_vr])[0] == 400.0
    fmu.terminate()
    fmu.freeInstance()


def test_export_fmu_command_single_precision(tmp_path, capsys):
    out = tmp_path / "fmu"
    assert main(["export-fmu", "example2", "--out", str(out), "--real", "float",
                 "--no-report"]) == 0
    assert "rabc.fmu" in capsys.readouterr().out
    assert validate_fmu(str(out / "rabc.fmu")) == []
    assert main(["export-fmu", "example2", "--out", str(out)]) == 2
    assert "give --force" in capsys.readouterr().err


def test_an_fmu_with_the_reference_as_an_input(loop2, tmp_path):
    Ts = 2e-3
    path = export_fmu(loop2.law, tmp_path, reference=None, discretisation=Discretisation(Ts, "rk4"),
                      report=False)
    assert validate_fmu(str(path)) == []
    fmu, vr, md = open_fmu(path)
    assert [v.name for v in md.modelVariables if v.causality == "input"] == [
        "x[1]", "x[2]", "r[1]", "r[2]", "r[3]"]
    ctrl = ControllerRuntime(loop2.law, Discretisation(Ts, "rk4"))
    ins = [vr[nm] for nm in ("x[1]", "x[2]", "r[1]", "r[2]", "r[3]")]
    derivs = loop2.reference.derivatives(2)
    for k in range(200):
        t = k * Ts
        x = [0.1 * np.sin(t), 0.1 * np.cos(t)]
        r = np.asarray(derivs(t)).ravel()
        fmu.setReal(ins, [*x, *r])
        assert fmu.getReal([vr["v"]])[0] == ctrl.step(t, x, yd_derivs=r)
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=Ts)
    fmu.terminate()
    fmu.freeInstance()


def test_a_compiler_that_fails_leaves_nothing_behind(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("CC", failing_compiler(tmp_path))
    out = tmp_path / "fmu"
    assert main(["export-fmu", "example2", "--out", str(out), "--no-report"]) == 1
    assert "building the FMU's binary failed" in capsys.readouterr().err
    assert not out.exists()


def test_bad_values_are_refused_and_the_controller_keeps_its_state(loop2, tmp_path):
    """NaN, Inf and huge inputs and parameters, and bad step sizes, through FMPy: each refused
    (fmi2Error, or fmi2Discard for a step whose result would not be finite), the controller
    state and the time as they were, and a finite input afterwards gives a finite v."""
    from fmpy.fmi1 import FMICallException
    from fmpy.fmi2 import fmi2Discard, fmi2Error, fmi2LastSuccessfulTime

    path = export_fmu(loop2.law, tmp_path, reference=loop2.reference, report=False)
    fmu, vr, md = open_fmu(path)
    X, V = [vr["x[1]"], vr["x[2]"]], vr["v"]
    est = [vr[v.name] for v in md.modelVariables if v.causality == "output"][1:]
    t = [0.0]

    def finite_step():
        fmu.setReal(X, [0.05, -0.02])
        v = fmu.getReal([V])[0]
        fmu.doStep(t[0], 1e-3)
        t[0] += 1e-3
        return v

    def refused(call, status=fmi2Error):
        before = fmu.getReal(est)
        with pytest.raises(FMICallException) as exc:
            call()
        assert exc.value.status == status
        assert fmu.getReal(est) == before  # the controller state as it was
        assert np.isfinite(finite_step())

    for _ in range(5):
        finite_step()
    for bad in (np.nan, np.inf, -np.inf):
        refused(lambda bad=bad: fmu.setReal(X, [bad, 0.0]))
        refused(lambda bad=bad: fmu.setReal([vr["k[1]"]], [bad]))
        refused(lambda bad=bad: fmu.setReal([vr["Gamma[1]"]], [bad]))
        refused(lambda bad=bad: fmu.doStep(t[0], bad))
        refused(lambda bad=bad: fmu.doStep(bad, 1e-3))
    refused(lambda: fmu.doStep(t[0], -1e-3))
    refused(lambda: fmu.doStep(t[0], 1e6))  # 10^9 samples: more than one call may take
    refused(lambda: fmu.doStep(t[0], 1e-3 * (MAX_SAMPLES + 2)))
    fmu.doStep(t[0], 1e-3 * 1000)  # a long step within the bound is taken
    t[0] += 1.0
    # a huge but finite measurement: accepted as a value, but the step would throw eta_hat
    # (no projection set) to about -1e301: refused, nothing changed
    fmu.setReal(X, [0.05, -0.02])
    before = fmu.getReal(est)
    fmu.setReal(X, [1e300, 0.0])
    for call, status in ((lambda: fmu.getReal([V]), fmi2Error),
                         (lambda: fmu.doStep(t[0], 1e-3), fmi2Discard)):
        with pytest.raises(FMICallException) as exc:
            call()
        assert exc.value.status == status
    assert fmu.getRealStatus(fmi2LastSuccessfulTime) == pytest.approx(t[0])
    fmu.setReal(X, [0.05, -0.02])
    assert fmu.getReal(est) == before
    v_after = [finite_step() for _ in range(100)]
    assert np.all(np.isfinite(v_after)) and np.max(np.abs(v_after)) < 1e3
    fmu.terminate()
    fmu.freeInstance()


def test_ts_is_checked(loop2, tmp_path):
    from fmpy.fmi1 import FMICallException

    path = export_fmu(loop2.law, tmp_path, reference=loop2.reference, report=False)
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="ts")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    for bad in (0.0, -1e-3, np.inf, np.nan):
        with pytest.raises(FMICallException):
            fmu.setReal([vr["Ts"]], [bad])
    fmu.setReal([vr["Ts"]], [1e-12])  # finite and > 0, but far below what a step can take
    fmu.exitInitializationMode()
    fmu.setReal([vr["x[1]"], vr["x[2]"]], [0.05, 0.0])
    with pytest.raises(FMICallException):
        fmu.doStep(0.0, 1e-3)  # 10^9 samples
    fmu.doStep(0.0, 1e-7)  # 10^5 samples
    assert np.isfinite(fmu.getReal([vr["v"]])[0])
    fmu.terminate()
    fmu.freeInstance()


def test_the_fmu_runs_at_the_scenarios_sample_time_bit_for_bit(tmp_path, capsys):
    """export-fmu of a scenario with sample_time = 0.1 (rk4): Ts and the method are the
    file's, and the FMU driven with the scenario's sampled run gives its commands exactly."""
    path = sampled_scenario(tmp_path, 0.1)
    out = tmp_path / "fmu"
    assert main(["export-fmu", str(path), "--out", str(out), "--no-report"]) == 0
    assert ("sample time Ts = 0.1 s, from the scenario file's sample_time; method rk4"
            in capsys.readouterr().out)
    fmu_path = out / "rabc.fmu"
    assert validate_fmu(str(fmu_path)) == []
    fmu, vr, md = open_fmu(fmu_path)
    assert float(md.defaultExperiment.stepSize) == 0.1
    assert float(next(v for v in md.modelVariables if v.name == "Ts").start) == 0.1
    assert "Ts = 0.1 s from the scenario file's sample_time" in md.description
    assert ("by default 0.1 s, from the scenario file's sample_time"
            in " ".join((out / "README.md").read_text().split()))
    s = sampled_run(path)
    v = []
    for t, x in zip(s["t"], s["x_meas"], strict=True):
        fmu.setReal([vr["x[1]"], vr["x[2]"]], list(x))
        v.append(fmu.getReal([vr["v"]])[0])
        fmu.doStep(currentCommunicationPoint=t, communicationStepSize=0.1)
    fmu.terminate()
    fmu.freeInstance()
    assert len(v) == 200 and np.array_equal(v, s["v_cmd"])


def test_fmi2reset_restarts_the_controller_and_t0_is_its_time_origin(loop2, tmp_path):
    """fmi2Reset: the controller as freshly instantiated; the parameter t0: the controller's
    time is the simulation time minus t0 (default 0, the simulation time)."""
    from fmpy.fmi1 import FMICallException

    Ts, N, T0 = 1e-3, 500, 1234.5678
    path = export_fmu(loop2.law, tmp_path, reference=loop2.reference, report=False)
    md = read_model_description(str(path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="reset")
    fmu.instantiate()
    xs, outs = [vr["x[1]"], vr["x[2]"]], [vr["v"], vr["u_d"], vr["theta_hat[1]"]]
    K = np.arange(N)
    X = np.column_stack([0.5 * np.sin(K * Ts), 0.5 * np.cos(K * Ts)])

    def run(start, t0=None):
        fmu.setupExperiment(startTime=start)
        fmu.enterInitializationMode()
        if t0 is not None:
            fmu.setReal([vr["t0"]], [t0])
        fmu.exitInitializationMode()
        got = []
        for k in range(N):
            fmu.setReal(xs, list(X[k]))
            got.append(fmu.getReal(outs))
            fmu.doStep(currentCommunicationPoint=start + k * Ts, communicationStepSize=Ts)
        return np.array(got)

    def fresh(times):  # the command of a controller started at 0, at the times it sees
        ctrl = ControllerRuntime(loop2.law, Discretisation(Ts), reference=loop2.reference)
        return np.array([ctrl.step(t, x) for t, x in zip(times, X, strict=True)])

    first = run(0.0)
    assert np.array_equal(first[:, 0], fresh(K * Ts))
    fmu.reset()
    assert np.array_equal(run(0.0), first)  # restarted: the same run again, every output
    fmu.reset()
    shifted = run(T0, t0=T0)  # started later, at its own t = 0: (T0 + k Ts) - T0
    assert fmu.getReal([vr["t0"]]) == [T0]
    with pytest.raises(FMICallException):
        fmu.setReal([vr["t0"]], [0.0])  # fixed: not during the run
    assert np.array_equal(shifted[:, 0], fresh((T0 + K * Ts) - T0))
    fmu.reset()
    clock = run(T0)  # t0 back to its start value 0: the controller sees the simulation time
    assert np.array_equal(clock[:, 0], fresh(T0 + K * Ts))
    assert np.abs(clock[:, 0] - shifted[:, 0]).max() > 1.0
    fmu.terminate()
    fmu.freeInstance()
