"""Re-create the figure of the encoder tutorial (docs/tutorial-encoder.md; under a minute).

    PYTHONPATH=src python docs/estimation_figures.py [OUTDIR]

The shipped ``dc-motor-encoder`` loop, the arm released moving at 1 rad/s (which no estimator
knows: every estimate starts at rest), read five ways: every state by a sensor and no
estimator; the file's EKF from the encoder and the current; the high-gain observer from the
encoder alone with ε = 50, 20 and 5 ms.
"""

import json
import sys
import time
from importlib.resources import files
from math import pi
from pathlib import Path

import numpy as np

from rabc import EstimatorOptions, Measurement, plots, simulate_sampled
from rabc.scenarios import loads
from rabc.simulation.metrics import metric_values

out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img")
out.mkdir(parents=True, exist_ok=True)
t0 = time.perf_counter()
text = (files("rabc") / "scenarios" / "dc-motor-encoder.toml").read_text()
sc = loads(text.replace("x0 = [0.0, 0.0, 0.0]", "x0 = [0.0, 1.0, 0.0]"), "dc-motor-encoder")
loop, opts = sc.loop(), sc.sampled
count = 2 * pi / 4096                     # one encoder count (rad)
encoder = Measurement(("q",), 1e-5, count)
runs = {
    # the speed read at the resolution a difference of the encoder over one sample has
    "every state read directly, no estimator (speed to one count per sample, 1.53 rad/s)":
        (Measurement(("q", "w", "i"), [1e-5, 1e-5, 5e-3], [count, count / opts.Ts, 0.01]),
         None),
    "EKF from the encoder and the current (the file)": (sc.measurement, sc.estimator),
    "high-gain observer from the encoder, ε = 50 ms": (encoder, EstimatorOptions(
        "high-gain", epsilon=0.05)),
    "high-gain observer from the encoder, ε = 20 ms (default)": (encoder, EstimatorOptions(
        "high-gain")),
    "high-gain observer from the encoder, ε = 5 ms": (encoder, EstimatorOptions(
        "high-gain", epsilon=0.005)),
}
results, labels, table = [], [], {}
for label, (meas, est) in runs.items():
    r = simulate_sampled(loop, 20.0, options=opts, measurement=meas, estimator=est)
    w = metric_values(r, (10.0, 20.0))
    start = r.time <= 0.3
    peak = (float(np.max(np.abs(r["x3_hat"][start] - r["x3"][start])))
            if "x3_hat" in r.signals else None)
    row = {"max_abs_error_10_20": w["max_abs_error"], "tv_per_sample_10_20": w["tv_per_sample"],
           "saturation_share": metric_values(r)["saturation_share"],
           "peak_current_error_0_0.3": peak}
    table[label] = row
    results.append(r)
    peak_txt = "" if peak is None else f", peak |î − i| over 0–0.3 s {peak:.2g} A"
    labels.append(f"{label}: max |e| 10–20 s {row['max_abs_error_10_20']:.2g} rad, "
                  f"TV(v)/sample {row['tv_per_sample_10_20']:.2g} V{peak_txt}")
    print(f"[{time.perf_counter() - t0:5.1f} s] {label}: {row}", flush=True)
fig = plots.fig_output_feedback(
    results, labels, title="DC-motor arm, 1 ms, released at 1 rad/s: the command and the "
                           "error with each estimator")
plots.save(fig, out / "estimators_dc_motor.png")
print(json.dumps(table, indent=1))
