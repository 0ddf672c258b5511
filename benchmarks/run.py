"""Run the rabc benchmark and write ``results.json`` and ``BENCHMARKS.md`` into a folder.

Usage (from the repository root)::

    python -m benchmarks                 # into benchmarks/out/
    python -m benchmarks --out DIR       # into DIR
    python -m benchmarks --update        # also replace benchmarks/results.json, BENCHMARKS.md
    python -m benchmarks --quick         # fewer repeats, orders up to 5: a smoke run

Sections: ``examples`` (Examples 1 and 2 against SciPy and python-control, the certificate's
cost, the steps of one CVODES session), ``profile`` (where the integration's time goes, with
``perf``), ``scaling`` (order n = 1 … 8 and the naive reference), ``memory`` (Example 2 alone
in a fresh process).
Sibling modules named in :data:`OPTIONAL_SECTIONS` are run when present: a module exposing
``run(options: dict) -> dict`` contributes that dict under its own name in ``results.json``
(and its ``"summary"`` entries at the top level, where they do not clash); if it has
``markdown(result: dict) -> str`` its text is added to ``BENCHMARKS.md`` (otherwise its JSON
is shown). A module without ``run`` is run as a script (``python benchmarks/<name>.py``) and
the JSON object it prints is merged the same way; without the module, a
``benchmarks/<name>.json`` it left behind is merged.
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
from pathlib import Path

if __package__ in (None, ""):  # python benchmarks/run.py
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    __package__ = "benchmarks"

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if (ROOT / "src" / "rabc").is_dir() and str(ROOT / "src") not in sys.path:
    sys.path.insert(0, str(ROOT / "src"))

#: sibling modules whose sections are included when they exist
OPTIONAL_SECTIONS = ("solver_settings", "campaign", "bench_step", "scenario_files",
                     "refusals", "physical", "cf_rabc", "cf_tuned", "adaptation",
                     "health_metrics")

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


def load() -> list[float] | None:
    try:
        return [round(x, 2) for x in os.getloadavg()]
    except OSError:
        return None


def _optional_sections(options: dict, log) -> dict:
    """Run the sibling benchmark modules that exist; see the module docstring."""
    found = {}
    for name in OPTIONAL_SECTIONS:
        path = HERE / f"{name}.py"
        mod, data = None, None
        if path.is_file():
            log(f"section {name} …")
            try:
                mod = importlib.import_module(f"benchmarks.{name}")
            except Exception as exc:
                data = {"error": f"import failed: {type(exc).__name__}: {exc}"}
            if mod is not None and hasattr(mod, "run"):
                data = mod.run(dict(options))
            elif mod is not None:
                data = _run_script(path)
        elif (HERE / f"{name}.json").is_file():
            data = json.loads((HERE / f"{name}.json").read_text())
        if data is not None:
            found[name] = (mod, data)
    return found


def _run_script(path: Path) -> dict:
    """Run a sibling script that prints one JSON object; return it (or the error)."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT / "src"), str(ROOT)]
                                        + [p for p in env.get("PYTHONPATH", "").split(os.pathsep)
                                           if p])
    proc = subprocess.run([sys.executable, str(path)], capture_output=True, text=True, env=env,
                          cwd=ROOT, timeout=3600)
    if proc.returncode != 0:
        return {"error": f"exit status {proc.returncode}", "stderr": proc.stderr[-2000:]}
    text = proc.stdout
    try:
        return json.loads(text[text.index("{"):])
    except ValueError:
        return {"error": "no JSON object in its output", "stdout": text[-2000:]}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks", description=__doc__.split("\n")[0])
    ap.add_argument("--repeats", type=int, default=5, help="timed repeats per example (>= 5)")
    ap.add_argument("--max-order", type=int, default=8, help="highest order of the scaling")
    ap.add_argument("--sim-max-order", type=int, default=8,
                    help="highest order that gets the 10 s simulation")
    ap.add_argument("--naive-max-order", type=int, default=6,
                    help="highest order of the naive reference")
    ap.add_argument("--sections", default="examples,profile,scaling,memory,optional",
                    help="comma-separated subset of examples,profile,scaling,memory,optional")
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 3 repeats, orders up to 5 (not for the record)")
    ap.add_argument("--out", default=str(HERE / "out"),
                    help="folder for results.json and BENCHMARKS.md (default benchmarks/out)")
    ap.add_argument("--update", action="store_true",
                    help="also write the tracked benchmarks/results.json and BENCHMARKS.md")
    args = ap.parse_args(argv)
    if args.quick:
        args.repeats, args.max_order = 3, min(args.max_order, 5)
        args.sim_max_order = min(args.sim_max_order, 5)
        args.naive_max_order = min(args.naive_max_order, 5)
    elif args.repeats < 5:
        ap.error("--repeats must be >= 5 for a recorded run (use --quick for a smoke run)")
    sections = {s.strip() for s in args.sections.split(",") if s.strip()}
    unknown = sections - {"examples", "profile", "scaling", "memory", "optional"}
    if unknown:
        ap.error(f"unknown section(s) {sorted(unknown)}")

    from . import examples, memory, profile, report, scaling

    def log(msg: str) -> None:
        print(msg, flush=True)

    res: dict = {"machine": machine(), "load_before": load(),
                 "started": time.strftime("%Y-%m-%d %H:%M:%S"), "command": RERUN,
                 "quick": bool(args.quick)}
    t_all = time.perf_counter()
    if "memory" in sections:
        log("memory: example 2 in a fresh process …")
        res["ex2_fresh_process"] = memory.fresh_process_rss("default")
        res["ex2_fresh_process_interpreted"] = memory.fresh_process_rss("interpreted")
    if "examples" in sections:
        for ex in (1, 2):
            log(f"example {ex} …")
            r = examples.bench_example(ex, repeats=args.repeats, log=log)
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
        res["steps_vs_single_call"]["third_order"] = examples.third_order_steps()
        res["peak_rss_mb_after_examples"] = memory.peak_rss_mb()
    if "profile" in sections:
        log("profile: where the integration's time goes (perf) …")
        res["profile"] = {f"example{ex}": profile.callback_overhead(ex, 100 if args.quick
                                                                    else 300)
                          for ex in (1, 2)}
        log("profile: the cost of CasADi's CPU-clock reads …")
        res["cpu_clock"] = {f"example{ex}": profile.cpu_clock_cost(ex, 30 if args.quick else 100)
                            for ex in (1, 2)}
    if "scaling" in sections:
        rows, keep = [], {}
        for n in range(1, args.max_order + 1):
            log(f"order {n} …")
            row = scaling.measure_order(n, sim=n <= args.sim_max_order,
                                        naive=n <= args.naive_max_order, keep=keep)
            row["peak_rss_mb_so_far"] = memory.peak_rss_mb()
            rows.append(row)
            log("  " + ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                                 for k, v in row.items() if k != "sim10_message"))
        for row in rows:
            row["law_instructions_K3"] = scaling.instructions_fixed_K(row["n"], 3)
        log("evaluation timing, all orders in turn …")
        scaling.interleaved_eval(rows, keep)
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
    extra_md = []
    if "optional" in sections:
        for name, (mod, data) in _optional_sections({"quick": args.quick}, log).items():
            res[name] = data
            for k, v in (data.get("summary") or {}).items():
                res.setdefault(k, v)
            if mod is not None and hasattr(mod, "markdown"):
                extra_md.append(mod.markdown(data))
            else:
                extra_md.append(report.generic_section(name, data))
    res["load_after"] = load()
    res["total_s"] = time.perf_counter() - t_all
    res["targets"] = report.targets(res)
    text_json = json.dumps(res, indent=2, default=_jsonable) + "\n"
    text_md = report.markdown(res, extra_md)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    places = [(out / "results.json", out / "BENCHMARKS.md")]
    if args.update:
        places.append((HERE / "results.json", ROOT / "BENCHMARKS.md"))
    for jpath, mpath in places:
        atomic_write_text(jpath, text_json)
        atomic_write_text(mpath, text_md)
        log(f"wrote {jpath} and {mpath}")
    for t in res["targets"]:
        log(f"  {'met ' if t['met'] else 'MISS' if t['met'] is False else 'n/a '}  "
            f"{t['target']}: {t['measured']}")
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
