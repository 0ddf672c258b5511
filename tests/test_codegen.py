"""C export: strict compilation, equality with Python over a full sampled run, no hidden state,
and templates that render completely."""

import re
import shutil
import subprocess
from importlib.resources import files as package_files

import casadi as ca
import numpy as np
import pytest

from rabc import (
    RABC,
    ControllerRuntime,
    DeadZoneModel,
    Delta,
    Discretisation,
    Reference,
    StrictFeedbackSystem,
    export_c,
    simulate_sampled,
)
from rabc.cli import main
from rabc.deploy import CFLAGS
from rabc.deploy.codegen import MAX_STATEMENTS
from rabc.scenarios import load
from rabc.study import example1, example2

gcc = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(gcc is None, reason="gcc is not installed")

FILES = {"rabc_step_casadi.c", "rabc_step_casadi.h", "rabc.h", "rabc.c", "main.c", "replay.c",
         "bench.c", "Makefile", "README.md"}


def build(folder, target):
    srcs = [f"{target}.c", "rabc.c", "rabc_step_casadi.c"]
    cmd = [gcc, *CFLAGS.split(), "-o", str(folder / target), *srcs, "-lm"]
    out = subprocess.run(cmd, cwd=folder, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    return folder / target


def replay(exe, rows) -> np.ndarray:
    """Run the replay program; it prints 17 significant digits, which round-trip a double."""
    return replay_args(exe, rows, [])


def replay_args(exe, rows, args) -> np.ndarray:
    """:func:`replay` with command-line arguments."""
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"
    out = subprocess.run([str(exe), *args], input=text, capture_output=True, text=True,
                         check=True)
    return np.array([[float(v) for v in line.split()] for line in out.stdout.splitlines()])


def assert_bitwise_equal(a, b, what):
    """Bit for bit: the C code and CasADi evaluate the same graph in the same order."""
    assert a.shape == b.shape, (what, a.shape, b.shape)
    diff = a != b
    assert not diff.any(), (f"{what}: {int(diff.sum())} of {diff.size} entries differ, worst "
                            f"by {float(np.max(np.abs(a - b))):.3g}")


@pytest.fixture(scope="module")
def loop2():
    return example2.loop("rabc")


def sampled_scenario(folder, Ts=0.1, method="rk4"):
    """Example 2's plant with gains for a slow digital controller, at ``sample_time = Ts``
    (stable at 10 Hz: the paper's k = [200, 20] is for 1 kHz), over 20 s."""
    text = (package_files("rabc.scenarios") / "example2.toml").read_text()
    for old, new in (('name = "example2"', 'name = "slow-rig"'),
                     ("k = [200.0, 20.0]", "k = [4.0, 2.0]"), ("Gamma = 80.0", "Gamma = 1.0"),
                     ("gamma = [15.0, 7.0]", "gamma = [1.0, 1.0]"), ("M = 50.0", "M = 1.0"),
                     ("t_final = 80.0", f't_final = 20.0\nsample_time = {Ts!r}\n'
                                        f'method = "{method}"')):
        assert old in text, old
        text = text.replace(old, new)
    path = folder / "slow-rig.toml"
    path.write_text(text)
    return path


def sampled_run(path):
    """The scenario's own sampled-data run: its samples (t, x_meas, v_cmd, xi)."""
    res = load(str(path)).simulate().result
    assert res.success, res.message
    return res.extra["samples"]


@needs_gcc
def test_c_step_equals_python_over_a_full_sampled_run_of_example2(loop2, tmp_path):
    export_c(loop2.law, tmp_path, reference=loop2.reference,
             discretisation=Discretisation(Ts=1e-3, method="euler"))
    build(tmp_path, "main")  # the example loop compiles with the strict flags ...
    assert subprocess.run([str(tmp_path / "main")], capture_output=True).returncode == 0
    replay_exe = build(tmp_path, "replay")  # ... and so does the check
    # the full 80 s sampled run (plant by RK4 to keep the test short: the controller's
    # inputs are recorded, and only they matter here)
    res = simulate_sampled(loop2, 80.0, Ts=1e-3, plant_integrator="rk4")
    assert res.success, res.message
    s = res.extra["samples"]
    rows = np.column_stack([s["t"], s["x_meas"]])
    assert rows.shape == (80_000, 3)
    c_out = replay(replay_exe, rows)
    py_run = np.column_stack([s["v_cmd"], s["xi"][1:]])
    ctrl = ControllerRuntime.from_loop(loop2, Discretisation(1e-3, "euler"))
    stepped = []
    for t, x in zip(s["t"], s["x_meas"], strict=True):
        v = ctrl.step(t, x)
        stepped.append([v, *ctrl.state])
    stepped = np.array(stepped)
    assert_bitwise_equal(c_out, stepped, "C vs the Python stepping object")
    assert_bitwise_equal(c_out, py_run, "C vs the sampled run")


@needs_gcc
@pytest.mark.parametrize("Ts", [0.1, 0.01])
def test_the_export_runs_at_the_scenarios_sample_time_bit_for_bit(tmp_path, capsys, Ts):
    """A scenario with sample_time = Ts (and method rk4): the export's Ts and method are the
    file's, and its replay equals the scenario's sampled run and the stepping controller."""
    path = sampled_scenario(tmp_path, Ts)
    out = tmp_path / "export"
    assert main(["export-c", str(path), "--out", str(out), "--no-report"]) == 0
    assert (f"sample time Ts = {Ts:g} s, from the scenario file's sample_time; method rk4"
            in capsys.readouterr().out)
    header, readme = (out / "rabc.h").read_text(), (out / "README.md").read_text()
    assert (f"#define RABC_TS   {Ts!r}  /* sample period of this export (s), from the "
            "scenario file's sample_time */") in header
    assert f"Sample period: RABC_TS = {Ts!r} s, from the scenario file's sample_time." in header
    assert (f"Sample period `Ts` = {Ts!r} s (`RABC_TS`), from the scenario file's "
            "sample_time; method rk4.") in readme.split("## Resources")[1]
    assert "by rk4 with the inputs held" in readme
    s = sampled_run(path)
    assert s["t"].size == round(20.0 / Ts) and s["t"][1] == Ts
    c_out = replay(build(out, "replay"), np.column_stack([s["t"], s["x_meas"]]))
    assert_bitwise_equal(c_out, np.column_stack([s["v_cmd"], s["xi"][1:]]),
                         f"C at Ts = {Ts} vs the scenario's sampled run")
    sc = load(str(path))
    ctrl = ControllerRuntime.from_loop(sc.loop(), sc.sampled.discretisation)
    stepped = np.array([[ctrl.step(t, x), *ctrl.state]
                        for t, x in zip(s["t"], s["x_meas"], strict=True)])
    assert_bitwise_equal(c_out, stepped, f"C at Ts = {Ts} vs the Python stepping object")


@needs_gcc
def test_the_sample_time_option_overrides_the_scenarios(tmp_path, capsys):
    path = sampled_scenario(tmp_path, 0.1, "euler")
    out = tmp_path / "export"
    assert main(["export-c", str(path), "--out", str(out), "--no-report",
                 "--sample-time", "0.05", "--method", "rk4"]) == 0
    assert ("sample time Ts = 0.05 s, from the --sample-time option; method rk4"
            in capsys.readouterr().out)
    header = (out / "rabc.h").read_text()
    assert ("#define RABC_TS   0.05  /* sample period of this export (s), from the "
            "--sample-time option */") in header
    assert "from the --sample-time option; method rk4." in (out / "README.md").read_text()
    sc = load(str(path))
    T = np.arange(100) * 0.05
    X = np.column_stack([0.3 * np.sin(T), 0.3 * np.cos(T)])
    c_out = replay(build(out, "replay"), np.column_stack([T, X]))
    ctrl = ControllerRuntime.from_loop(sc.loop(), Discretisation(0.05, "rk4"))
    py = np.array([[ctrl.step(t, x), *ctrl.state] for t, x in zip(T, X, strict=True)])
    assert_bitwise_equal(c_out, py, "C at the option's Ts vs the Python stepping object")
    # a scenario without sample_time: rabc's default, said so
    assert main(["export-c", "example2", "--out", str(tmp_path / "ex2"), "--no-report"]) == 0
    assert ("sample time Ts = 0.001 s, from rabc's default: the scenario sets no sample_time"
            in capsys.readouterr().out)
    assert "#define RABC_TS   0.001  /* sample period of this export (s), from rabc's default" \
        in (tmp_path / "ex2" / "rabc.h").read_text()


RESET_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include "rabc.h"

#define NIN (1 + RABC_N)
#define MAXROWS 4096

static double rows[MAXROWS][NIN];

/* One run over the rows at the times t + shift, printing v and the state after each sample;
 * returns 1 if a sample failed. */
static int run(rabc_controller *ctl, int nrows, double shift) {
  rabc_work work;
  double v;
  int k, i;
  for (k = 0; k < nrows; ++k) {
    if (rabc_sample(ctl, rows[k][0] + shift, rows[k] + 1, rabc_p_default, RABC_TS, &v, &work))
      return 1;
    printf("%.17g", v);
    for (i = 0; i < RABC_NXI; ++i) printf(" %.17g", ctl->xi[i]);
    printf("\n");
  }
  return 0;
}

/* usage: reset T0 < rows (lines "t x_1 ... x_n"). Three runs of the rows, each after
 * rabc_reset: at t0 = 0, again at t0 = 0 (a restart after a run), and at the times t + T0
 * with the time origin t0 = T0. */
int main(int argc, char **argv) {
  rabc_controller ctl;
  double t0 = argc > 1 ? strtod(argv[1], NULL) : 0.0;
  int n = 0, i;
  while (n < MAXROWS) {
    for (i = 0; i < NIN; ++i)
      if (scanf("%lf", &rows[n][i]) != 1) break;
    if (i < NIN) break;
    ++n;
  }
  rabc_reset(&ctl, 0.0);
  if (run(&ctl, n, 0.0)) return 1;
  rabc_reset(&ctl, 0.0);
  if (run(&ctl, n, 0.0)) return 1;
  rabc_reset(&ctl, t0);
  return run(&ctl, n, t0);
}
"""


@needs_gcc
def test_reset_restarts_the_controller_and_sets_its_time_origin(loop2, tmp_path):
    """rabc_reset(&ctl, t0): the state back to rabc_xi0 and the step at t − t0, so that a
    controller restarted at t0 of the caller's clock runs as a fresh one started at 0."""
    export_c(loop2.law, tmp_path, reference=loop2.reference, report=False)
    header = (tmp_path / "rabc.h").read_text()
    assert "void rabc_reset(rabc_controller *ctl, double t0);" in header
    assert "Time: t is the time since the controller started, in seconds." in header
    assert "delta(t) = delta_a3 / (delta_a1 t^2 + delta_a2)" in header
    readme = (tmp_path / "README.md").read_text()
    assert "## Time and reset" in readme and "`δ(t) = delta_a3 / (delta_a1 t² + delta_a2)`" \
        in readme
    (tmp_path / "reset.c").write_text(RESET_C)
    exe = build(tmp_path, "reset")
    T0 = 1234.5678  # a board clock that reads 20 min when the controller is engaged
    T = np.arange(3000) * 1e-3
    X = np.column_stack([0.5 * np.sin(T), 0.5 * np.cos(T)])
    out = replay_args(exe, np.column_stack([T, X]), [repr(T0)])
    assert out.shape == (3 * 3000, 6)
    first, again, shifted = out[:3000], out[3000:6000], out[6000:]

    def fresh(times):
        ctrl = ControllerRuntime(loop2.law, reference=loop2.reference)
        return np.array([[ctrl.step(t, x), *ctrl.state] for t, x in zip(times, X, strict=True)])

    assert_bitwise_equal(first, fresh(T), "C from rabc_reset(&ctl, 0) vs a fresh start")
    assert_bitwise_equal(again, first, "C restarted with rabc_reset after a run vs the first")
    # the step sees (t + T0) - T0, computed in double as the C code does
    assert_bitwise_equal(shifted, fresh((T + T0) - T0), "C at the time origin T0")
    assert np.abs(shifted - first).max() < 1e-6 * np.abs(first).max()  # t + T0 - T0 ≈ t
    # without the origin the step would see the clock: delta(t) and y_d far from their start
    unshifted = fresh(T + T0)
    assert np.abs(unshifted[:, 0] - shifted[:, 0]).max() > 1.0
    # the Python stepping controller has the same reset
    ctrl = ControllerRuntime(loop2.law, reference=loop2.reference)
    for t, x in zip(T[:100], X, strict=False):
        ctrl.step(t, x)
    ctrl.reset(t0=T0)
    py = np.array([[ctrl.step(t, x), *ctrl.state] for t, x in zip(T + T0, X, strict=True)])
    assert_bitwise_equal(shifted, py, "C vs ControllerRuntime.reset(t0=T0)")
    # replay takes the time origin as its argument
    replayed = replay_args(build(tmp_path, "replay"), np.column_stack([T + T0, X]),
                           [repr(T0)])
    assert_bitwise_equal(replayed, shifted, "replay T0 vs rabc_reset(&ctl, T0)")


@needs_gcc
def test_rk4_export_with_the_reference_as_an_input(loop2, tmp_path):
    export_c(loop2.law, tmp_path, reference=None, discretisation=Discretisation(2e-3, "rk4"),
             report=False)
    replay_exe = build(tmp_path, "replay")
    build(tmp_path, "main")
    res = simulate_sampled(loop2, 10.0, Ts=2e-3, method="rk4", noise=1e-4,
                           plant_integrator="rk4")
    assert res.success, res.message
    s = res.extra["samples"]
    R = np.asarray(loop2.reference.derivatives(2).map(s["t"].size)(s["t"][None, :])).T
    c_out = replay(replay_exe, np.column_stack([s["t"], s["x_meas"], R]))
    py = np.column_stack([s["v_cmd"], s["xi"][1:]])
    assert_bitwise_equal(c_out, py, "C (r as an input) vs the sampled run")
    # no reference: r given per step
    ctrl = ControllerRuntime(loop2.law, Discretisation(2e-3, "rk4"))
    stepped = np.array([[ctrl.step(t, x, yd_derivs=r), *ctrl.state]
                        for t, x, r in zip(s["t"], s["x_meas"], R, strict=True)])
    assert_bitwise_equal(c_out, stepped, "C (r as an input) vs the Python stepping object")


@needs_gcc
def test_example1_exports_and_the_code_keeps_no_state(tmp_path):
    loop1 = example1.loop("rabc")
    files = export_c(loop1.law, tmp_path, reference=loop1.reference, report=False)
    assert {f.name for f in files} == FILES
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


# what make itself expands in the Makefile; nothing else may start with "$" in any file
MAKE_VARIABLES = {"$(CC)", "$(CFLAGS)", "$(CHECKFLAGS)", "$@"}


@pytest.mark.parametrize("inside", [True, False], ids=["reference-inside", "reference-input"])
def test_the_templates_render_completely(loop2, tmp_path, inside):
    export_c(loop2.law, tmp_path, reference=loop2.reference if inside else None,
             discretisation=Discretisation(2e-3, "rk4"), prefix="ctl", title="Example 2 rig",
             report=False)
    names = {f.name for f in tmp_path.iterdir()}
    assert names == {nm.replace("rabc.", "ctl.").replace("rabc_", "ctl_") for nm in FILES}
    text = {nm: (tmp_path / nm).read_text() for nm in names}
    for nm in ("ctl.h", "ctl.c", "main.c", "replay.c", "bench.c", "README.md"):
        assert "$" not in text[nm], (nm, re.findall(r".*\$.*", text[nm])[:3])
    assert set(re.findall(r"\$\(\w+\)|\$\W|\$\w+", text["Makefile"])) == MAKE_VARIABLES
    make = text["Makefile"]
    assert f"CFLAGS ?= {CFLAGS}\n" in make
    assert "-o $@ main.c ctl.c ctl_step_casadi.c -lm" in make
    assert "-o $@ replay.c ctl.c ctl_step_casadi.c -lm" in make
    assert "-o $@ bench.c ctl.c ctl_step_casadi.c -lm" in make
    readme = text["README.md"]
    assert readme.startswith("# Example 2 rig: C export of the rabc controller step\n")
    assert "`CTL_TS = 0.002`" in readme and "by rk4 with the inputs held" in readme
    for i, nm in enumerate(loop2.law.state_names):  # one row per state and parameter
        assert f"| {i} | `{nm}` |" in readme
    for nm in loop2.law.params.names:
        assert f"| `{nm}` |" in readme
    call = "ctl_step(t, x, xi, ctl_p_default" if inside else "ctl_step(t, x, xi, r, ctl_p_default"
    assert call in readme
    columns = "`t x_1 … x_n`" if inside else "`t x_1 … x_n r_0 … r_n`"
    assert f"`replay [t0]` reads lines {columns} from stdin" in readme
    sample = ("ctl_sample(&ctl, t, x, ctl_p_default" if inside
              else "ctl_sample(&ctl, t, x, r, ctl_p_default")
    assert sample in readme and "ctl_reset(&ctl, t0);" in readme
    assert ("Sample period `Ts` = 0.002 s (`CTL_TS`), from the discretisation given to the "
            "export; method rk4.") in readme
    header = text["ctl.h"]
    assert ("#define CTL_TS   0.002  /* sample period of this export (s), from the "
            "discretisation given to the export */") in header
    assert ("int ctl_sample(ctl_controller *ctl, double t, const double x[CTL_N],\n"
            f"    {'' if inside else 'const double r[CTL_NR], '}const double p[CTL_NP], "
            "double Ts, double *v, ctl_work *work);") in header
    assert f"#define CTL_REFERENCE_INSIDE {int(inside)}" in header
    assert "#define CTL_NXI  5" in header and "#define CTL_NP   27" in header
    assert ("const double r[CTL_NR]" in header) is not inside
    main_c, replay_c = text["main.c"], text["replay.c"]
    assert ("read_reference(t, r);" in main_c) is not inside
    assert ("#define NIN (1 + CTL_N + 0)" if inside else "#define NIN (1 + CTL_N + 3)") in replay_c
    assert ("rin + 1 + CTL_N, ctl_p_default" in replay_c) is not inside
    if gcc:
        build_all = [gcc, *CFLAGS.split(), "-o", "replay", "replay.c", "ctl.c",
                     "ctl_step_casadi.c", "-lm"]
        out = subprocess.run(build_all, cwd=tmp_path, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr


def test_a_non_empty_folder_is_refused_unless_forced(loop2, tmp_path):
    (tmp_path / "notes.txt").write_text("keep me")
    with pytest.raises(ValueError, match=r"exists and is not empty.*force=True"):
        export_c(loop2.law, tmp_path, reference=loop2.reference)
    export_c(loop2.law, tmp_path, reference=loop2.reference, force=True, report=False)
    assert (tmp_path / "notes.txt").read_text() == "keep me"
    assert (tmp_path / "rabc.h").exists()
    with pytest.raises(ValueError, match="Ts must be > 0"):
        export_c(loop2.law, tmp_path / "x", discretisation=Discretisation(Ts=0.0))
    with pytest.raises(ValueError, match="prefix must be a C identifier"):
        export_c(loop2.law, tmp_path / "y", prefix="1abc")
    assert not (tmp_path / "x").exists()
    with pytest.raises(TypeError, match="law must be a ControllerLaw"):
        export_c(loop2, tmp_path / "z")


def test_export_c_command(tmp_path, capsys):
    out = tmp_path / "ctrl"
    assert main(["export-c", "example2", "--out", str(out)]) == 0
    assert "wrote 9 files" in capsys.readouterr().out
    assert main(["export-c", "example2", "--out", str(out)]) == 2
    err = capsys.readouterr().err  # in the command line's spelling
    assert "exists and is not empty" in err and "give --force" in err and "=True" not in err
    assert main(["export-c", "example2", "--out", str(out), "--force", "--method", "rk4",
                 "--prefix", "ctl", "--no-report"]) == 0
    assert "int ctl_step(" in (out / "ctl.h").read_text()
    assert main(["export-c", "example2", "--out", str(tmp_path / "z"),
                 "--sample-time", "-1"]) == 2
    assert "--sample-time must be > 0" in capsys.readouterr().err
    assert main(["export-c", "no-such-scenario.toml", "--out", str(tmp_path / "w")]) == 2
    err = capsys.readouterr().err
    assert "'no-such-scenario.toml' not found" in err and "example2" in err
    assert not (tmp_path / "w").exists()


@needs_gcc
def test_a_float_export_is_single_precision_throughout_and_stays_close(loop2, tmp_path):
    export_c(loop2.law, tmp_path / "f", reference=loop2.reference, real="float", report=False)
    export_c(loop2.law, tmp_path / "d", reference=loop2.reference, report=False)
    strict = [*CFLAGS.split(), "-Wdouble-promotion", "-Wfloat-conversion"]
    for src in ("rabc.c", "rabc_step_casadi.c", "main.c", "replay.c", "bench.c"):
        out = subprocess.run([gcc, *strict, "-c", src], cwd=tmp_path / "f",
                             capture_output=True, text=True)
        assert out.returncode == 0, (src, out.stderr[:2000])  # no value becomes a double
    header = (tmp_path / "f" / "rabc.h").read_text()
    assert "float *v, float xi_next[RABC_NXI]" in header
    assert "double" not in (tmp_path / "f" / "rabc_step_casadi.c").read_text().split(
        "casadi_f0")[-1]
    res = simulate_sampled(loop2, 5.0, Ts=1e-3, plant_integrator="rk4")
    s = res.extra["samples"]
    rows = np.column_stack([s["t"], s["x_meas"]])
    single = replay(build(tmp_path / "f", "replay"), rows)
    double = replay(build(tmp_path / "d", "replay"), rows)
    assert np.isfinite(single).all()
    # the same inputs: v agrees to single precision's resolution of the law
    dv = np.abs(single[:, 0] - double[:, 0])
    assert np.median(dv) < 1e-4 * np.abs(double[:, 0]).max()
    assert np.array_equal(double[:, 0], s["v_cmd"])  # the double export is the run's


@needs_gcc
def test_the_readme_reports_the_measured_resources(loop2, tmp_path):
    export_c(loop2.law, tmp_path, reference=loop2.reference)
    readme = (tmp_path / "README.md").read_text()
    section = readme.split("## Resources")[1]
    step = re.search(r"\| one step \| ([\d.e+-]+) µs", section)
    assert step and 0 < float(step.group(1)) < 1e3
    assert re.search(r"\| compiling the step \| [\d.]+ s, peak \d+ MB", section)
    assert ".data 0 bytes, .bss 0 bytes" in section or "Static memory not measured" in section
    frames = re.search(r"largest frame (\d+) bytes", section)
    assert frames and int(frames.group(1)) > 0
    header = (tmp_path / "rabc.h").read_text()
    sz_w = int(re.search(r"#define RABC_SZ_W\s+(\d+)", header).group(1))
    sz_iw = int(re.search(r"#define RABC_SZ_IW\s+(\d+)", header).group(1))
    assert f"(`work`) | {8 * sz_w + 4 * sz_iw} bytes |" in section  # doubles and ints


def chain_law(n):
    """An n-th order chain, one unknown parameter per step (a law of several thousand
    instructions at n = 4, so that its body is cut into parts)."""
    system = StrictFeedbackSystem(
        n=n, phi=lambda x, t: [[ca.sin(x[i]) if j == i else 0.0 * x[0] for j in range(n)]
                               for i in range(n)],
        theta_min=[-1.0] * n, theta_max=[1.0] * n, deadzone=DeadZoneModel.known_slopes(1, 1))
    spec = RABC(k=1.0, c=1.0, k_s=1.0, Gamma=0.01, gamma=1.0, M=10.0, eps=0.1,
                delta=Delta(5000.0, 1.0, 1.0), Theta_min=0.0, Theta_max=5.0)
    return spec.synthesize(system)


@needs_gcc
def test_long_generated_functions_are_cut_into_parts_with_the_same_result(tmp_path):
    law = chain_law(4)
    ref = Reference(lambda t: 0.2 * ca.sin(0.5 * t))
    export_c(law, tmp_path, reference=ref, report=False)
    src = (tmp_path / "rabc_step_casadi.c").read_text()
    parts = re.findall(r"^static void (rabc_step_casadi_f0_part\d+)\(", src, re.M)
    assert len(parts) >= 3
    body = src.split("static int rabc_step_casadi_f0(")[1]
    assert all(f"  {p}(arg, res, w);" in body for p in parts)
    for chunk in src.split("static void ")[1:]:  # each part: at most MAX_STATEMENTS statements
        part = chunk.split("\n}")[0].split("\n")[1:]
        assert len([ln for ln in part if ln.endswith(";") and "(void)" not in ln]) <= \
            MAX_STATEMENTS
    rng = np.random.default_rng(3)
    T = np.arange(2000) * 1e-3
    X = 0.1 * np.sin(np.outer(T, [1.0, 1.3, 0.7, 2.0])) + 1e-3 * rng.standard_normal((2000, 4))
    c_out = replay(build(tmp_path, "replay"), np.column_stack([T, X]))
    ctrl = ControllerRuntime(law, reference=ref)
    py = np.array([[ctrl.step(t, x), *ctrl.state] for t, x in zip(T, X, strict=True)])
    assert_bitwise_equal(c_out, py, "cut C vs the Python stepping object")


def failing_compiler(folder) -> str:
    """A "compiler" that answers ``--version`` (so it is found) and fails on every source."""
    cc = folder / "failcc"
    cc.write_text('#!/bin/sh\ncase " $* " in *" --version "*) echo "failcc 1.0"; exit 0;; '
                  'esac\necho "failcc: cannot compile" >&2\nexit 1\n')
    cc.chmod(0o755)
    return str(cc)


def test_an_export_whose_compiler_fails_is_still_written_and_says_so(loop2, tmp_path,
                                                                     monkeypatch):
    monkeypatch.setenv("CC", failing_compiler(tmp_path))
    out = tmp_path / "export"
    files = export_c(loop2.law, out, reference=loop2.reference)
    assert {f.name for f in files} == FILES
    section = (out / "README.md").read_text().split("## Resources")[1]
    assert "Measuring stopped where `failcc` or the benchmark failed" in section
    assert "| one step |" not in section and "| C source of the step |" in section


BAD_VALUES_C = r"""
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "rabc.h"

#define SENTINEL 12345.0

static rabc_work work;

/* One call with the given values; prints the code, whether the outputs were left alone, and
 * the code and v of a following call with finite values. */
static void check(const char *name, double t, const double *x, const double *xi,
                  const double *p, double Ts) {
  double v = SENTINEL, xi_next[RABC_NXI], x0[RABC_N], v2 = SENTINEL, xi2[RABC_NXI];
  int i, code, untouched = 1, code2;
  for (i = 0; i < RABC_NXI; ++i) xi_next[i] = SENTINEL;
  code = rabc_step(t, x, xi, p, Ts, &v, xi_next, &work);
  if (code != RABC_OK) {
    untouched = v == SENTINEL;
    for (i = 0; i < RABC_NXI; ++i) untouched = untouched && xi_next[i] == SENTINEL;
  }
  for (i = 0; i < RABC_N; ++i) x0[i] = 0.01 * (i + 1);
  code2 = rabc_step(0.5, x0, rabc_xi0, rabc_p_default, RABC_TS, &v2, xi2, &work);
  printf("%s %d %d %d %d\n", name, code, untouched, code2, isfinite(v2) ? 1 : 0);
}

int main(void) {
  double x[RABC_N], xi[RABC_NXI], p[RABC_NP], v, xi_next[RABC_NXI];
  const double bad[] = {NAN, INFINITY, -INFINITY, 1e300, -1e300, 1e30};
  const char *names[] = {"nan", "inf", "-inf", "1e300", "-1e300", "1e30"};
  unsigned long seed = 12345;
  int b, i, k, ok = 0, refused = 0, wrong = 0;
  for (b = 0; b < 6; ++b) {
    char name[64];
    for (i = 0; i < RABC_N; ++i) x[i] = 0.01;
    memcpy(xi, rabc_xi0, sizeof xi);
    memcpy(p, rabc_p_default, sizeof p);
    x[0] = bad[b]; snprintf(name, sizeof name, "x=%s", names[b]);
    check(name, 0.5, x, xi, p, RABC_TS);
    x[0] = 0.01; xi[0] = bad[b]; snprintf(name, sizeof name, "xi=%s", names[b]);
    check(name, 0.5, x, xi, p, RABC_TS);
    xi[0] = rabc_xi0[0]; p[0] = bad[b]; snprintf(name, sizeof name, "p=%s", names[b]);
    check(name, 0.5, x, xi, p, RABC_TS);
    p[0] = rabc_p_default[0]; snprintf(name, sizeof name, "t=%s", names[b]);
    check(name, bad[b], x, xi, p, RABC_TS);
    snprintf(name, sizeof name, "Ts=%s", names[b]);
    check(name, 0.5, x, xi, p, bad[b]);
  }
  for (i = 0; i < RABC_N; ++i) x[i] = 0.01;
  check("Ts=0", 0.5, x, rabc_xi0, rabc_p_default, 0.0);
  check("Ts=-1e-3", 0.5, x, rabc_xi0, rabc_p_default, -1e-3);
  /* fuzzed steps: finite values of every magnitude; a step either succeeds with a finite
   * command and a next state within RABC_XI_MAX, or is refused without writing */
  for (k = 0; k < 20000; ++k) {
    int code, written = 1;
    for (i = 0; i < RABC_N + RABC_NXI; ++i) {
      double u, w, sign;
      seed = seed * 6364136223846793005UL + 1442695040888963407UL;
      u = (double)(seed >> 11) / 9007199254740992.0;
      seed = seed * 6364136223846793005UL + 1442695040888963407UL;
      w = (double)(seed >> 11) / 9007199254740992.0;
      sign = (seed >> 7) & 1 ? 1.0 : -1.0;
      /* measurements mostly of the loop's size, a quarter of any magnitude up to 1e307;
       * controller states near their start */
      if (i < RABC_N) x[i] = sign * pow(10.0, w < 0.75 ? -3.0 + 6.0 * u : -3.0 + 310.0 * u);
      else xi[i - RABC_N] = rabc_xi0[i - RABC_N] + sign * pow(10.0, -3.0 + 4.0 * u);
    }
    v = SENTINEL;
    for (i = 0; i < RABC_NXI; ++i) xi_next[i] = SENTINEL;
    code = rabc_step(0.5, x, xi, rabc_p_default, RABC_TS, &v, xi_next, &work);
    if (code == RABC_OK) {
      ok++;
      if (!isfinite(v)) wrong++;
      for (i = 0; i < RABC_NXI; ++i) if (!(fabs(xi_next[i]) <= RABC_XI_MAX)) wrong++;
    } else {
      refused++;
      written = v != SENTINEL;
      for (i = 0; i < RABC_NXI; ++i) written = written || xi_next[i] != SENTINEL;
      if (written) wrong++;
    }
  }
  printf("fuzz %d %d %d\n", ok, refused, wrong);
  return 0;
}
"""


@needs_gcc
def test_the_c_step_refuses_bad_values_and_writes_nothing(loop2, tmp_path):
    export_c(loop2.law, tmp_path, reference=loop2.reference, report=False)
    (tmp_path / "bad.c").write_text(BAD_VALUES_C)
    out = subprocess.run([str(build(tmp_path, "bad"))], capture_output=True, text=True,
                         check=True).stdout.splitlines()
    codes = {line.split()[0]: [int(v) for v in line.split()[1:]] for line in out}
    fuzz = codes.pop("fuzz")
    expected = {"x": 1, "xi": 1, "t": 1, "p": 2, "Ts": 2}  # RABC_BAD_INPUT, _BAD_PARAMETER
    for name, (code, untouched, code_after, finite_after) in codes.items():
        what, value = name.split("=")
        if value in ("nan", "inf", "-inf") or (what == "Ts" and float(value) <= 0):
            assert code == expected[what], name
        else:  # huge but finite: a step that overflows is refused as non-finite
            assert code in (0, 3), name
        if code != 0:
            assert untouched == 1, f"{name}: the step wrote its outputs although it failed"
        assert (code_after, finite_after) == (0, 1), f"after {name}: no finite step"
    assert codes["t=1e300"][0] == 3  # (the derivatives of the reference overflow there)
    assert codes["x=1e300"][0] == 3  # (eta_hat, which has no projection set, would be -1e301)
    ok, refused, wrong = fuzz
    print(f"fuzzed steps: {ok} succeeded with finite results, {refused} refused")
    assert wrong == 0 and ok + refused == 20000 and ok > 0 and refused > 0
