"""What the actuator-health and identifiability metrics cost a run.

Every run gets them (:mod:`rabc.simulation.metrics`): after the run, the plant's parameter
terms ``θ_m φ_im(x)`` and ``ẋ`` are evaluated at the sample instants
(:func:`rabc.simulation.health.health_inputs`, inside ``simulate``), and the metrics are
computed from them and the signals. Measured here against the run itself, as the median of a
few repeats on warm caches: the sampled ``tune-example2`` (1 ms, RK4 plant, noise, ``|v| <=
20``; 80 s, 10 s with ``quick``) and the continuous Example 2. The budget is 5 % of a sampled
run.

    python -m benchmarks.health_metrics [--quick]      # or in ``python -m benchmarks``
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

__all__ = ["BUDGET", "measure", "run"]

#: The most the health metrics may cost, as a share of a sampled run.
BUDGET = 0.05


def _median_time(fn, repeats: int) -> tuple[float, object]:
    times, out = [], None
    for _ in range(repeats):
        t = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t)
    return float(np.median(times)), out


def measure(name: str, simulate, loop, P, repeats: int) -> dict:
    """The run's wall time and that of its health metrics (the inputs taken inside the run,
    and the metrics computed from them), medians over ``repeats``."""
    from rabc.simulation.health import health_inputs
    from rabc.simulation.metrics import metric_values, sample_points

    simulate()  # warm: compiled code loaded, maps built
    t_run, res = _median_time(simulate, repeats)
    pts = sample_points(res)
    compiled = res.options.compiled
    t_in, _ = _median_time(lambda: health_inputs(loop, res.time, res.signals, P, pts,
                                                 compiled), repeats)
    # every metric of the row, the older ones included: an upper bound on the new columns' cost
    every, values = _median_time(lambda: metric_values(res), repeats)
    without = t_run - t_in  # the run as it was before the metrics
    return {"case": name, "points": int(res.time.size),
            "samples": int(res.stats.samples) or int(res.time.size),
            "run_s": t_run, "health_inputs_s": t_in, "health_metrics_s": every,
            "metric_values_s": every, "share": (t_in + every) / without,
            "metrics": len(values)}


def run(options: dict | None = None) -> dict:
    """Both cases; ``quick``: a 10 s sampled run and 3 repeats (else 80 s and 7)."""
    import rabc
    from rabc.scenarios import ScenarioRunner, load
    from rabc.study import example2

    quick = bool((options or {}).get("quick"))
    repeats = 3 if quick else 7
    t_final = 10.0 if quick else 80.0
    sc = load("tune-example2")
    runner = ScenarioRunner(sc)
    sampled_loop = runner.loop
    rows = [measure(f"tune-example2, sampled 1 ms, {t_final:g} s",
                    lambda: runner.run(t_final=t_final).result, sampled_loop,
                    sampled_loop.pack(), repeats)]
    loop = example2.loop("rabc")
    rows.append(measure("Example 2, continuous, 80 s", lambda: rabc.simulate(loop, 80.0),
                        loop, loop.pack(), repeats))
    sampled = rows[0]["share"]
    return {"rows": rows, "budget": BUDGET, "within_budget": bool(sampled <= BUDGET),
            "summary": {"health_metrics_share_of_sampled_run": sampled}}


def markdown(result: dict) -> str:
    lines = ["## Health metrics: their cost", "",
             "What the actuator-health and identifiability metrics add to a run: the plant's "
             "parameter terms at the sample instants (inside `simulate`) and the metrics from "
             f"them (medians on warm caches; the budget is {100 * result['budget']:g} % of a "
             "sampled run).", "",
             "| run | samples | run | terms | metrics | share of the run |",
             "|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['case']} | {r['samples']} | {r['run_s']:.3f} s | "
                     f"{1e3 * r['health_inputs_s']:.1f} ms | {1e3 * r['health_metrics_s']:.1f} ms"
                     f" | {100 * r['share']:.1f} % |")
    ok = "within" if result["within_budget"] else "**over**"
    return "\n".join(lines + ["", f"The sampled run's share is {ok} the budget.", ""])


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    res = run({"quick": ap.parse_args().quick})
    print(markdown(res))
    print(json.dumps(res["summary"]))
