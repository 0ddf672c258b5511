"""Benchmark of the shipped campaign ``campaign-example2`` (1000 runs of Example 2).

Measures, and prints as JSON:

- the wall time of ``rabc campaign campaign-example2`` with the default backend (a local
  process pool over every core), from a fresh output folder, and the peak memory of the whole
  process tree (the command and its workers, resident set sizes summed, sampled every 0.1 s);
- a serial loop over the same drawn runs on one built loop in this process (``--serial-runs``
  of them, extrapolated to the campaign's size), and the ratio serial / parallel; both use the
  compiled loop like the campaign's workers (``--no-compile``: CasADi's interpreter);
- the same serial loop with CVODES in CasADi's interface (``integrator="casadi"``) beside the
  default path (rabc's native driver where SUNDIALS is found), the two interleaved in rounds,
  and the ratio of their per-run times;
- the CPU seconds of the whole tree (sampled, so a lower bound by at most 0.1 s per
  process): on a machine shared with other work the wall time depends on the load, the CPU
  time much less;
- the agreement of the campaign's metrics (output grid ``[campaign] dt``) with the same runs on
  the grid dt = 0.01 of ``rabc simulate``, for ``--check-runs`` runs: the largest relative
  difference of each metric.

The machine's load average is recorded before and after: on a shared machine the timings
depend on it.

Run:  PYTHONPATH=src python -m benchmarks.campaigns.campaign [--serial-runs 200] \
      [--check-runs 5]
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CAMPAIGN = "campaign-example2"


def _sample(proc, cpu: dict) -> int:
    """Summed RSS of the process tree now; records each process's CPU seconds in ``cpu``."""
    import psutil

    total = 0
    try:
        procs = [proc, *proc.children(recursive=True)]
    except psutil.Error:
        return 0
    for p in procs:
        try:
            with p.oneshot():
                total += p.memory_info().rss
                t = p.cpu_times()
                cpu[p.pid] = max(cpu.get(p.pid, 0.0), t.user + t.system)
        except psutil.Error:
            pass
    return total


def campaign_wall(out: Path, workers: int | None = None, compiled: bool = True,
                  scenario: str = CAMPAIGN) -> dict:
    """Run the campaign through the CLI; wall time and peak memory of the tree."""
    import psutil

    cmd = [sys.executable, "-m", "rabc", "campaign", scenario, "--out", str(out),
           "--no-progress"]
    if workers:
        cmd += ["--workers", str(workers)]
    if not compiled:
        cmd += ["--no-compile"]
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ps = psutil.Process(proc.pid)
    peak, cpu = 0, {}
    while proc.poll() is None:
        peak = max(peak, _sample(ps, cpu))
        time.sleep(0.1)
    wall = time.perf_counter() - t0
    stdout, stderr = proc.communicate()
    if proc.returncode != 0:
        raise SystemExit(f"rabc campaign failed ({proc.returncode}): {stderr.strip()}")
    return {"wall_s": wall, "peak_rss_mb": peak / 2**20,
            "cpu_s_tree": sum(cpu.values()), "cpu_s_main": cpu.get(proc.pid, 0.0),
            "processes": len(cpu), "stdout": stdout.strip()}


def serial_loop(n: int, compiled: bool = True, integrator: str = "auto",
                first: int = 0, scenario: str = CAMPAIGN) -> dict:
    """The drawn runs ``first … first + n - 1``, one after the other on one built loop in this
    process (built by the first call, as a worker does; later calls reuse it)."""
    from rabc.campaign import campaign_def, campaign_options
    from rabc.campaign.worker import run_one, runner
    from rabc.scenarios import load

    sc = load(scenario)
    cd = campaign_def(sc)
    design = cd.design()[first:first + n]
    t0 = time.perf_counter()
    opts = campaign_options(sc, None if compiled else False).replace(integrator=integrator)
    r = runner(sc, opts)  # as the workers do
    c0 = time.process_time()
    rows = [run_one(r, first + i, v) for i, v in enumerate(design)]
    cpu = time.process_time() - c0
    wall = time.perf_counter() - t0
    bad = [row for row in rows if not row.ok]
    return {"runs": n, "compiled": r.loop.library(r.options.compiled) is not None,
            "native": r.loop.native(r.options.integrator, r.options.compiled) is not None,
            "wall_s": wall, "per_run_s": wall / n, "cpu_per_run_s": cpu / n,
            "extrapolated_s": wall / n * cd.total, "not_ok": len(bad)}


def native_vs_casadi(n: int, rounds: int = 4, scenario: str = CAMPAIGN) -> dict:
    """Per-run time of the default path and of CasADi's CVODES on the same drawn runs, in
    interleaved rounds of ``n // rounds`` runs each (loops built before timing)."""
    serial_loop(1, integrator="auto", scenario=scenario)
    serial_loop(1, integrator="casadi", scenario=scenario)
    per = max(1, n // rounds)
    wall = {"auto": 0.0, "casadi": 0.0}
    native = None
    for k in range(rounds):
        for integ in wall:
            r = serial_loop(per, integrator=integ, first=k * per, scenario=scenario)
            wall[integ] += r["wall_s"]
            native = r["native"] if integ == "auto" else native
    out = {"runs_each": per * rounds, "default_is_native": native,
           "per_run_s_default": wall["auto"] / (per * rounds),
           "per_run_s_casadi": wall["casadi"] / (per * rounds)}
    out["ratio"] = out["per_run_s_default"] / out["per_run_s_casadi"]
    return out


def grid_agreement(n: int, scenario: str = CAMPAIGN) -> dict:
    """Largest relative difference of each metric: campaign grid vs dt = 0.01."""
    from rabc.campaign import campaign_def
    from rabc.scenarios import ScenarioRunner, load

    sc = load(scenario)
    cd = campaign_def(sc)
    coarse = ScenarioRunner(sc, options=sc.options.replace(dt=cd.dt))
    fine = ScenarioRunner(sc, options=sc.options.replace(dt=0.01))
    worst: dict[str, float] = {}
    for values in cd.design()[:n]:
        a, b = coarse.run(values).metrics(sc.windows), fine.run(values).metrics(sc.windows)
        for k, va in a.columns():
            vb = b.column(k)
            if isinstance(va, float) and isinstance(vb, float) and math.isfinite(vb) and vb != 0:
                worst[k] = max(worst.get(k, 0.0), abs(va - vb) / abs(vb))
    return {"runs": n, "dt_campaign": cd.dt, "dt_reference": 0.01,
            "max_rel_diff": {k: float(f"{v:.3g}") for k, v in worst.items()}}


def measure(serial_runs: int = 200, check_runs: int = 5, workers: int | None = None,
            compiled: bool = True, scenario: str = CAMPAIGN) -> dict:
    """Every figure of the module docstring, for the campaign of ``scenario``."""
    load0 = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        par = campaign_wall(Path(tmp) / "campaign", workers, compiled, scenario)
    load1 = os.getloadavg()
    ser = serial_loop(serial_runs, compiled, scenario=scenario)
    nvc = None if not compiled else native_vs_casadi(serial_runs, scenario=scenario)
    agree = grid_agreement(check_runs, scenario)
    out = {
        "benchmark": "campaign-example2 (1000 runs of Example 2, default backend)",
        "cores": len(os.sched_getaffinity(0)),
        "loadavg_before": [round(x, 2) for x in load0],
        "loadavg_after": [round(x, 2) for x in load1],
        "parallel": par,
        "serial": ser,
        "ratio_serial_over_parallel": ser["extrapolated_s"] / par["wall_s"],
        "native_vs_casadi": nvc,
        # the target: the default path's per-run time over CasADi's CVODES (<= 0.4)
        "native_over_casadi_per_run": (nvc["ratio"] if nvc and nvc["default_is_native"]
                                       else None),
        # what the wall time would be with every core free: the workers' CPU time shared by
        # the cores, plus the calling process's (imports, draws, store, report). An estimate.
        "estimate_wall_s_on_free_cores": (par["cpu_s_tree"] - par["cpu_s_main"])
        / len(os.sched_getaffinity(0)) + par["cpu_s_main"],
        "target": {"wall_s_max": 20.0, "peak_rss_mb_max": 1024.0,
                   "wall_ok": par["wall_s"] <= 20.0, "memory_ok": par["peak_rss_mb"] < 1024.0},
        "grid_agreement": agree,
    }
    return out


def run(options: dict | None = None) -> dict:
    """The section of ``python -m benchmarks``; with ``quick``, the same measurements on the
    first 8 of the campaign's runs (4 serial runs, 2 checked)."""
    if not (options or {}).get("quick"):
        return measure()
    from rabc.scenarios import packaged

    with tempfile.TemporaryDirectory() as tmp:
        small = Path(tmp) / "campaign-quick.toml"
        small.write_text(f'base = "{packaged(CAMPAIGN).as_posix()}"\n'
                         'name = "campaign-quick"\n[campaign]\nruns = 8\n')
        out = measure(serial_runs=4, check_runs=2, scenario=str(small))
    out["benchmark"] += " (quick: 8 runs)"
    return out


def markdown(r: dict) -> str:
    """The section's text in BENCHMARKS.md."""
    par, ser, nvc = r["parallel"], r["serial"], r.get("native_vs_casadi")
    L = [f"## {r['benchmark']} (`benchmarks/campaigns/campaign.py`)", "",
         f"`rabc campaign` with the default backend on {r['cores']} cores (load average "
         f"{r['loadavg_before']} before, {r['loadavg_after']} after):", "",
         "| figure | measured | target |", "|---|---|---|",
         f"| wall time, fresh output folder | {par['wall_s']:.1f} s | <= "
         f"{r['target']['wall_s_max']:g} s |",
         f"| peak memory of the process tree | {par['peak_rss_mb']:.0f} MB | < "
         f"{r['target']['peak_rss_mb_max']:g} MB |",
         f"| CPU of the tree (sampled) | {par['cpu_s_tree']:.1f} s | |",
         f"| estimated wall time on free cores | {r['estimate_wall_s_on_free_cores']:.1f} s | |",
         f"| serial, one built loop: per run | {1e3 * ser['per_run_s']:.1f} ms "
         f"({ser['runs']} runs, {'compiled' if ser['compiled'] else 'interpreted'}) | |",
         f"| serial extrapolated ÷ parallel | {r['ratio_serial_over_parallel']:.2f} | |"]
    if nvc:
        path = "native CVODES" if nvc["default_is_native"] else "CasADi's CVODES"
        L.append(f"| per run: default path ({path}) ÷ CasADi's CVODES | {nvc['ratio']:.2f} "
                 f"({1e3 * nvc['per_run_s_default']:.1f} ms ÷ "
                 f"{1e3 * nvc['per_run_s_casadi']:.1f} ms, {nvc['runs_each']} runs each) "
                 "| <= 0.4 |")
    g = r["grid_agreement"]
    worst = sorted(g["max_rel_diff"].items(), key=lambda kv: -kv[1])[:4]
    L += ["", f"The campaign's metrics on its grid (dt = {g['dt_campaign']:g}) against the same "
          f"{g['runs']} runs on dt = {g['dt_reference']:g}, largest relative differences: "
          + ", ".join(f"{k} {v:.3g}" for k, v in worst) + ".", ""]
    return "\n".join(L)


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--serial-runs", type=int, default=200)
    ap.add_argument("--check-runs", type=int, default=5)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--no-compile", action="store_true", help="CasADi's interpreter only")
    args = ap.parse_args(argv)
    print(json.dumps(measure(args.serial_runs, args.check_runs, args.workers,
                             not args.no_compile), indent=2))


if __name__ == "__main__":
    main()
