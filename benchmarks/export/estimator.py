"""Cost of the estimator per sample: the EKF inside the controller, in C and in Python.

    PYTHONPATH=src python -m benchmarks.export.estimator      # or in ``python -m benchmarks``

For Example 2 (n = 2) and a third-order chain (n = 3), each measuring ``x1`` only at 1 ms:
the export's own ``make bench`` (the fastest mean of five rounds, timed in C) without an
estimator (``rabc_step()``) and with the EKF inside (``rabc_sample()``: the estimator, then the
step), and the same two in Python (``ControllerRuntime.step()``, the best of several batches).
The ratio EKF / state feedback of the C step is held to at most 3.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from rabc import (
    RABC,
    ControllerRuntime,
    DeadZoneModel,
    Delta,
    Discretisation,
    Reference,
    StrictFeedbackSystem,
    export_c,
)
from rabc.deploy.observer import deploy_estimator
from rabc.estimation import Measurement, build_estimator
from rabc.simulation.compiled import compiler
from rabc.study import example2

__all__ = ["CASES", "markdown", "run"]

TS = 1e-3
#: the C step with the EKF costs at most this many state-feedback steps
MAX_RATIO = 3.0


def _chain3():
    system = StrictFeedbackSystem(
        n=3, phi=lambda x, t: [[0.0 * x[0]], [0.0 * x[0]], [ca.sin(x[0])]],
        theta_min=[-1.0], theta_max=[1.0], deadzone=DeadZoneModel.known_slopes(1, 1))
    spec = RABC(k=[3.0, 3.0, 3.0], c=1.0, k_s=1.0, Gamma=0.1, gamma=1.0, M=10.0, eps=0.1,
                delta=Delta(5000.0, 1.0, 1.0), Theta_min=0.0, Theta_max=5.0)
    return spec.synthesize(system), Reference(lambda t: 0.2 * ca.sin(0.5 * t))


#: name -> () -> (law, reference)
CASES = {
    "Example 2 (n = 2)": lambda: (example2.rabc().synthesize(example2.system()),
                                  example2.reference()),
    "chain (n = 3)": _chain3,
}


def _make_bench(law, ref, est, rounds: int) -> dict[str, float]:
    """The export's ``make bench`` without and with the estimator: µs per call, the best of
    ``rounds`` runs of each, taken in turn (a shared machine slows both alike)."""
    with tempfile.TemporaryDirectory(prefix="rabc-bench-") as tmp:
        folders = {}
        for label, e in (("state feedback", None), ("ekf", est)):
            d = folders[label] = Path(tmp) / label.replace(" ", "-")
            export_c(law, d, reference=ref, discretisation=Discretisation(TS), report=False,
                     estimator=e)
            subprocess.run(["make", "-s", "bench"], cwd=d, check=True, capture_output=True)
        best = dict.fromkeys(folders, np.inf)
        for _ in range(rounds):
            for label, d in folders.items():
                out = subprocess.run(["./bench"], cwd=d, capture_output=True, text=True,
                                     check=True).stdout
                best[label] = min(best[label], float(out.split()[0]))
        return best


def _python(law, ref, est, calls: int, batches: int) -> float:
    ctrl = ControllerRuntime(law, Discretisation(TS), reference=ref, estimator=est)
    n = law.system.n
    arg = [0.01] if est is not None else [0.01] * n
    best = np.inf
    for _ in range(batches):
        ctrl.reset()
        t0 = time.perf_counter()
        for k in range(calls):
            ctrl.step(k * TS, arg)
        best = min(best, (time.perf_counter() - t0) / calls)
    return best * 1e6


def run(options: dict | None = None) -> dict:
    """Both cases; ``quick``: one C round and short Python batches."""
    quick = bool((options or {}).get("quick"))
    rounds, calls, batches = (1, 200, 2) if quick else (7, 5000, 7)
    have_c = compiler() is not None
    out: dict = {"benchmark": "estimator cost per sample (EKF, y = x1, Ts = 1 ms)",
                 "max_ratio": MAX_RATIO, "cases": {}}
    for name, build in CASES.items():
        law, ref = build()
        est = deploy_estimator(build_estimator(law.system, Measurement(("x1",), 1e-4), TS),
                               law)
        r: dict = {"n": law.system.n, "estimator_state": est.ns,
                   "python_us": {"state feedback": _python(law, ref, None, calls, batches),
                                 "ekf": _python(law, ref, est, calls, batches)}}
        if have_c:
            c = _make_bench(law, ref, est, rounds)
            r["c_us"] = c
            r["c_ratio"] = c["ekf"] / c["state feedback"]
        out["cases"][name] = r
    ratios = [r["c_ratio"] for r in out["cases"].values() if "c_ratio" in r]
    out["summary"] = {"estimator_c_ratio_max": max(ratios) if ratios else None,
                      "estimator_c_ratio_pass": bool(ratios) and max(ratios) <= MAX_RATIO}
    return out


def markdown(r: dict) -> str:
    """The section's text in BENCHMARKS.md."""
    L = [f"## {r['benchmark']} (`benchmarks/export/estimator.py`)", "",
         "The export's `make bench` (C, `rabc_step()` without an estimator, `rabc_sample()` "
         "with the EKF inside) and `ControllerRuntime.step()` (Python), per sample.", "",
         "| case | estimator state | C state feedback [µs] | C with EKF [µs] | ratio "
         f"(at most {r['max_ratio']:g}) | Python state feedback [µs] | Python with EKF [µs] |",
         "|---|---|---|---|---|---|---|"]
    for name, c in r["cases"].items():
        cu = c.get("c_us", {})
        cs = [f"{cu[k]:.3g}" if k in cu else "–" for k in ("state feedback", "ekf")]
        ratio = f"{c['c_ratio']:.2f}" if "c_ratio" in c else "–"
        p = c["python_us"]
        L.append(f"| {name} | {c['estimator_state']} | {cs[0]} | {cs[1]} | {ratio} | "
                 f"{p['state feedback']:.3g} | {p['ekf']:.3g} |")
    return "\n".join(L + [""])


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="one C round, short batches")
    args = ap.parse_args()
    json.dump(run({"quick": args.quick}), sys.stdout, indent=1)
    print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
