"""Cost of one controller step for Example 2 (n = 2): exported C, and Python ``step()``.

    PYTHONPATH=src python -m benchmarks.export.c_step [--iterations N]

Prints one JSON object. The C figure is timed inside C (``clock_gettime``) over many calls of
``rabc_step()`` compiled with ``-std=c99 -O2``; the Python figure is the best of several
batches of ``ControllerRuntime.step()``. Targets: C ≤ 5 µs, Python ≤ 100 µs.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from rabc import ControllerRuntime, Discretisation, export_c
from rabc.deploy import CFLAGS
from rabc.simulation.compiled import compiler
from rabc.study import example2

BENCH_C = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "rabc.h"

static double now(void) {
  struct timespec ts;
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

int main(int argc, char **argv) {
  long k, iters = argc > 1 ? atol(argv[1]) : 1000000, failed = 0;
  double xi[RABC_NXI], xi_next[RABC_NXI], x[RABC_N], v = 0.0, acc = 0.0, t0 = now(), t1;
  rabc_work work;
  memcpy(xi, rabc_xi0, sizeof xi);
  for (k = 0; k < iters; ++k) {  /* warm-up and the timed loop share the same path */
    if (k == iters / 10) t0 = now();
    double t = k * RABC_TS;
    x[0] = 0.01 * (double)(k % 100); x[1] = -0.5 + 0.001 * (double)(k % 1000);
    if (rabc_step(t, x, xi, rabc_p_default, RABC_TS, &v, xi_next, &work) != RABC_OK) {
      ++failed;  /* a refused step: xi is kept, and its time is not the controller's */
      continue;
    }
    memcpy(xi, xi_next, sizeof xi);
    acc += v;
  }
  t1 = now();
  printf("%.6e %.17g %ld\n", (t1 - t0) / (double)(iters - iters / 10), acc, failed);
  return failed ? 1 : 0;
}
"""


def bench_c(method: str, iterations: int) -> dict:
    found = compiler()  # the probe every compiled path of rabc uses
    if found is None:
        return {"error": "no C compiler"}
    cc = found[0]
    loop = example2.loop("rabc")
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        export_c(loop.law, d, reference=loop.reference,
                 discretisation=Discretisation(1e-3, method))
        (d / "bench.c").write_text(BENCH_C)
        flags = CFLAGS.split()
        subprocess.run([cc, *flags, "-o", "bench", "bench.c", "rabc.c", "rabc_step_casadi.c",
                        "-lm"], cwd=d, check=True)
        best = np.inf
        for _ in range(3):
            run = subprocess.run([str(d / "bench"), str(iterations)], capture_output=True,
                                 text=True, check=False)
            out = run.stdout.split()
            if run.returncode != 0:
                return {"error": f"{out[2] if len(out) > 2 else '?'} of {iterations} steps "
                                 "failed (returned a nonzero code)"}
            best = min(best, float(out[0]))
    return {"step_us": best * 1e6, "compiler": Path(cc).name, "flags": CFLAGS,
            "iterations": iterations}


def bench_python(method: str, calls: int = 5000, batches: int = 7) -> dict:
    loop = example2.loop("rabc")
    ctrl = ControllerRuntime.from_loop(loop, Discretisation(1e-3, method))
    x = np.array([0.01, 0.02])
    best = np.inf
    for _ in range(batches):
        t0 = time.perf_counter()
        for k in range(calls):
            ctrl.step(k * 1e-3, x)
        best = min(best, (time.perf_counter() - t0) / calls)
    return {"step_us": best * 1e6, "calls_per_batch": calls, "batches": batches}


def run(options: dict | None = None) -> dict:
    """Both discretisations, C and Python; with ``quick``, 10⁴ C calls and short batches."""
    quick = bool((options or {}).get("quick"))
    iterations = int((options or {}).get("iterations", 10_000 if quick else 1_000_000))
    out: dict = {"benchmark": "controller step, Example 2 RABC (n = 2)",
                 "python": platform.python_version(), "machine": platform.machine(),
                 "targets_us": {"c": 5.0, "python": 100.0}}
    for method in ("euler", "rk4"):
        out[method] = {"c": bench_c(method, iterations),
                       "python": bench_python(method, *((200, 2) if quick else ()))}
    out["pass"] = all(out[m]["c"].get("step_us", np.inf) <= 5.0
                      and out[m]["python"]["step_us"] <= 100.0 for m in ("euler", "rk4"))
    return out


def markdown(r: dict) -> str:
    """The section's text in BENCHMARKS.md."""
    t = r["targets_us"]
    L = [f"## {r['benchmark']} (`benchmarks/export/c_step.py`)", "",
         "One step of the exported C (`rabc_step()`, timed in C) and of Python's "
         "`ControllerRuntime.step()` (the best of several batches).", "",
         f"| discretisation | C step [µs] (target <= {t['c']:g}) | Python step [µs] (target <= "
         f"{t['python']:g}) |", "|---|---|---|"]
    for m in ("euler", "rk4"):
        c = r[m]["c"]
        cs = f"{c['step_us']:.3g}" if "step_us" in c else c.get("error", "–")
        L.append(f"| {m} | {cs} | {r[m]['python']['step_us']:.3g} |")
    c = r["euler"]["c"]
    if "compiler" in c:
        L += ["", f"{c['compiler']} {c['flags']}, {c['iterations']} calls per timing run; "
              f"all targets met: {'yes' if r['pass'] else 'no'}."]
    return "\n".join(L + [""])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--iterations", type=int, default=1_000_000,
                    help="C calls per timing run (default 1e6)")
    args = ap.parse_args()
    json.dump(run({"iterations": args.iterations}), sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
