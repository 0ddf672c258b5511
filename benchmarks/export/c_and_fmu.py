"""Exports measured: high-order C, and single against double precision in a closed loop.

    python -m benchmarks.export.c_and_fmu [--orders 6 7 8] [--precision] [--out DIR]

``--orders``: for each order ``n`` of the chain plant of ``benchmarks/scaling/chain.py``, the C
export of its RABC step (Euler, reference inside) is written with its resource report: the
compile time and peak memory of ``gcc -std=c99 -O2 -Wall -Wextra -Werror``, the stack frames,
the step time of the export's own ``bench``; then the compiled ``replay`` is fed a 2 s sampled
run of the loop (1 kHz, plant by RK4, controller interpreted by CasADi) and its ``v`` and
``ξ_next`` are compared with the run's.

``--precision``: the Example 2 FMU in ``double`` and in ``float``, each in a closed loop
driven through FMPy with the plant integrated in Python (RK4, 4 substeps per sample), at
Ts = 1 ms and 0.1 ms over 80 s and at 10 µs over 10 s: max |e| over the last window, and the
deviation of ``v`` and of ``e`` of the single-precision loop from the double one, and the share
of samples in the window at which the estimate ``θ̂₁`` did not change at all.

Results go to ``DIR/export.json`` (default ``benchmarks/out``).
"""

from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import casadi as ca
import numpy as np

from rabc import Discretisation, simulate_sampled
from rabc.deploy.codegen import export_c

from ..scaling.chain import chain_loop, chain_spec, chain_system


def replay(exe: Path, rows: np.ndarray) -> np.ndarray:
    text = "\n".join(" ".join(repr(float(v)) for v in row) for row in rows) + "\n"
    out = subprocess.run([str(exe)], input=text, capture_output=True, text=True, check=True)
    return np.array([[float(v) for v in ln.split()] for ln in out.stdout.splitlines()])


def order(n: int, seconds: float = 2.0, spec=None) -> dict:
    """The export of order ``n`` (RABC, or ``spec``: any design) measured; see above."""
    t0 = time.perf_counter()
    law = (spec or chain_spec()).synthesize(chain_system(n))
    synth = time.perf_counter() - t0
    loop = chain_loop(n, law)
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        t0 = time.perf_counter()
        export_c(law, d, reference=loop.reference, title=f"chain n = {n}",
                 xi0=loop.initial_state()[n:])  # the sampled run's start (CF-RABC's filters)
        export_s = time.perf_counter() - t0
        section = (d / "README.md").read_text().split("## Resources")[1]
        row = {"n": n, "synthesis_s": synth, "export_with_report_s": export_s,
               "source_MB": (d / "rabc_step_casadi.c").stat().st_size / 1e6}
        for key, pattern in (("compile_s", r"compiling the step \| ([\d.]+) s"),
                             ("compile_peak_MB", r"peak (\d+) MB"),
                             ("step_us", r"\| one step \| ([\d.e+-]+) µs"),
                             ("instructions", r"instructions in one step \| (\d+)"),
                             ("largest_frame_B", r"largest frame (\d+) bytes"),
                             ("work_B", r"\(`work`\) \| (\d+) bytes")):
            m = re.search(pattern, section)
            row[key] = float(m.group(1)) if m else None
        subprocess.run(["make", "-s", "replay"], cwd=d, check=True, capture_output=True)
        res = simulate_sampled(loop, seconds, Ts=1e-3, plant_integrator="rk4", compiled=False)
        s = res.extra["samples"]
        c_out = replay(d / "replay", np.column_stack([s["t"], s["x_meas"]]))
    py = np.column_stack([s["v_cmd"], s["xi"][1:]])
    row["samples"] = int(s["t"].size)
    row["max_rel_dev"] = float(np.max(np.abs(c_out - py) / np.maximum(1.0, np.abs(py))))
    row["bitwise_equal"] = bool(np.array_equal(c_out, py))
    return row


def _plant_step(loop, Ts: float, substeps: int = 4) -> ca.Function:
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


def fmu_loop(real: str, Ts: float, T: float) -> dict:
    from fmpy import extract, read_model_description
    from fmpy.fmi2 import FMU2Slave

    from rabc.deploy.fmu import export_fmu
    from rabc.study import example2

    loop = example2.loop("rabc")
    with tempfile.TemporaryDirectory() as tmp:
        path = export_fmu(loop.law, tmp, reference=loop.reference,
                          discretisation=Discretisation(Ts), real=real, report=False)
        md = read_model_description(str(path))
        vr = {v.name: v.valueReference for v in md.modelVariables}
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=extract(str(path)),
                        modelIdentifier=md.coSimulation.modelIdentifier, instanceName="c")
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        step = _plant_step(loop, Ts)
        N = round(T / Ts)
        x = np.array(loop.plant.x0, dtype=float)
        X, V, TH = np.empty((N, 2)), np.empty(N), np.empty(N)
        xs, outs = [vr["x[1]"], vr["x[2]"]], [vr["v"], vr["theta_hat[1]"]]
        for k in range(N):
            X[k] = x
            fmu.setReal(xs, list(x))
            V[k], TH[k] = fmu.getReal(outs)
            fmu.doStep(currentCommunicationPoint=k * Ts, communicationStepSize=Ts)
            x = np.asarray(step(k * Ts, x, V[k])).ravel()
        fmu.terminate()
        fmu.freeInstance()
    t = np.arange(N) * Ts
    return {"e": X[:, 0] - np.asarray(loop.reference(t)).ravel(), "v": V, "theta": TH, "t": t}


def precision() -> list[dict]:
    rows = []
    for Ts, T, window in ((1e-3, 80.0, (50.0, 80.0)), (1e-4, 80.0, (50.0, 80.0)),
                          (1e-5, 10.0, (8.0, 10.0))):
        d, f = fmu_loop("double", Ts, T), fmu_loop("float", Ts, T)
        w = (d["t"] >= window[0]) & (d["t"] <= window[1])
        dv, de = np.abs(d["v"] - f["v"]), np.abs(d["e"] - f["e"])
        rows.append({"Ts": Ts, "T": T, "window": window,
                     "max_e_double": float(np.abs(d["e"][w]).max()),
                     "max_e_float": float(np.abs(f["e"][w]).max()),
                     "dv_median": float(np.median(dv)), "dv_max": float(dv.max()),
                     "v_max": float(np.abs(d["v"]).max()), "de_max": float(de.max()),
                     "theta_end_double": float(d["theta"][-1]),
                     "theta_end_float": float(f["theta"][-1]),
                     # samples at which the estimate did not move: Ts·ϑ̇ below half an ulp
                     "theta_still_double": float(np.mean(np.diff(d["theta"][w]) == 0)),
                     "theta_still_float": float(np.mean(np.diff(f["theta"][w]) == 0))})
        print(rows[-1], flush=True)
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--orders", type=int, nargs="*", default=[])
    ap.add_argument("--precision", action="store_true")
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "out"))
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "export.json"
    data = json.loads(path.read_text()) if path.exists() else {}
    for n in args.orders:
        data.setdefault("orders", {})[str(n)] = row = order(n)
        print(row, flush=True)
        path.write_text(json.dumps(data, indent=1))
    if args.precision:
        data["precision"] = precision()
        path.write_text(json.dumps(data, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
