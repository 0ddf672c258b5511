"""CPU time of every refusal of the bad-input catalogue (:mod:`benchmarks.robustness.catalogue`,
whose refusals ``tests/test_catalogue.py`` checks).

Each case is run twice in this process, and its CPU time (``time.process_time``) recorded each
time: the first pass (cold) includes the imports and the loop of Example 2 that the catalogue
builds once for the cases that need it; the second (warm) is the refusal itself. Target: the
worst warm refusal takes at most 1 CPU-s.
"""

from __future__ import annotations

import contextlib
import io
import json
import tempfile
import time
from pathlib import Path

TARGET_CPU_S = 1.0


def _refuse(case, tmp: Path) -> str:
    with contextlib.redirect_stderr(io.StringIO()), contextlib.redirect_stdout(io.StringIO()):
        if case.argv is not None:
            import rabc.cli
            code = rabc.cli.main(case.argv(tmp))
            return "refused" if code == 2 else f"exit status {code}"
        try:
            case.call(tmp)
        except BaseException as exc:
            return "refused" if isinstance(exc, case.exc) else type(exc).__name__
    return "not refused"


def run(options: dict | None = None) -> dict:
    from .catalogue import CASES

    rows = {}
    for rep in range(2):  # a warm-up pass, then the measured one
        for case in CASES:
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.process_time()
                outcome = _refuse(case, Path(tmp))
                cpu = time.process_time() - t0
            if rep:
                rows[case.id].update({"cpu_s": round(cpu, 4), "outcome": outcome})
            else:
                rows[case.id] = {"cold_cpu_s": round(cpu, 4)}
    worst = max(rows, key=lambda k: rows[k]["cpu_s"])
    return {"cases": rows, "summary": {
        "refusals": len(rows), "refusal_worst_cpu_s": rows[worst]["cpu_s"],
        "refusal_worst_case": worst,
        "refusal_worst_cold_cpu_s": max(r["cold_cpu_s"] for r in rows.values()),
        "refusals_all_refused": all(r["outcome"] == "refused" for r in rows.values()),
        "refusal_ok": rows[worst]["cpu_s"] <= TARGET_CPU_S}}


def markdown(res: dict) -> str:
    s = res["summary"]
    slow = sorted(res["cases"].items(), key=lambda kv: -kv[1]["cpu_s"])[:5]
    L = ["## Refusals of the bad-input catalogue (`benchmarks/robustness/refusals.py`)", "",
         f"{s['refusals']} refusals of `benchmarks/robustness/catalogue.py`, each timed in CPU "
         f"seconds after a warm-up pass (target: {TARGET_CPU_S:g} s for the worst). Worst: "
         f"`{s['refusal_worst_case']}`, {s['refusal_worst_cpu_s']:.3f} CPU-s. The five "
         "slowest:", "", "| case | CPU | cold | outcome |", "|---|---|---|---|"]
    for k, r in slow:
        L.append(f"| {k} | {r['cpu_s']:.3f} s | {r['cold_cpu_s']:.3f} s | {r['outcome']} |")
    return "\n".join(L + [""])


if __name__ == "__main__":
    print(json.dumps(run()["summary"], indent=1))
