"""Plants in their own units: what the general class costs on the paper's examples.

Examples 1 and 2 as shipped (the paper's class) against the same scenario files with the
nominal model written out, ``[plant] known = "0"`` and ``coupling = "1"`` for every state:
each loop compiled before timing (as after a user's first run), then timed interleaved, so
that load from other processes falls on all alike. The ratio physical ÷ paper form of the
same example is the cost of the generality (the written-out identity model is simplified away
by CasADi, so expect 1).

    python -m benchmarks.speed.physical [--repeats 5]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

__all__ = ["markdown", "run"]

_IDENTITY = 'base = "{base}"\n[plant]\nknown = {zeros}\ncoupling = {ones}\n'


def _loops() -> dict:
    from rabc.scenarios import load, loads

    loops = {}
    for ex, n in (("example1", 1), ("example2", 2)):
        sc = load(ex)
        loops[ex] = (sc.loop(), sc.t_final, sc.options)
        text = _IDENTITY.format(base=sc.sources[0], zeros=["0"] * n, ones=["1"] * n)
        phys = loads(text.replace("'", '"'), name=f"{ex}-physical.toml")
        loops[f"{ex} written with f = 0, g = 1"] = (phys.loop(), phys.t_final, phys.options)
    return loops


def run(options: dict | None = None) -> dict:
    repeats = int((options or {}).get("repeats", 1 if (options or {}).get("quick") else 5))
    loops = _loops()
    times: dict[str, list[float]] = {k: [] for k in loops}
    errors: dict[str, float] = {}
    for label, (loop, T, opts) in loops.items():  # compile and warm
        res = loop.simulate(T, options=opts)
        errors[label] = res.max_abs_error(50.0, T)
    for _ in range(repeats):
        for label, (loop, T, opts) in loops.items():
            t0 = time.perf_counter()
            loop.simulate(T, options=opts)
            times[label].append(time.perf_counter() - t0)
    rows = {k: {"median_s": float(np.median(v)), "max_abs_error_50_end": errors[k]}
            for k, v in times.items()}
    ratios = {ex: rows[f"{ex} written with f = 0, g = 1"]["median_s"] / rows[ex]["median_s"]
              for ex in ("example1", "example2")}
    return {"rows": rows, "summary": {f"physical_over_paper_{ex}": round(r, 3)
                                      for ex, r in ratios.items()}}


def markdown(res: dict) -> str:
    L = ["## Plants in their own units (`benchmarks/speed/physical.py`)", "",
         "The paper's examples as shipped against the same files with `known = \"0\"`, "
         "`coupling = \"1\"` written out; timed interleaved, median of the repeats.", "",
         "| loop | median time | max \\|e\\| over [50, end] |", "|---|---|---|"]
    for label, r in res["rows"].items():
        L.append(f"| {label} | {1e3 * r['median_s']:.1f} ms | {r['max_abs_error_50_end']:.4g} |")
    L += [""] + [f"- {k}: {v}" for k, v in res["summary"].items()] + [""]
    return "\n".join(L)


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    print(markdown(run({"repeats": ap.parse_args().repeats})))
