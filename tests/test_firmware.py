"""The C export as firmware receives it: two exports in one image, clean headers, pinned
floating-point contraction, the checks at export (stability at Ts, float fidelity), bench's
failures, a bounded reference phase, and replays on other targets (aarch64 and armhf under
qemu-user, a Cortex-M4F build) where their tools are installed."""

import re
import shutil
import subprocess
import warnings
from pathlib import Path

import numpy as np
import pytest
from test_codegen import assert_bitwise_equal, build, replay, replay_args

from rabc import CFRABC, ControllerRuntime, Discretisation, export_c, simulate_sampled
from rabc.cli import main
from rabc.deploy import CFLAGS
from rabc.deploy.checks import FLOAT_TOLERANCE, ExportCheckWarning
from rabc.deploy.context import CHECKFLAGS
from rabc.errors import InputError, ParameterError
from rabc.study import example2

gcc = shutil.which("gcc")
needs_gcc = pytest.mark.skipif(gcc is None, reason="gcc is not installed")

#: armhf (glibc's libm for 32-bit ARM) against x86-64: sin/cos/exp/atan may differ by one ulp,
#: which the adaptation laws carry on; the replay is held to this relative tolerance
#: (measured: 2.3e-12 of max(1, |value|) over Example 2's 20 s run).
ARMHF_RTOL = 1e-9


@pytest.fixture(scope="module")
def loop2():
    return example2.loop("rabc")


@pytest.fixture(scope="module")
def run2(loop2):
    """Example 2's sampled run at 1 ms over 20 s (the plant by RK4): its samples."""
    res = simulate_sampled(loop2, 20.0, Ts=1e-3, plant_integrator="rk4")
    assert res.success, res.message
    return res.extra["samples"]


def rows_of(s):
    return np.column_stack([s["t"], s["x_meas"]])


def python_run(s):
    return np.column_stack([s["v_cmd"], s["xi"][1:]])


TWO_C = r"""
#include <stdio.h>
#include <stdlib.h>
#include "rabc.h"
#include "ctl.h"

int main(int argc, char **argv) {
  double in[1 + RABC_N];
  float fx[RABC_N], fv;
  double v;
  rabc_controller f;
  ctl_controller d;
  rabc_work fwork;
  ctl_work dwork;
  int i;
  (void)argv;
  if (argc > 1) { printf("%zu %zu\n", sizeof(rabc_work), sizeof(ctl_work)); return 0; }
  rabc_reset(&f, 0.0f);
  ctl_reset(&d, 0.0);
  for (;;) {
    for (i = 0; i < 1 + RABC_N; ++i)
      if (scanf("%lf", &in[i]) != 1) return i == 0 ? 0 : 2;
    for (i = 0; i < RABC_N; ++i) fx[i] = (float)in[1 + i];
    if (rabc_sample(&f, (float)in[0], fx, rabc_p_default, RABC_TS, &fv, &fwork)) return 1;
    if (ctl_sample(&d, in[0], in + 1, ctl_p_default, CTL_TS, &v, &dwork)) return 1;
    printf("%.17g", (double)fv);
    for (i = 0; i < RABC_NXI; ++i) printf(" %.17g", (double)f.xi[i]);
    printf(" %.17g", v);
    for (i = 0; i < CTL_NXI; ++i) printf(" %.17g", d.xi[i]);
    printf("\n");
  }
}
"""

ONE_C = r"""
#include <stdio.h>
#include "{P}.h"
int main(void) {{ printf("%zu\n", sizeof({P}_work)); return 0; }}
"""


@needs_gcc
def test_two_exports_of_either_precision_in_one_program(loop2, run2, tmp_path):
    """A float export (prefix rabc) and a double one (prefix ctl) in one translation unit and
    one image: each work struct is the size it has with its header alone, and both controllers
    replay as they do built alone."""
    f, d, both = tmp_path / "f", tmp_path / "d", tmp_path / "both"
    export_c(loop2.law, f, reference=loop2.reference, real="float", report=False)
    export_c(loop2.law, d, reference=loop2.reference, prefix="ctl", report=False)
    for hdr in (f / "rabc.h", f / "rabc_step_casadi.h", d / "ctl.h", d / "ctl_step_casadi.h"):
        text = hdr.read_text()
        assert not re.search(r"\bcasadi_|\bCASADI", text), hdr.name  # CasADi's own names
        # every macro the header defines carries the export's prefix
        pre = "RABC" if hdr.parent == f else "CTL"
        for name in re.findall(r"^\s*#\s*define\s+(\w+)", text, re.M):
            assert name.upper().startswith(pre + "_"), (hdr.name, name)
        guard = re.search(r"^#ifndef (\w+_H)\n#define \1\n", text, re.M)
        assert guard and text.rstrip().endswith(f"#endif /* {guard.group(1)} */"), hdr.name
    (both / "two.c").parent.mkdir()
    (both / "two.c").write_text(TWO_C)
    srcs = [str(f / "rabc.c"), str(f / "rabc_step_casadi.c"), str(d / "ctl.c"),
            str(d / "ctl_step_casadi.c")]
    out = subprocess.run([gcc, *CFLAGS.split(), "-Wpedantic", f"-I{f}", f"-I{d}", "-o",
                          str(both / "two"), str(both / "two.c"), *srcs, "-lm"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    together = subprocess.run([str(both / "two"), "sizes"], capture_output=True, text=True,
                              check=True).stdout.split()
    alone = []
    for folder, P in ((f, "rabc"), (d, "ctl")):
        (folder / "one.c").write_text(ONE_C.format(P=P))
        alone.append(subprocess.run([str(build_one(folder)), ], capture_output=True, text=True,
                                    check=True).stdout.strip())
    assert together == alone, (together, alone)
    assert int(alone[0]) < int(alone[1])  # float and double work structs do differ
    rows = rows_of(run2)[:5000]
    out = replay(both / "two", rows)
    nxi = loop2.law.n_states
    float_alone = replay(build(f, "replay"), rows)
    assert_bitwise_equal(out[:, :1 + nxi], float_alone, "float export in the two-export image")
    assert_bitwise_equal(out[:, 1 + nxi:], python_run(run2)[:5000],
                         "double export in the two-export image vs the Python run")


def build_one(folder):
    cmd = [gcc, *CFLAGS.split(), "-o", "one", "one.c"]
    subprocess.run(cmd, cwd=folder, check=True)
    return folder / "one"


@needs_gcc
@pytest.mark.parametrize("real", ["double", "float"])
def test_every_source_has_its_prototypes_and_make_check_passes(loop2, tmp_path, real):
    """0 warnings with -Wmissing-prototypes -Wmissing-declarations (and -Wpedantic) on every
    generated file; internal functions are static; ``make check`` builds with those flags."""
    export_c(loop2.law, tmp_path, reference=loop2.reference, real=real, prefix="ctl",
             report=False)
    src = (tmp_path / "ctl_step_casadi.c").read_text()
    assert '#include "ctl_step_casadi.h"' in src and '#include "ctl.h"' in \
        (tmp_path / "ctl.c").read_text()
    assert not re.search(r"\bcasadi_|\bCASADI", src)
    assert re.search(r"^static ctl_real ctl_step_casadi_sq\(", src, re.M)
    for name in ("ctl.c", "ctl_step_casadi.c", "main.c", "replay.c", "bench.c"):
        out = subprocess.run([gcc, *CFLAGS.split(), *CHECKFLAGS.split(), "-Wpedantic", "-c",
                              "-o", "/dev/null", name], cwd=tmp_path, capture_output=True,
                             text=True)
        assert out.returncode == 0 and out.stderr == "", (name, out.stderr[:2000])
    make = (tmp_path / "Makefile").read_text()
    assert "-ffp-contract=off" in make and "FMA" in make
    if shutil.which("make"):
        out = subprocess.run(["make", "check"], cwd=tmp_path, capture_output=True, text=True)
        assert out.returncode == 0, out.stderr
        assert out.stdout.count("-Wmissing-prototypes -Wmissing-declarations -Werror") == 5


def has_fma() -> bool:
    try:
        return " fma " in Path("/proc/cpuinfo").read_text().replace("\n", " ")
    except OSError:
        return False


@needs_gcc
@pytest.mark.skipif(not has_fma(), reason="the CPU has no FMA instructions")
def test_fp_contraction_is_pinned(loop2, run2, tmp_path):
    """GCC's GNU mode with FMA fuses multiply-adds (the command changes); the export's flags
    keep it off, so the build equals the Python run (x86-64 with FMA instructions)."""
    export_c(loop2.law, tmp_path, reference=loop2.reference, report=False)
    assert "-ffp-contract=off" in CFLAGS.split()
    rows = rows_of(run2)[:3000]
    srcs = ["replay.c", "rabc.c", "rabc_step_casadi.c"]

    def run_with(flags, exe):
        out = subprocess.run([gcc, *flags, "-o", exe, *srcs, "-lm"], cwd=tmp_path,
                             capture_output=True, text=True)
        if out.returncode != 0:
            pytest.skip(f"gcc cannot build with {flags}: {out.stderr[:200]}")
        return replay(tmp_path / exe, rows)

    pinned = run_with(["-std=gnu99", "-O2", "-mfma", "-ffp-contract=off"], "pinned")
    assert_bitwise_equal(pinned, python_run(run2)[:3000], "GNU mode with FMA, contraction off")
    fused = run_with(["-std=gnu99", "-O2", "-mfma"], "fused")
    assert not np.array_equal(fused, pinned)  # what the pin prevents


def cf8(**changes):
    from benchmarks.designs.cf_rabc import SHARED
    from benchmarks.scaling.chain import chain_loop, chain_spec, chain_system

    base = chain_spec()
    spec = CFRABC(**{k: getattr(base, k) for k in SHARED}, **changes)
    return chain_loop(8, spec.synthesize(chain_system(8)))


def test_an_export_whose_sampled_loop_diverges_is_refused_with_the_state_and_time(tmp_path):
    """CF-RABC at n = 8, its filters at rest, at the default 1 ms: the sampled loop leaves the
    state bound within 10 ms; the export says which state and when, and writes nothing
    unless forced (then it warns and the README says so)."""
    loop = cf8(filter_start="rest")
    kw = dict(reference=loop.reference, xi0=loop.initial_state()[8:], report=False, loop=loop)
    with pytest.raises(InputError, match=r"sampled loop at Ts = 0\.001 s diverges.*state "
                                         r"(\S+) left the bound ±1e\+08 .*at t = 0\.00\d s"):
        export_c(loop.law, tmp_path / "x", **kw)
    assert not (tmp_path / "x").exists()
    # the same divergence in the Python sampled run itself (the reference the check reports)
    res = simulate_sampled(loop, 0.05, Ts=1e-3, plant_integrator="rk4", compiled=False)
    assert not res.success and "left the bound" in res.message
    with pytest.warns(ExportCheckWarning, match="diverges: state"):
        export_c(loop.law, tmp_path / "y", force=True, **kw)
    checks = (tmp_path / "y" / "README.md").read_text().split("## Checks at export")[1]
    assert "stability: **diverges**" in checks and res.message.split(";")[0] in checks


def test_the_command_refuses_a_diverging_export_unless_forced(tmp_path, capsys):
    """Example 2's paper gains (k = [200, 20], for 1 kHz) at Ts = 50 ms: exit 2, the state and
    the time named, nothing written; with --force written, with a warning."""
    out = tmp_path / "slow"
    assert main(["export-c", "example2", "--sample-time", "0.05", "--out", str(out),
                 "--no-report"]) == 2
    err = capsys.readouterr().err
    assert re.search(r"sampled loop at Ts = 0\.05 s diverges \(checked over 5 s\): state x2 "
                     r"left the bound ±1e\+08 \(value \S+\) at t = 0\.7 s", err), err
    assert "--force writes it anyway" in err and "=True" not in err
    assert not out.exists()
    assert main(["export-c", "example2", "--sample-time", "0.05", "--out", str(out),
                 "--no-report", "--force"]) == 0
    assert "rabc export-c: warning: the sampled loop at Ts = 0.05 s diverges: state x2" in \
        capsys.readouterr().err
    assert "stability: **diverges**" in (out / "README.md").read_text()


def test_a_float_export_reports_its_command_difference_from_double(tmp_path):
    """CF-RABC at n = 8 with filter limits (stable at 1 ms): in float the command departs
    from double by more than the run's largest |v|; the export warns, says what to do, and the
    README gives the figure, which equals the difference measured here from the written files."""
    loop = cf8(xc_max=2.0, xc_dot_max=10.0)
    xi0 = loop.initial_state()[8:]
    with pytest.warns(ExportCheckWarning, match=r"float step's command differs from double by "
                                                r"up to .*--real double.*rescale"):
        export_c(loop.law, tmp_path, reference=loop.reference, xi0=xi0, real="float",
                 report=False, loop=loop)
    checks = (tmp_path / "README.md").read_text().split("## Checks at export")[1]
    m = re.search(r"differs from the double command by at most ([\d.e+-]+) \(([\d.e+-]+) % of "
                  r"the largest \|v\|\), above", checks)
    assert m, checks
    if gcc:  # an independent replay of the same run through the written float step
        res = simulate_sampled(loop, 1.0, Ts=1e-3, xi0=xi0, plant_integrator="rk4",
                               compiled=False)
        s = res.extra["samples"]
        v = replay(build(tmp_path, "replay"), rows_of(s))[:, 0]
        dv = float(np.max(np.abs(v - s["v_cmd"])))
        assert f"{dv:.3g}" == m.group(1)
        assert dv > 100 * FLOAT_TOLERANCE * np.max(np.abs(s["v_cmd"]))


@needs_gcc
def test_example2_in_float_is_within_the_tolerance_and_the_cli_reports_the_checks(tmp_path,
                                                                                  capsys):
    out = tmp_path / "f"
    with warnings.catch_warnings():
        warnings.simplefilter("error", ExportCheckWarning)
        assert main(["export-c", "example2", "--out", str(out), "--real", "float",
                     "--no-report"]) == 0
    assert "running the sampled loop over 1 s to check the export" in capsys.readouterr().out
    checks = (out / "README.md").read_text().split("## Checks at export")[1]
    m = re.search(r"by at most ([\d.e+-]+) \(([\d.e+-]+) % of the largest \|v\|\), within", checks)
    assert m and 0 < float(m.group(2)) < 100 * FLOAT_TOLERANCE, checks
    assert "stability: bounded over the horizon" in checks


@needs_gcc
def test_bench_counts_failed_steps_and_the_report_says_so(loop2, tmp_path, monkeypatch):
    """A step that fails on every call (a state limit no state meets): bench exits 1 and
    says how many calls failed; the README reports that instead of a step time."""
    export_c(loop2.law, tmp_path, reference=loop2.reference, report=False)
    subprocess.run([gcc, *CFLAGS.split(), "-DRABC_XI_MAX=1e-30", "-o", "bench", "bench.c",
                    "rabc.c", "rabc_step_casadi.c", "-lm"], cwd=tmp_path, check=True)
    out = subprocess.run([str(tmp_path / "bench")], capture_output=True, text=True)
    assert out.returncode == 1
    calls, failed = int(out.stdout.split()[1]), int(out.stdout.split()[3])
    assert 0.99 * 5 * calls < failed <= 5 * calls  # (a step from a zero state may pass)
    assert f"bench: {failed} of {5 * calls} timed calls of rabc_step failed" in out.stderr
    ok = subprocess.run([str(build(tmp_path, "bench"))], capture_output=True, text=True)
    assert ok.returncode == 0 and ok.stdout.split()[3] == "0"
    from rabc.deploy import resources
    monkeypatch.setattr(resources, "CFLAGS", CFLAGS + " -DRABC_XI_MAX=1e-30")
    export_c(loop2.law, tmp_path / "r", reference=loop2.reference)
    section = (tmp_path / "r" / "README.md").read_text().split("## Resources")[1]
    assert "| one step |" not in section
    assert re.search(r"One step's time not reported: \d+ of \d+ timed calls of rabc_step "
                     r"failed", section), section


TAU = 6.283185307179586


@needs_gcc
def test_a_reference_period_bounds_the_phase_and_keeps_the_start_bit_identical(loop2, run2,
                                                                               tmp_path):
    """Example 2's reference repeats with 2π once its start-up 1 − exp(−0.01 t³) has ended
    (from t = 6π): with --reference-period the step is the plain one to the last bit before,
    and at t ≈ 1e5 s it computes the reference at the bounded phase."""
    export_c(loop2.law, tmp_path, reference=loop2.reference, reference_period=TAU,
             report=False)
    header = (tmp_path / "rabc.h").read_text()
    start = 3 * TAU
    assert f"until t = {start!r} s" in header and "fmod(t - " in header
    c_out = replay(build(tmp_path, "replay"), rows_of(run2))
    py = python_run(run2)
    before = run2["t"] < start
    assert_bitwise_equal(c_out[before], py[before], "with a period, before the phase wraps")
    assert np.max(np.abs(c_out - py) / np.maximum(1.0, np.abs(py))) < 1e-9
    # long after the start: the command equals the law's with the reference at the phase
    T = 1e5 + np.arange(200) * 1e-3
    X = np.column_stack([0.5 * np.sin(T), 0.5 * np.cos(T)])
    late = replay_args(tmp_path / "replay", np.column_stack([T, X]), [])
    phase = start + np.fmod(T - start, TAU)
    assert phase.max() < start + TAU
    R = np.asarray(loop2.reference.derivatives(2).map(T.size)(phase[None, :])).T
    ctrl = ControllerRuntime(loop2.law, Discretisation())
    ref = np.array([[ctrl.step(t, x, yd_derivs=r), *ctrl.state]
                    for t, x, r in zip(T, X, R, strict=True)])
    assert np.max(np.abs(late - ref) / np.maximum(1.0, np.abs(ref))) < 1e-12


def test_a_reference_period_that_is_not_one_is_refused(loop2, tmp_path, capsys):
    with pytest.raises(ParameterError, match=r"reference_period 3\.0 is not a period of the "
                                             r"reference y_d\(t\) = atan"):
        export_c(loop2.law, tmp_path / "a", reference=loop2.reference, reference_period=3.0)
    with pytest.raises(ParameterError, match="reference_period needs the reference compiled"):
        export_c(loop2.law, tmp_path / "b", reference=None, reference_period=TAU)
    assert main(["export-c", "example2", "--out", str(tmp_path / "c"), "--no-report",
                 "--reference-period", "-1"]) == 2
    assert "--reference-period must be > 0" in capsys.readouterr().err
    assert main(["export-c", "example2", "--out", str(tmp_path / "d"), "--no-report",
                 "--reference-period", "1.5"]) == 2
    assert "--reference-period 1.5 is not a period" in capsys.readouterr().err
    assert not any((tmp_path / nm).exists() for nm in "abcd")


# -- other targets ---------------------------------------------------------------------------
def tools(*names):
    missing = [nm for nm in names if shutil.which(nm) is None]
    return pytest.mark.skipif(bool(missing), reason=f"not installed: {', '.join(missing)}")


def cross_replay(cc, qemu, folder, rows, P="rabc"):
    exe = folder / f"replay-{cc}"
    subprocess.run([cc, *CFLAGS.split(), "-static", "-o", str(exe), "replay.c", f"{P}.c",
                    f"{P}_step_casadi.c", "-lm"], cwd=folder, check=True, capture_output=True)
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"
    out = subprocess.run([qemu, str(exe)], input=text, capture_output=True, text=True,
                         check=True)
    return np.array([[float(v) for v in line.split()] for line in out.stdout.splitlines()])


@tools("aarch64-linux-gnu-gcc", "qemu-aarch64")
def test_example2_replays_bit_for_bit_on_aarch64(loop2, run2, tmp_path):
    export_c(loop2.law, tmp_path, reference=loop2.reference, report=False)
    out = cross_replay("aarch64-linux-gnu-gcc", "qemu-aarch64", tmp_path, rows_of(run2))
    assert_bitwise_equal(out, python_run(run2), "aarch64 (glibc) vs the x86-64 Python run")


@tools("arm-linux-gnueabihf-gcc", "qemu-arm")
def test_example2_replays_within_tolerance_on_armhf(loop2, run2, tmp_path):
    export_c(loop2.law, tmp_path, reference=loop2.reference, report=False)
    out = cross_replay("arm-linux-gnueabihf-gcc", "qemu-arm", tmp_path, rows_of(run2))
    py = python_run(run2)
    rel = np.max(np.abs(out - py) / np.maximum(1.0, np.abs(py)))
    print(f"armhf vs x86-64: largest difference {rel:.3g} of max(1, |value|)")
    assert out.shape == py.shape and rel <= ARMHF_RTOL


M4F = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
M4_MAIN = r"""
#include "rabc.h"
int main(void);
int main(void) {
  static rabc_controller ctl;
  static rabc_work work;
  float x[RABC_N], v = 0.0f;
  long k;
  int i;
  for (i = 0; i < RABC_N; ++i) x[i] = 0.1f;
  rabc_reset(&ctl, 0.0f);
  for (k = 0; k < 1000; ++k)
    if (rabc_sample(&ctl, (float)k * RABC_TS, x, rabc_p_default, RABC_TS, &v, &work)) return 1;
  return v > 0.0f;
}
"""


@tools("arm-none-eabi-gcc", "arm-none-eabi-nm")
@pytest.mark.parametrize("period", [None, TAU], ids=["t", "phase"])
def test_a_cortex_m4f_build_of_the_float_export_is_clean_and_single_precision(loop2, tmp_path,
                                                                             period):
    """arm-none-eabi-gcc for a Cortex-M4F (single-precision FPU), newlib: 0 warnings with the
    strict flags and the prototype warnings, and no double-precision helper (__aeabi_d*) in
    the linked image."""
    export_c(loop2.law, tmp_path, reference=loop2.reference, real="float", report=False,
             reference_period=period)
    (tmp_path / "m4.c").write_text(M4_MAIN)
    flags = [*M4F, *CFLAGS.split(), *CHECKFLAGS.split(), "-Wpedantic", "-Wdouble-promotion",
             "-Wfloat-conversion"]
    for src in ("rabc.c", "rabc_step_casadi.c", "m4.c"):
        out = subprocess.run(["arm-none-eabi-gcc", *flags, "-c", src], cwd=tmp_path,
                             capture_output=True, text=True)
        assert out.returncode == 0 and out.stderr == "", (src, out.stderr[:2000])
    subprocess.run(["arm-none-eabi-gcc", *M4F, "--specs=nosys.specs", "-o", "m4.elf", "m4.o",
                    "rabc.o", "rabc_step_casadi.o", "-lm"], cwd=tmp_path, check=True,
                   capture_output=True)
    syms = subprocess.run(["arm-none-eabi-nm", "m4.elf"], cwd=tmp_path, capture_output=True,
                          text=True, check=True).stdout
    assert " sinf" in syms  # the float maths functions are linked ...
    assert "__aeabi_d" not in syms  # ... and no double arithmetic
    assert ("fmodf" in syms) == (period is not None)
