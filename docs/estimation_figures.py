"""Re-create the figure of the encoder tutorial (docs/tutorial-encoder.md; under a minute).

    PYTHONPATH=src python docs/estimation_figures.py [OUTDIR]

The shipped ``dc-motor-encoder`` loop, the arm released moving at 1 rad/s (which no estimator
knows: every estimate starts at rest), read five ways: every state by a sensor (a tachometer
added) and no estimator; the file's EKF from the encoder and the current; the high-gain
observer from the encoder alone with ε = 50, 20 and 5 ms. Then, for the text, the raw loop
with a quieter and a noisier tachometer.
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


def raw(tacho: float) -> Measurement:
    """Every state read directly: the encoder, a tachometer of noise ``tacho`` (rad/s; its
    resolution far below it: the law's path without an estimator rounds every state or
    none), the current sensor."""
    return Measurement(("q", "w", "i"), [1e-5, tacho, 5e-3], [count, 1e-6, 0.01])


runs = {
    "every state read directly (a tachometer added, σ = 0.02 rad/s), no estimator":
        (raw(0.02), None),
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
           "reversals_per_min_10_20": w["reversals_per_min"],
           "saturation_share": metric_values(r)["saturation_share"],
           "peak_current_error_0_0.3": peak}
    table[label] = row
    results.append(r)
    peak_txt = "" if peak is None else f", peak |î − i| over 0–0.3 s {peak:.2g} A"
    labels.append(f"{label}: max |e| 10–20 s {row['max_abs_error_10_20']:.2g} rad, "
                  f"TV(v)/sample {row['tv_per_sample_10_20']:.2g} V{peak_txt}")
    print(f"[{time.perf_counter() - t0:5.1f} s] {label}: {row}", flush=True)
fig = plots.fig_output_feedback(
    results, labels, windows=((0.0, 0.3), (10.0, 10.5)),
    title="DC-motor arm, 1 ms, released at 1 rad/s: the command and the error with each "
          "estimator")
plots.save(fig, out / "estimators_dc_motor.png")
for tacho in (0.005, 0.05):
    w = metric_values(simulate_sampled(loop, 20.0, options=opts, measurement=raw(tacho)),
                      (10.0, 20.0))
    table[f"no estimator, tachometer σ = {tacho:g} rad/s"] = {
        k: w[k] for k in ("max_abs_error", "tv_per_sample", "reversals_per_min")}
print(json.dumps(table, indent=1))
