"""Example 2's C export on other targets: code size, stack, and the replay against x86-64.

    python -m benchmarks.export.targets [--out DIR] [--quick]

For each installed compiler (gcc for x86-64, ``aarch64-linux-gnu-gcc``,
``arm-linux-gnueabihf-gcc``, ``arm-none-eabi-gcc`` for a Cortex-M4F with newlib), the Euler
export of Example 2 in double and in float (and the float one with ``--reference-period 2π``)
is compiled with the export's flags and ``-fstack-usage``: code is ``text`` of binutils'
``size`` (``.text`` and ``.rodata``) of the two objects, "our stack" the frames of
``rabc_sample`` → ``rabc_step`` → ``rabc_step_casadi``. For the Cortex-M4F the float export is
linked against newlib and the worst stack of ``rabc_sample`` including the maths library is
read from the image's disassembly (``push``/``vpush``/``sub sp`` of each function plus its
deepest ``bl`` callee): with the large-argument reduction of ``sinf``/``cosf``
(``__kernel_rem_pio2f``), and without it (what is reached while the arguments stay below
2⁷·π/2). Under ``qemu-aarch64``/``qemu-arm`` the double replay of Example 2's 20 s sampled run
is compared with the x86-64 Python run (2 s with ``--quick``).

Results go to ``DIR/targets.json`` (default ``benchmarks/out``); docs/c-export.md's table. Also
the section ``targets`` of ``python -m benchmarks``.
"""

from __future__ import annotations

import argparse
import functools
import json
import re
import shutil
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from rabc import export_c, simulate_sampled
from rabc.deploy import CFLAGS
from rabc.study import example2

TARGETS = {  # name: (compiler, extra flags, qemu)
    "x86-64": ("gcc", [], None),
    "aarch64": ("aarch64-linux-gnu-gcc", ["-static"], "qemu-aarch64"),
    "armhf": ("arm-linux-gnueabihf-gcc", ["-static"], "qemu-arm"),
    "cortex-m4f": ("arm-none-eabi-gcc", ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16",
                                         "-mfloat-abi=hard"], None),
}
TAU = 6.283185307179586
M4_MAIN = r"""
#include "rabc.h"
int main(void);
int main(void) {
  static rabc_controller ctl;
  static rabc_work work;
  float x[RABC_N] = {0.1f, 0.1f}, v = 0.0f;
  long k;
  rabc_reset(&ctl, 0.0f);
  for (k = 0; k < 1000; ++k)
    if (rabc_sample(&ctl, (float)k * RABC_TS, x, rabc_p_default, RABC_TS, &v, &work)) return 1;
  return v > 0.0f;
}
"""


def thumb_stack(elf: Path, root: str, skip: frozenset = frozenset()) -> int:
    """The worst stack of ``root`` in a Thumb image, from its disassembly (no recursion)."""
    dis = subprocess.run(["arm-none-eabi-objdump", "-d", str(elf)], capture_output=True,
                         text=True, check=True).stdout
    frames: dict[str, int] = {}
    calls: dict[str, set] = {}
    cur, sized = None, False
    for line in dis.splitlines():
        m = re.match(r"^[0-9a-f]+ <(\S+)>:$", line)
        if m:
            cur, sized = m.group(1), False
            frames[cur], calls[cur] = 0, set()
            continue
        if cur is None:
            continue
        if not sized and re.search(r"\t(push|stmdb)\s", line):
            regs = re.search(r"\{([^}]*)\}", line).group(1).split(",")
            frames[cur] += 4 * len(regs)
        elif not sized and "\tvpush" in line:
            for r in re.search(r"\{([^}]*)\}", line).group(1).split(","):
                mm = re.match(r"\s*([sd])(\d+)(?:-[sd](\d+))?", r)
                count = int(mm.group(3)) - int(mm.group(2)) + 1 if mm.group(3) else 1
                frames[cur] += count * (8 if mm.group(1) == "d" else 4)
        elif not sized and re.search(r"\tsub(\.w)?\s+sp, #\d+", line):
            frames[cur] += int(re.search(r"sp, #(\d+)", line).group(1))
            sized = True
        m = re.search(r"\tbl\s+[0-9a-f]+ <([^>+]+)>", line)
        if m:
            calls[cur].add(m.group(1))

    @functools.cache
    def depth(fn: str) -> int:
        if fn in skip or fn not in frames:
            return 0
        return frames[fn] + max((depth(c) for c in calls[fn] if c != fn), default=0)

    return depth(root)


def build(cc: str, extra: list, d: Path, P: str = "rabc") -> dict:
    srcs = [f"{P}.c", f"{P}_step_casadi.c"]
    subprocess.run([cc, *extra, *CFLAGS.split(), "-fstack-usage", "-c", *srcs], cwd=d,
                   check=True, capture_output=True)
    size = subprocess.run(["size", f"{P}.o", f"{P}_step_casadi.o"], cwd=d, capture_output=True,
                          text=True, check=True).stdout.splitlines()[1:]
    code = sum(int(line.split()[0]) for line in size)
    data = sum(int(line.split()[1]) + int(line.split()[2]) for line in size)
    su = "".join(p.read_text() for p in d.glob("*.su"))
    chain = sum(int(m.group(2)) for m in re.finditer(r":(\w+)\t(\d+)\t", su)
                if m.group(1) in (f"{P}_sample", f"{P}_step", f"{P}_step_casadi"))
    return {"code_B": code, "data_bss_B": data, "our_stack_B": chain}


def run(options: dict | None = None) -> dict:
    """Every installed target (see above); with ``quick`` the replay is 2 s long."""
    loop = example2.loop("rabc")
    seconds = 2.0 if (options or {}).get("quick") else 20.0
    res = simulate_sampled(loop, seconds, Ts=1e-3, plant_integrator="rk4")
    s = res.extra["samples"]
    rows = np.column_stack([s["t"], s["x_meas"]])
    py = np.column_stack([s["v_cmd"], s["xi"][1:]])
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"
    result: dict = {"replay_s": seconds}
    for name, (cc, extra, qemu) in TARGETS.items():
        if shutil.which(cc) is None:
            result[name] = {"skipped": f"{cc} not installed"}
            continue
        entry: dict = {}
        for label, kw in (("double", {}), ("float", {"real": "float"}),
                          ("float_phase", {"real": "float", "reference_period": TAU})):
            with tempfile.TemporaryDirectory() as tmp:
                d = Path(tmp)
                export_c(loop.law, d, reference=loop.reference, report=False, **kw)
                entry[label] = build(cc, extra, d)
                if name == "cortex-m4f" and label != "double":
                    (d / "m4.c").write_text(M4_MAIN)
                    subprocess.run([cc, *extra, *CFLAGS.split(), "-c", "m4.c"], cwd=d,
                                   check=True)
                    subprocess.run([cc, *extra, "--specs=nosys.specs", "-o", "m4.elf", "m4.o",
                                    "rabc.o", "rabc_step_casadi.o", "-lm"], cwd=d, check=True)
                    syms = subprocess.run(["arm-none-eabi-nm", "m4.elf"], cwd=d, text=True,
                                          capture_output=True, check=True).stdout
                    entry[label]["aeabi_d_helpers"] = syms.count("__aeabi_d")
                    entry[label]["stack_with_libm_B"] = thumb_stack(d / "m4.elf", "rabc_sample")
                    entry[label]["stack_with_libm_small_args_B"] = thumb_stack(
                        d / "m4.elf", "rabc_sample", frozenset({"__kernel_rem_pio2f"}))
                if label == "double" and qemu and shutil.which(qemu):
                    subprocess.run([cc, *extra, *CFLAGS.split(), "-o", "replay", "replay.c",
                                    "rabc.c", "rabc_step_casadi.c", "-lm"], cwd=d, check=True)
                    got = subprocess.run([qemu, str(d / "replay")], input=text, text=True,
                                         capture_output=True, check=True).stdout
                    c = np.array([[float(v) for v in ln.split()] for ln in got.splitlines()])
                    entry["replay_bitwise"] = bool(np.array_equal(c, py))
                    entry["replay_max_rel"] = float(np.max(np.abs(c - py)
                                                           / np.maximum(1.0, np.abs(py))))
        result[name] = entry
    return result


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", type=Path, default=Path("benchmarks/out"))
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args()
    result = run({"quick": args.quick})
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "targets.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
