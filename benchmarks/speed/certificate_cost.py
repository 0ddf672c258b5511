"""What the certificate costs against the run it checks, side by side in one process.

:func:`rabc.certify` is a pass over a finished run: the certificate's CasADi function mapped
over the output grid, the projection integrals of ``V_n`` in NumPy, the bounds and the
identities judged. Its cost is compared with the run it certifies, ``loop.simulate`` as a user
calls it (integration, every logged signal on the grid and the health inputs; the compiled
library and the certificate's functions already built, as after a first run). Each repeat is
one run then the certificate of that run, so that load from other processes on a shared
machine falls on both alike; the ratio is taken per pair, and its median and range over the
repeats are reported (with the medians of both times).

Cases: the paper's Examples 1 and 2 (RABC, 80 s, their scenario's settings: compiled, 0.01 s
grid) and the certification cases (:mod:`rabc.study.certification`: third order, 10 s), each
design compiled and interpreted (``compiled=False``, as the mutation benchmark runs them).
The target is a certificate of at most :data:`TARGET` times its run.

    python -m benchmarks.speed.certificate_cost [--quick]    # or in ``python -m benchmarks``
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np

__all__ = ["TARGET", "cases", "measure", "run"]

#: The most the certificate may cost, as a multiple of the run it checks.
TARGET = 0.25


def cases(t_scale: float = 1.0) -> list[tuple]:
    """``(name, loop, t_final, options)`` of every case (``t_scale`` shortens the horizons)."""
    from rabc.simulation.options import SimOptions
    from rabc.study import certification as C
    from rabc.study import example1, example2

    out = [(f"example{ex}_rabc", mod.loop("rabc"), mod.T_FINAL * t_scale,
            mod.scenario().options) for ex, mod in ((1, example1), (2, example2))]
    for nm in C.CONTROLLERS:
        for label, compiled in (("compiled", None), ("interpreted", False)):
            out.append((f"certification_{nm}_{label}", C.loop_for(nm), C.T_FINAL * t_scale,
                        SimOptions(compiled=compiled)))
    return out


def _stats(values: list[float]) -> dict:
    a = np.asarray(values, dtype=float)
    return {"median": float(np.median(a)), "min": float(a.min()), "max": float(a.max()),
            "n": int(a.size)}


def measure(loop, t_final: float, options, repeats: int) -> dict:
    """The run and its certificate, ``repeats`` interleaved pairs after one warm-up pair."""
    from rabc.analysis.certificate import certify

    certify(loop, loop.simulate(t_final, options=options))  # build and load everything once
    runs, certs, ratios, ok = [], [], [], True
    for _ in range(repeats):
        t0 = time.perf_counter()
        res = loop.simulate(t_final, options=options)
        t_run = time.perf_counter() - t0
        t0 = time.perf_counter()
        cert = certify(loop, res)
        t_cert = time.perf_counter() - t0
        ok = ok and bool(cert.ok)
        runs.append(t_run)
        certs.append(t_cert)
        ratios.append(t_cert / t_run)
    return {"points": int(res.time.size), "run_s": _stats(runs), "certificate_s": _stats(certs),
            "ratio": _stats(ratios), "certificate_ok": ok}


def run(options: dict | None = None) -> dict:
    """Every case; ``quick``: horizons / 20 and 3 repeats (else 9)."""
    quick = bool((options or {}).get("quick"))
    repeats = 3 if quick else 9
    rows = {}
    for name, loop, t_final, opts in cases(0.05 if quick else 1.0):
        rows[name] = {"t_final": t_final, **measure(loop, t_final, opts, repeats)}
        r = rows[name]["ratio"]
        print(f"  {name}: certificate / run {r['median']:.3f} (range {r['min']:.3f} – "
              f"{r['max']:.3f})", file=sys.stderr)
    worst = max(rows.values(), key=lambda r: r["ratio"]["median"])["ratio"]["median"]
    return {"repeats": repeats, "target": TARGET, "rows": rows,
            "summary": {"certificate_cost_median_worst": worst,
                        "certificate_cost_within_target": worst <= TARGET}}


def markdown(result: dict) -> str:
    lines = ["## The certificate's cost against its run (`benchmarks/speed/certificate_cost.py`)",
             "", f"`certify(loop, result)` against the `loop.simulate` that produced `result`, "
             f"one after the other in one process, {result['repeats']} interleaved pairs on "
             "warm caches; the ratio is per pair (median and range). The target is "
             f"{result['target']:g}× the run.", "",
             "| case | grid points | run (median) | certificate (median) | certificate / run: "
             "median | min | max | holds |", "|---|---|---|---|---|---|---|---|"]
    for name, r in result["rows"].items():
        q = r["ratio"]
        lines.append(f"| {name} | {r['points']} | {1e3 * r['run_s']['median']:.1f} ms | "
                     f"{1e3 * r['certificate_s']['median']:.1f} ms | {q['median']:.3f} | "
                     f"{q['min']:.3f} | {q['max']:.3f} | "
                     f"{'yes' if r['certificate_ok'] else 'no'} |")
    within = result["summary"]["certificate_cost_within_target"]
    lines += ["", f"The largest median is {'within' if within else '**over**'} the target.", ""]
    return "\n".join(lines)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", help="write the result here")
    a = ap.parse_args()
    res = run({"quick": a.quick})
    if a.json:
        with open(a.json, "w", encoding="utf-8") as fh:
            json.dump(res, fh, indent=1)
    print(markdown(res))
