"""Reading large or hostile scenario files: time and peak memory until each is read or refused.

Each file is Example 2's scenario with one field made large: a basic string, a multi-line
string, a literal string, an array of numbers, all just under the size limit, and one of
50 MB (refused by its size); and hostile ones: a table header of 60 000 dotted parts, inline
tables nested 5 000 deep, a reference of 9 000 characters of numbers, a flat sum of 2 900
terms (read) and one of 3 333 (refused), 400 nested parentheses. Each is loaded in a fresh
process (``rabc.load_scenario``); the benchmark records its wall time and peak RSS against the
targets (2 s, 300 MB), and the CPU time of the load itself (the imports excluded) against
1 CPU-s.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S, TARGET_MB, TARGET_CPU_S = 2.0, 300.0, 1.0

_CHILD = """
import re, sys, time
from rabc import load_scenario
t0 = time.process_time()
try:
    load_scenario(sys.argv[1])
    out = "read"
except ValueError as exc:
    out = "refused: " + str(exc)[:120]
cpu = time.process_time() - t0
hwm = re.search(r"VmHWM:\\s+(\\d+)", open("/proc/self/status").read())  # peak RSS, kB
print(hwm.group(1) if hwm else "", f"{cpu:.4f}", out)
"""


def _files(folder: Path) -> dict[str, Path]:
    from rabc.scenarios.files import MAX_BYTES, packaged

    base = re.sub(r"^(name|description) = .*\n|^\[metrics\][^\n]*\n(windows = .*\n)?", "",
                  packaged("example2").read_text(), flags=re.M)
    room = MAX_BYTES - len(base) - 200
    bodies = {  # a valid field made large, and an array the schema refuses after parsing
        "basic string at the limit": f'name = "big"\ndescription = "{"a" * room}"\n',
        "multi-line string at the limit":
            f'name = "big"\ndescription = """\n{"ab" * (room // 2)}"""\n',
        "literal string at the limit": f"name = 'big'\ndescription = '{'a' * room}'\n",
        "array of numbers at the limit":
            'name = "big"\n[metrics]\nwindows = [' + "1," * (room // 2) + "1]\n",
        "50 MB basic string": f'name = "big"\ndescription = "{"a" * 50_000_000}"\n',
        "table header of 60 000 dotted parts":
            'name = "deep"\n[metrics.' + ".".join(["a"] * 60_000) + ']\nq = 1\n',
        "inline tables nested 5 000 deep":
            'name = "deep"\n[metrics]\nq = ' + "{ a = " * 5000 + "1" + " }" * 5000 + "\n",
    }
    ref = 'expression = "atan(sin(t)) * (1 - exp(-0.01*t^3))"'
    assert ref in base
    expressions = {  # the reference replaced
        "reference of 9 000 characters of numbers":
            "0 * (" + "+".join(f"{i}.25" for i in range(1200)) + ") + sin(t)",
        "reference: flat sum of 2 900 terms": "+".join(["t"] * 2900),
        "reference: flat sum of 3 333 terms": "+".join(["t"] * 3333),
        "reference: 400 nested parentheses": "(" * 400 + "t" + ")" * 400,
    }
    out = {}
    for k, (label, body) in enumerate(bodies.items()):
        p = folder / f"big{k}.toml"
        p.write_text(body + base)
        out[label] = p
    for k, (label, expr) in enumerate(expressions.items()):
        p = folder / f"expr{k}.toml"
        p.write_text('name = "expr"\n' + base.replace(ref, f'expression = "{expr}"'))
        out[label] = p
    return out


#: the smoke run's files: one read at the size limit, one refused by its size, one by its form
QUICK = ("array of numbers at the limit", "50 MB basic string",
         "reference: flat sum of 3 333 terms")


def run(options: dict | None = None) -> dict:
    """Every file, each in a fresh process (with ``quick``, those of :data:`QUICK`)."""
    quick = bool((options or {}).get("quick"))
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, path in _files(Path(tmp)).items():
            if quick and label not in QUICK:
                continue
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", _CHILD, str(path)],
                                  capture_output=True, text=True, timeout=600)
            wall = time.perf_counter() - t0
            rss, cpu, outcome = (proc.stdout.strip().split(" ", 2) + ["", ""])[:3]
            rows[label] = {"bytes": path.stat().st_size, "wall_s": round(wall, 3),
                           "cpu_s": float(cpu) if cpu else None,
                           "peak_rss_mb": round(int(rss) / 1024, 1) if rss.isdigit() else None,
                           "outcome": outcome or proc.stderr.strip()[-200:]}
    worst_s = max(r["wall_s"] for r in rows.values())
    worst_mb = max(r["peak_rss_mb"] or float("inf") for r in rows.values())
    worst_cpu = max(r["cpu_s"] if r["cpu_s"] is not None else float("inf")
                    for r in rows.values())
    return {"files": rows, "summary": {
        "scenario_file_worst_wall_s": worst_s, "scenario_file_worst_peak_rss_mb": worst_mb,
        "scenario_file_worst_cpu_s": worst_cpu,
        "scenario_file_ok": (worst_s <= TARGET_S and worst_mb <= TARGET_MB
                             and worst_cpu <= TARGET_CPU_S)}}


def markdown(res: dict) -> str:
    L = ["## Large scenario files (`benchmarks/robustness/scenario_files.py`)", "",
         "Each file loaded in a fresh process until it is read or refused (targets: "
         f"{TARGET_S:g} s, {TARGET_MB:g} MB, {TARGET_CPU_S:g} CPU-s; wall time of the process, "
         "start-up and imports included, its peak RSS, and the CPU time of the load alone).",
         "", "| file | bytes | wall | load CPU | peak RSS | outcome |",
         "|---|---|---|---|---|---|"]
    for label, r in res["files"].items():
        L.append(f"| {label} | {r['bytes']:,} | {r['wall_s']:.2f} s | {r['cpu_s']:.3f} s | "
                 f"{r['peak_rss_mb']:.0f} MB | {r['outcome'].replace('|', '/')} |")
    return "\n".join(L + [""])


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
