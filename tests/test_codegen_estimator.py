"""C export with an estimator inside: measured outputs in, command out, bit for bit with the
stepping controller (the same estimator and step Functions), state in the controller record."""

import re
import shutil
import subprocess
from importlib.resources import files as package_files

import casadi as ca
import numpy as np
import pytest

from rabc import (
    RABC,
    ClosedLoop,
    ControllerRuntime,
    DeadZone,
    DeadZoneModel,
    Delta,
    Discretisation,
    Reference,
    StrictFeedbackSystem,
    export_c,
    simulate_sampled,
)
from rabc.deploy import CFLAGS
from rabc.deploy.observer import deploy_estimator
from rabc.errors import InputError, InputTypeError, ParameterError
from rabc.estimation import Measurement, build_estimator
from rabc.model.plant import Plant
from rabc.study import example2

gcc = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(gcc is None, reason="gcc is not installed")
SOURCES = ["rabc.c", "rabc_step_casadi.c", "rabc_estimate_casadi.c"]


def build(folder, target):
    cmd = [gcc, *CFLAGS.split(), "-o", str(folder / target), f"{target}.c", *SOURCES, "-lm"]
    out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return folder / target


def replay(exe, rows, args=()) -> np.ndarray:
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"
    out = subprocess.run([str(exe), *args], input=text, capture_output=True, text=True,
                         check=True)
    return np.array([[float(v) for v in line.split()] for line in out.stdout.splitlines()])


def assert_bitwise_equal(a, b, what):
    assert a.shape == b.shape, (what, a.shape, b.shape)
    diff = a != b
    assert not diff.any(), (f"{what}: {int(diff.sum())} of {diff.size} entries differ, worst "
                            f"by {float(np.max(np.abs(a - b))):.3g}")


def chain3():
    """A third-order chain, one unknown parameter, a dead-zone with known slopes."""
    system = StrictFeedbackSystem(
        n=3, phi=lambda x, t: [[0.0 * x[0]], [0.0 * x[0]], [ca.sin(x[0])]],
        theta_min=[-1.0], theta_max=[1.0], deadzone=DeadZoneModel.known_slopes(1, 1))
    spec = RABC(k=[3.0, 3.0, 3.0], c=1.0, k_s=1.0, Gamma=0.1, gamma=1.0, M=10.0, eps=0.1,
                delta=Delta(5000.0, 1.0, 1.0), Theta_min=0.0, Theta_max=5.0)
    return spec.synthesize(system), Reference(lambda t: 0.2 * ca.sin(0.5 * t))


CASES = {
    "n2-x1": lambda: (example2.rabc().synthesize(example2.system()), example2.reference(),
                      Measurement(("x1",), 1e-4)),
    "n3-x1": lambda: (*chain3(), Measurement(("x1",), 1e-4)),
    # a second output that is a nonlinear expression of the states: H = ∂h/∂x at x̂⁻
    "n3-expr": lambda: (*chain3(), Measurement(("x1", "y2"), [1e-4, 1e-3], expressions={
        "y2": lambda x: x[1] + 0.2 * ca.sin(x[0])})),
}
#: every state measured: the EKF without the lumped input state (from x1 only it has one)
FULL = {"n2-x1x2": lambda: (example2.rabc().synthesize(example2.system()),
                            example2.reference(), Measurement(("x1", "x2"), 1e-4))}


def loop_of(case):
    """The closed loop of a case: Example 2's, or the chain with a plant near its model."""
    law, ref, meas = (CASES | FULL)[case]()
    if case.startswith("n2"):
        return example2.loop("rabc"), meas
    plant = Plant(law.system, theta=[0.5], deadzone=DeadZone(1.0, 1.0, 0.2, -0.1),
                  x0=[0.1, 0.0, 0.0], constants={})
    return ClosedLoop(plant, law, ref), meas


@needs_gcc
@pytest.mark.parametrize("case", sorted(CASES | FULL))
def test_the_c_step_with_the_ekf_equals_the_python_sampled_loop_bit_for_bit(tmp_path, case):
    """The sampled-data simulation with sensors on x1 and the EKF: its readings replayed
    through the C export give its commands, controller states and estimates to the bit."""
    loop, meas = loop_of(case)
    Ts, n = 1e-3, loop.law.system.n
    res = simulate_sampled(loop, 10.0, Ts=Ts, plant_integrator="rk4", measurement=meas,
                           estimator="ekf", seed=11)
    assert res.success, res.message
    smp, est = res.extra["samples"], res.extra["estimation"]
    dep = deploy_estimator(build_estimator(loop.law.system, meas, Ts), loop.law)
    export_c(loop.law, tmp_path, reference=loop.reference, discretisation=Discretisation(Ts),
             report=False, estimator=dep)
    c_out = replay(build(tmp_path, "replay"), np.column_stack([smp["t"], est["y"]]))
    nxi = loop.law.n_states
    assert c_out.shape == (10_000, 1 + nxi + dep.ns)
    assert_bitwise_equal(c_out[:, 0], smp["v_cmd"], "C command vs the sampled run")
    assert_bitwise_equal(c_out[:, 1:1 + nxi], smp["xi"][1:], "C xi vs the sampled run")
    assert_bitwise_equal(c_out[:, 1 + nxi:1 + nxi + n], est["x_hat"],
                         "C estimate vs the sampled run")


def runtime_rows(ctrl, T, Y, R=None, shift=0.0):
    rows = []
    for k, (t, y) in enumerate(zip(T, Y, strict=True)):
        v = ctrl.step(t + shift, y, None if R is None else R[k])
        rows.append([v, *ctrl.state, *ctrl.estimator_state])
    return np.array(rows)


@needs_gcc
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("inside", [True, False], ids=["reference-inside", "reference-input"])
def test_an_ekf_export_equals_the_stepping_controller_bit_for_bit(tmp_path, case, inside):
    law, ref, meas = CASES[case]()
    n = law.system.n
    Ts = 1e-3
    dep = deploy_estimator(build_estimator(law.system, meas, Ts), law)
    d = Discretisation(Ts, "euler")
    export_c(law, tmp_path, reference=ref if inside else None, discretisation=d,
             report=False, estimator=dep)
    header = (tmp_path / "rabc.h").read_text()
    assert "int rabc_sample(rabc_controller *ctl, double t, const double y[RABC_NY]," in header
    assert f"#define RABC_NS   {dep.ns}" in header and f"#define RABC_NY   {meas.m}" in header
    assert "  double s[RABC_NS];" in header and "  double u;" in header
    assert " *   y[0] = x1" in header
    exe = build(tmp_path, "replay")
    build(tmp_path, "main")
    assert subprocess.run([str(tmp_path / "main")], capture_output=True).returncode == 0
    rng = np.random.default_rng(7)
    T = np.arange(4000) * Ts
    Y = (0.2 * np.sin(0.5 * T) + 1e-4 * rng.standard_normal(T.size))[:, None]
    if meas.m > 1:  # the second output: the chain's x2 + 0.2 sin x3, near 0.1 cos(0.5 t)
        assert " *   y[1] = y2" in header
        Y = np.column_stack([Y, 0.1 * np.cos(0.5 * T) + 1e-3 * rng.standard_normal(T.size)])
    R = None
    if not inside:  # the reference's derivatives, as the caller would pass them
        ts = ca.SX.sym("t")
        fn = ca.Function("r", [ts], [ca.vertcat(*ref.expressions(n, ts))])
        R = np.array(fn.map(T.size)(T[None, :])).T
    rows = np.column_stack([T, Y] + ([] if R is None else [R]))
    c_out = replay(exe, rows)
    ctrl = ControllerRuntime(law, d, reference=ref if inside else None, estimator=dep)
    py = runtime_rows(ctrl, T, Y, R)
    assert c_out.shape == (T.size, 1 + law.n_states + dep.ns)
    assert_bitwise_equal(c_out, py, f"C with the EKF ({case}) vs the stepping controller")
    # the estimate follows the measured output: the EKF runs (not a copy of s0)
    x_hat = py[:, 1 + law.n_states:1 + law.n_states + n]
    assert np.abs(x_hat[-1000:, 0] - Y[-1000:, 0]).max() < 1e-2
    assert np.all(py[1:, -1] == 1.0)  # started after the first sample
    # restarted at a board's clock t0: the same samples as a fresh start
    T0 = 1234.5678
    shifted = replay(exe, np.column_stack([T + T0, Y] + ([] if R is None else [R])),
                     [repr(T0)])
    ctrl.reset(t0=T0)
    assert_bitwise_equal(shifted, runtime_rows(ctrl, T, Y, R, T0),
                         "C after rabc_reset(&ctl, t0) vs the stepping controller")


@needs_gcc
def test_the_estimator_state_is_reset_and_a_failed_sample_changes_nothing(tmp_path):
    law, ref, meas = CASES["n2-x1"]()
    dep = deploy_estimator(build_estimator(law.system, meas, 1e-3), law)
    export_c(law, tmp_path, reference=ref, report=False, estimator=dep)
    (tmp_path / "check.c").write_text(r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "rabc.h"
int main(void) {
  rabc_controller ctl, before;
  rabc_work work;
  double v = 0, y[RABC_NY] = {0.1}, bad[RABC_NY] = {NAN};
  int k, i;
  rabc_reset(&ctl, 0.0);
  for (i = 0; i < RABC_NS; ++i) if (ctl.s[i] != rabc_s0[i]) return 10;
  if (ctl.u != 0.0) return 11;
  for (k = 0; k < 5; ++k)
    if (rabc_sample(&ctl, k * RABC_TS, y, rabc_p_default, RABC_TS, &v, &work)) return 12;
  if (ctl.u != v || ctl.s[RABC_NS - 1] != 1.0) return 13;
  memcpy(&before, &ctl, sizeof ctl);
  if (rabc_sample(&ctl, 5 * RABC_TS, bad, rabc_p_default, RABC_TS, &v, &work)
      != RABC_BAD_INPUT) return 14;
  if (memcmp(&before, &ctl, sizeof ctl) != 0) return 15;
  rabc_reset(&ctl, 0.0);
  for (i = 0; i < RABC_NS; ++i) if (ctl.s[i] != rabc_s0[i]) return 16;
  for (i = 0; i < RABC_NXI; ++i) if (ctl.xi[i] != rabc_xi0[i]) return 17;
  return 0;
}
""")
    exe = build(tmp_path, "check")
    assert subprocess.run([str(exe)]).returncode == 0
    for f in tmp_path.iterdir():  # every template rendered completely
        if f.suffix in (".c", ".h", ".md") and f.name != "check.c":
            assert "${" not in f.read_text(), f.name
    readme = (tmp_path / "README.md").read_text()
    assert "## The estimator inside" in readme and "`y[0]` = `x1`" in readme


@needs_gcc
def test_the_estimator_bench_counts_failed_samples_and_make_check_compiles_every_source(
        tmp_path):
    """bench.c of an export with an estimator times rabc_sample and, as the state-feedback
    bench does, counts the calls that failed and exits 1 then (a sample whose step fails on
    every call: a state limit no state meets); ``make check`` compiles the estimator's source
    too, with the prototype warnings, one command per source."""
    law, ref, meas = CASES["n2-x1"]()
    dep = deploy_estimator(build_estimator(law.system, meas, 1e-3), law)
    export_c(law, tmp_path, reference=ref, report=False, estimator=dep)
    subprocess.run([gcc, *CFLAGS.split(), "-DRABC_XI_MAX=1e-30", "-o", "bench", "bench.c",
                    *SOURCES, "-lm"], cwd=tmp_path, check=True)
    out = subprocess.run([str(tmp_path / "bench")], capture_output=True, text=True)
    assert out.returncode == 1
    calls, failed = int(out.stdout.split()[1]), int(out.stdout.split()[3])
    assert 0.99 * 5 * calls < failed <= 5 * calls
    assert f"bench: {failed} of {5 * calls} timed calls of rabc_sample failed" in out.stderr
    ok = subprocess.run([str(build(tmp_path, "bench"))], capture_output=True, text=True)
    assert ok.returncode == 0 and ok.stdout.split()[3] == "0"
    if shutil.which("make"):
        out = subprocess.run(["make", "check"], cwd=tmp_path, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        lines = [ln for ln in out.stdout.splitlines()
                 if "-Wmissing-prototypes -Wmissing-declarations -Werror" in ln]
        assert sorted(ln.split()[-1] for ln in lines) == sorted(
            [*SOURCES, "main.c", "replay.c", "bench.c"])


def test_a_state_feedback_export_has_no_estimator(tmp_path):
    law = example2.rabc().synthesize(example2.system())
    files = {f.name for f in export_c(law, tmp_path, reference=example2.reference(),
                                      report=False)}
    assert not any("estimate" in f for f in files)
    text = (tmp_path / "rabc.h").read_text() + (tmp_path / "rabc.c").read_text()
    assert not re.search(r"RABC_NY|RABC_NS|_s0|sample_state|estimator|_estimate", text)


def test_an_estimator_for_another_law_or_sample_time_is_refused(tmp_path):
    law, ref, meas = CASES["n2-x1"]()
    law3, _, _ = CASES["n3-x1"]()
    ekf3 = build_estimator(law3.system, meas, 1e-3)
    with pytest.raises(InputError, match="order 3"):
        deploy_estimator(ekf3, law)
    dep = deploy_estimator(build_estimator(law.system, meas, 1e-3), law)
    with pytest.raises(InputError, match="sample time"):
        export_c(law, tmp_path, reference=ref, report=False, estimator=dep,
                 discretisation=Discretisation(2e-3))


EKF_SCENARIO = ('base = "example2.toml"\nname = "encoder-rig"\n[simulation]\nt_final = 5.0\n'
                'sample_time = 1e-3\n[measurement]\noutputs = ["x1"]\nnoise = [1e-4]\n'
                '[estimator]\ntype = "ekf"\n')


@needs_gcc
def test_export_c_of_a_scenario_with_an_ekf_replays_its_sampled_run_bit_for_bit(tmp_path,
                                                                                capsys):
    """`rabc export-c` of a file with [measurement] and [estimator]: the export reads y = x1
    and its replay of the run's readings gives the run's commands, states and estimates."""
    from rabc.cli import main
    from rabc.scenarios import load

    (tmp_path / "example2.toml").write_text(
        (package_files("rabc.scenarios") / "example2.toml").read_text())
    path = tmp_path / "rig.toml"
    path.write_text(EKF_SCENARIO)
    out = tmp_path / "export"
    assert main(["export-c", str(path), "--out", str(out), "--no-report"]) == 0
    capsys.readouterr()
    assert "const double y[RABC_NY]" in (out / "rabc.h").read_text()
    res = load(str(path)).simulate().result
    assert res.success, res.message
    smp, est = res.extra["samples"], res.extra["estimation"]
    c_out = replay(build(out, "replay"), np.column_stack([smp["t"], est["y"]]))
    nxi = smp["xi"].shape[1]
    assert_bitwise_equal(c_out[:, 0], smp["v_cmd"], "C command vs the scenario's run")
    assert_bitwise_equal(c_out[:, 1:1 + nxi], smp["xi"][1:], "C xi vs the scenario's run")
    assert_bitwise_equal(c_out[:, 1 + nxi:3 + nxi], est["x_hat"],
                         "C estimate vs the scenario's run")
    # a one-sample delay is not in the export: refused, named, nothing written
    path.write_text(EKF_SCENARIO.replace("sample_time = 1e-3\n", "sample_time = 1e-3\n"
                                                                 "delay = true\n"))
    assert main(["export-c", str(path), "--out", str(tmp_path / "delayed"),
                 "--no-report"]) == 2
    assert "delay" in capsys.readouterr().err
    assert not (tmp_path / "delayed").exists()


@needs_gcc
def test_a_float_export_with_the_ekf_is_single_precision_and_stays_close(tmp_path):
    law, ref, meas = CASES["n2-x1"]()
    dep = deploy_estimator(build_estimator(law.system, meas, 1e-3), law)
    export_c(law, tmp_path, reference=ref, report=False, real="float", estimator=dep)
    assert "typedef float rabc_real;" in (tmp_path / "rabc_estimate_casadi.h").read_text()
    strict = [*CFLAGS.split(), "-Wdouble-promotion", "-Wfloat-conversion"]
    out = subprocess.run([gcc, *strict, "-o", "replay", "replay.c", *SOURCES, "-lm"],
                         cwd=tmp_path, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    T = np.arange(2000) * 1e-3
    Y = (0.2 * np.sin(0.5 * T))[:, None]
    c_out = replay(tmp_path / "replay", np.column_stack([T, Y]))
    py = runtime_rows(ControllerRuntime(law, reference=ref, estimator=dep), T, Y)
    v_c, v_py = c_out[:, 0], py[:, 0]
    assert not np.array_equal(v_c, v_py)  # single precision: not the double run ...
    assert np.abs(v_c - v_py).max() <= 1e-3 * np.abs(v_py).max()  # ... but close to it


def test_the_stepping_controller_with_an_estimator_refuses_bad_input_in_the_users_terms():
    law, ref, meas = CASES["n2-x1"]()
    dep = deploy_estimator(build_estimator(law.system, meas, 1e-3), law)
    with pytest.raises(InputError, match=r"discretised at the sample time 0\.001 s"):
        ControllerRuntime(law, Discretisation(2e-3), reference=ref, estimator=dep)
    ctrl = ControllerRuntime(law, reference=ref, estimator=dep)
    assert "ekf on x1" in repr(ctrl)
    with pytest.raises(ParameterError, match=r"1 measured output\(s\) \['x1'\], got 2"):
        ctrl.step(0.0, [0.0, 1.0])
    with pytest.raises(InputTypeError, match="y must be 1 real number"):
        ctrl.step(0.0, ["a"])
    assert np.array_equal(ctrl.estimator_state, dep.s0)  # nothing advanced
    with pytest.raises(InputTypeError, match="DeployedEstimator"):
        ControllerRuntime(law, reference=ref, estimator="ekf")
    with pytest.raises(ParameterError, match="no estimator"):
        ControllerRuntime(law, reference=ref).estimator_state = [0.0]


@needs_gcc
def test_the_c_step_with_the_high_gain_observer_equals_the_sampled_loop(tmp_path):
    loop, meas = loop_of("n2-x1")
    Ts = 1e-3
    res = simulate_sampled(loop, 5.0, Ts=Ts, plant_integrator="rk4", measurement=meas,
                           estimator="high-gain", seed=2)
    assert res.success, res.message
    smp, est = res.extra["samples"], res.extra["estimation"]
    dep = deploy_estimator(build_estimator(loop.law.system, meas, Ts, "high-gain"), loop.law)
    assert dep.kind == "high-gain"
    export_c(loop.law, tmp_path, reference=loop.reference, discretisation=Discretisation(Ts),
             report=False, estimator=dep)
    c_out = replay(build(tmp_path, "replay"), np.column_stack([smp["t"], est["y"]]))
    nxi = loop.law.n_states
    assert_bitwise_equal(c_out[:, 0], smp["v_cmd"], "C command (high-gain) vs the sampled run")
    assert_bitwise_equal(c_out[:, 1 + nxi:3 + nxi], est["x_hat"],
                         "C estimate (high-gain) vs the sampled run")
