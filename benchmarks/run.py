"""Run rabc's benchmarks and write ``results.json`` and ``BENCHMARKS.md`` into a folder.

Usage (from the repository root)::

    python -m benchmarks                 # into benchmarks/out/
    python -m benchmarks --out DIR       # into DIR
    python -m benchmarks --update        # also replace benchmarks/results.json, BENCHMARKS.md
    python -m benchmarks --quick         # a smoke run of every section, tiny sizes
    python -m benchmarks --render        # BENCHMARKS.md again from benchmarks/results.json

The benchmarks are grouped by the question each answers:

- ``speed/``: how fast against peers and where the time goes: ``examples`` (Examples 1 and 2
  against SciPy and python-control, the certificate's cost, the steps of one CVODES session),
  ``profile`` (the integration's time, with ``perf``), ``memory`` (Example 2 alone in a fresh
  process), ``solver_settings`` (the CVODES settings), ``physical`` (the cost of the general
  plant class), ``certificate_cost`` (the certificate against its run, every case);
- ``scaling/``: how the law and its simulation grow with the order (n = 1 … 8, the naive
  reference);
- ``export/``: the exported C step (``c_step``), code size, stack and replay per target
  (``targets``), high-order C and the FMU in single precision (``c_and_fmu``, run by
  ``designs.cf_rabc`` and on its own);
- ``campaigns/``: the shipped 1000-run campaign, parallel and serial, the native integrator
  against CasADi's;
- ``robustness/``: refusals of bad input (``refusals``, over ``catalogue``), large or
  hostile scenario files (``scenario_files``) and hostile command lines run as a user would,
  each classified (``hostile``);
- ``designs/``: the designs' behaviour: ``adaptation`` under noise, ``cf_rabc`` against RABC,
  ``cf_tuned`` (both tuned), ``mutations`` (faults of both, judged by the certificate alone).

Sections ``examples``, ``profile``, ``scaling`` and ``memory`` are the core; every module of
:data:`SECTIONS` is a further section (``--sections optional`` runs them all, or name them):
it exposes ``run(options: dict) -> dict``, whose dict goes under the section's name in
``results.json`` (and its ``"summary"`` entries at the top level, where they do not clash), and
``markdown(result: dict) -> str`` for its text in ``BENCHMARKS.md`` (otherwise its JSON is
shown). ``options["quick"]`` asks for the smoke run: the same code paths at tiny sizes.
"""

from __future__ import annotations

import argparse
import importlib
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path

if __package__ in (None, ""):  # python benchmarks/run.py
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    __package__ = "benchmarks"

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if (ROOT / "src" / "rabc").is_dir() and str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

#: section name (its key in ``results.json``) -> module under ``benchmarks``
SECTIONS = {
    "solver_settings": "speed.solver_settings",
    "physical": "speed.physical",
    "campaign": "campaigns.campaign",
    "bench_step": "export.c_step",
    "estimator_cost": "export.estimator",
    "cross_targets": "export.targets",
    "scenario_files": "robustness.scenario_files",
    "refusals": "robustness.refusals",
    "hostile": "robustness.hostile",
    "cf_rabc": "designs.cf_rabc",
    "cf_tuned": "designs.cf_tuned",
    "adaptation": "designs.adaptation",
    "health_metrics": "speed.health_metrics",
    "certificate_cost": "speed.certificate_cost",
    "mutations": "designs.mutations",
}
CORE = ("examples", "profile", "scaling", "memory")

RERUN = "python -m benchmarks"


def machine() -> dict:
    import casadi
    import numpy
    import scipy

    info = {"nproc": os.cpu_count(), "platform": platform.platform(),
            "python": platform.python_version(), "casadi": casadi.__version__,
            "numpy": numpy.__version__, "scipy": scipy.__version__}
    try:
        import control

        info["python_control"] = control.__version__
    except ImportError:
        info["python_control"] = None
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                info["cpu"] = line.split(":", 1)[1].strip()
                break
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                info["memory_gb"] = round(int(line.split()[1]) / 1024**2, 1)
                break
    except OSError:
        pass
    return info


def commit() -> str | None:
    """The checkout's commit (with ``+`` if it has changes), None outside git."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT,
                              capture_output=True, text=True, timeout=30)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                               cwd=ROOT, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    if head.returncode != 0:
        return None
    return head.stdout.strip() + ("+" if dirty.stdout.strip() else "")


def load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _run_section(name: str, options: dict, log) -> dict:
    """The result of section ``name`` of :data:`SECTIONS` (``{"error": …}`` if it raised)."""
    log(f"section {name} …")
    t0 = time.perf_counter()
    try:
        data = importlib.import_module(f"benchmarks.{SECTIONS[name]}").run(dict(options))
    except Exception as exc:
        traceback.print_exc()
        data = {"error": f"{type(exc).__name__}: {exc}"}
    log(f"  {name}: {time.perf_counter() - t0:.1f} s")
    return data


def section_markdown(name: str, data: dict) -> str:
    """The text of section ``name`` in BENCHMARKS.md (its JSON if it failed or has none)."""
    from . import report

    mod = importlib.import_module(f"benchmarks.{SECTIONS[name]}")
    if "error" in data or not hasattr(mod, "markdown"):
        return report.generic_section(name, data, SECTIONS[name])
    return mod.markdown(data)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per example (>= 5)")
    ap.add_argument("--max-order", type=int, default=8, help="highest order of the scaling")
    ap.add_argument("--sim-max-order", type=int, default=8,
                    help="highest order that gets the 10 s simulation")
    ap.add_argument("--naive-max-order", type=int, default=6,
                    help="highest order of the naive reference")
    ap.add_argument("--sections", default="examples,profile,scaling,memory,optional",
                    help="comma-separated subset of examples, profile, scaling, memory, "
                         "optional (all of " + ", ".join(SECTIONS) + ") or any of these")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run of every section: tiny sizes, 1 repeat (not for the "
                         "record)")
    ap.add_argument("--render", action="store_true",
                    help="measure nothing: write BENCHMARKS.md again from "
                         "benchmarks/results.json (with --update, in place)")
    ap.add_argument("--out", default=str(HERE / "out"),
                    help="folder for results.json and BENCHMARKS.md (default benchmarks/out)")
    ap.add_argument("--update", action="store_true",
                    help="also write the tracked benchmarks/results.json and BENCHMARKS.md")
    args = ap.parse_args(argv)
    if args.render:
        return render(Path(args.out), args.update)
    if args.quick:
        args.repeats, args.max_order = 1, min(args.max_order, 3)
        args.sim_max_order = min(args.sim_max_order, 2)
        args.naive_max_order = min(args.naive_max_order, 2)
    elif args.repeats < 5:
        ap.error("--repeats must be >= 5 for a recorded run (use --quick for a smoke run)")
    sections = {s.strip() for s in args.sections.split(",") if s.strip()}
    unknown = sections - {*CORE, "optional", *SECTIONS}
    if unknown:
        ap.error(f"unknown section(s) {sorted(unknown)}")
    optional = [s for s in SECTIONS if s in sections or "optional" in sections]

    from . import report
    from .scaling import chain as scaling
    from .speed import examples, memory, profile

    def log(msg: str) -> None:
        print(msg, flush=True)

    res: dict = {"machine": machine(), "load_before": load(),
                 "started": time.strftime("%Y-%m-%d %H:%M:%S"), "command": RERUN,
                 "quick": bool(args.quick), "commit": commit()}
    t_all = time.perf_counter()
    if "memory" in sections:
        log(f"memory: example 2 in a fresh process … ({time.perf_counter() - t_all:.0f} s)")
        res["ex2_fresh_process"] = memory.fresh_process_rss("default")
        res["ex2_fresh_process_interpreted"] = memory.fresh_process_rss("interpreted")
    if "examples" in sections:
        for ex in (1, 2):
            log(f"example {ex} … ({time.perf_counter() - t_all:.0f} s)")
            r = examples.bench_example(ex, repeats=args.repeats, log=log,
                                       t_final=8.0 if args.quick else None)
            res[f"example{ex}"] = r
            res[f"ex{ex}_speedup_vs_scipy"] = r["speedup_rabc_vs_scipy"]
            res[f"ex{ex}_speedup_vs_python_control"] = r["speedup_rabc_vs_control"]
            res[f"ex{ex}_interpreted_speedup_vs_scipy"] = r["speedup_rabc_interpreted_vs_scipy"]
            res[f"ex{ex}_interpreted_speedup_vs_python_control"] = r[
                "speedup_rabc_interpreted_vs_control"]
            res[f"ex{ex}_certificate_overhead"] = r["certificate_overhead"]
            res[f"ex{ex}_agreement"] = r["agreement"]
            res.setdefault("steps_vs_single_call", {})[f"example{ex}"] = r["steps_vs_single_call"]
        log("third-order plant: steps against one CVODES call …")
        res["steps_vs_single_call"]["third_order"] = examples.third_order_steps(
            2.0 if args.quick else None)
        res["peak_rss_mb_after_examples"] = memory.peak_rss_mb()
    if "profile" in sections:
        log(f"profile: where the integration's time goes (perf) … "
            f"({time.perf_counter() - t_all:.0f} s)")
        profiled = (1,) if args.quick else (1, 2)
        res["profile"] = {f"example{ex}": profile.callback_overhead(ex, 10 if args.quick
                                                                    else 300)
                          for ex in profiled}
        log("profile: the cost of CasADi's CPU-clock reads …")
        res["cpu_clock"] = {f"example{ex}": profile.cpu_clock_cost(
            ex, *((5, 1) if args.quick else (100, 3))) for ex in profiled}
    if "scaling" in sections:
        rows, keep = [], {}
        budget = 0.002 if args.quick else 0.05  # s per timed call
        for n in range(1, args.max_order + 1):
            log(f"order {n} … ({time.perf_counter() - t_all:.0f} s)")
            row = scaling.measure_order(n, sim=n <= args.sim_max_order,
                                        naive=n <= args.naive_max_order, keep=keep,
                                        t_final=2.0 if args.quick else 10.0, budget_s=budget)
            row["peak_rss_mb_so_far"] = memory.peak_rss_mb()
            rows.append(row)
            log("  " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                 for k, v in row.items() if k != "sim10_message"))
        for row in rows:
            row["law_instructions_K3"] = scaling.instructions_fixed_K(row["n"], 3)
        log("evaluation timing, all orders in turn …")
        scaling.interleaved_eval(rows, keep, *((1, budget) if args.quick else ()))
        keep.clear()
        for key in ("synthesis_s", "eval_us", "rhs_eval_us", "law_instructions",
                    "law_instructions_K3",
                    "naive_instructions", "naive_eval_us", "sim10_s"):
            for row, g in zip(rows, scaling.growth(rows, key), strict=True):
                row[f"growth_{key}"] = g
        res["order_scaling"] = rows
        res["peak_rss_mb_after_scaling"] = memory.peak_rss_mb()
    res["peak_rss_mb_detail"] = {
        "examples": res.get("peak_rss_mb_after_examples"),
        "examples_and_scaling": res.get("peak_rss_mb_after_scaling"),
        "ex2_fresh_process": res.get("ex2_fresh_process", {}).get("peak_rss_mb"),
        "ex2_fresh_process_interpreted": res.get("ex2_fresh_process_interpreted", {}).get(
            "peak_rss_mb"),
    }
    # the figure with a target: Example 2 alone in a fresh process (whole process, MB)
    res["peak_rss_mb"] = res["peak_rss_mb_detail"]["ex2_fresh_process"]
    for name in optional:
        log(f"({time.perf_counter() - t_all:.0f} s)")
        res[name] = data = _run_section(name, {"quick": args.quick}, log)
        for k, v in (data.get("summary") or {}).items():
            res.setdefault(k, v)
    res["load_after"] = load()
    res["total_s"] = time.perf_counter() - t_all
    res["targets"] = report.targets(res)
    places = [Path(args.out)] + ([None] if args.update else [])
    write(res, places, log)
    for t in res["targets"]:
        log(f"  {'met ' if t['met'] else 'MISS' if t['met'] is False else 'n/a '}  "
            f"{t['target']}: {t['measured']}")
    failed = [s for s in optional if "error" in res[s]]
    if failed:
        log(f"failed: {', '.join(failed)}")
    return 1 if failed else 0


def write(res: dict, places: list[Path | None], log=print) -> None:
    """``results.json`` and ``BENCHMARKS.md`` of ``res`` into each folder of ``places`` (None:
    the tracked ``benchmarks/results.json`` and ``BENCHMARKS.md``)."""
    from . import report

    text_json = json.dumps(res, indent=2, default=_jsonable) + "\n"
    text_md = report.markdown(res, [section_markdown(s, res[s]) for s in SECTIONS if s in res])
    for place in places:
        jpath, mpath = ((HERE / "results.json", ROOT / "BENCHMARKS.md") if place is None
                        else (place / "results.json", place / "BENCHMARKS.md"))
        jpath.parent.mkdir(parents=True, exist_ok=True)
        atomic_write_text(jpath, text_json)
        atomic_write_text(mpath, text_md)
        log(f"wrote {jpath} and {mpath}")


def render(out: Path, update: bool) -> int:
    """BENCHMARKS.md from the tracked ``benchmarks/results.json``, measuring nothing."""
    from . import report

    res = json.loads((HERE / "results.json").read_text())
    res["targets"] = report.targets(res)
    write(res, [None] if update else [out])
    return 0


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file renamed into place."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(text)
    os.replace(tmp, path)


def _jsonable(o):
    import numpy as np

    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    return str(o)


if __name__ == "__main__":
    raise SystemExit(main())
