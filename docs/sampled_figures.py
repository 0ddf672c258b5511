"""Re-create the figures and the table of docs/sampled-data.md (about 4 minutes on one core).

    PYTHONPATH=src python docs/sampled_figures.py [OUTDIR]
"""

import csv
import dataclasses
import json
import sys
import time
from pathlib import Path

from rabc import plots, simulate_sampled, ts_sweep
from rabc.study import example2

out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img")
out.mkdir(parents=True, exist_ok=True)
t0 = time.perf_counter()


def say(msg: str) -> None:
    print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)


loop = example2.loop("rabc")
cont = loop.simulate(80.0, rtol=1e-10, atol=1e-12)
say(f"continuous: max|e|[50,80] = {cont.max_abs_error(50, 80):.4g}")
s1 = simulate_sampled(loop, 80.0, Ts=1e-3)
say(f"sampled Ts=1e-3: max|e|[50,80] = {s1.max_abs_error(50, 80):.4g}")
plots.save(plots.fig_sampled_vs_continuous(s1, cont), out / "sampled_vs_continuous.png")

sweeps = [
    ts_sweep(loop, continuous=cont, label="Euler, no delay", progress=say),
    ts_sweep(loop, continuous=cont, method="rk4", label="RK4 adaptation, no delay",
             progress=say),
    ts_sweep(loop, continuous=cont, delay=True, label="Euler, one-sample delay", progress=say),
    ts_sweep(loop, continuous=cont, guard=False, label="Euler, no delay, no guards",
             progress=say),
]
plots.save(plots.fig_ts_sweep(sweeps, title="Example 2, RABC: tracking against Ts"),
           out / "ts_sweep.png")
rows = [dict(sweep=sw.label, **dataclasses.asdict(row)) for sw in sweeps for row in sw.rows()]
with open(out / "ts_sweep.csv", "w", newline="") as fh:
    w = csv.DictWriter(fh, fieldnames=list(rows[0]))
    w.writeheader()
    w.writerows(rows)
print(json.dumps({"continuous": cont.max_abs_error(50, 80),
                  "sampled_1ms": s1.max_abs_error(50, 80),
                  "messages": {sw.label: sw.messages for sw in sweeps}}, indent=1))
say("done")
