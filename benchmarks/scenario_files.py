"""Reading large or hostile scenario files: time and peak memory until each is read or refused.

Each file is Example 2's scenario with one field made large: a basic string, a multi-line
string, a literal string, an array of numbers, all just under the size limit, and one of
50 MB (refused by its size). Each is loaded in a fresh process (``rabc.load_scenario``); the
benchmark records its wall time and peak RSS against the targets (2 s, 300 MB).
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

TARGET_S, TARGET_MB = 2.0, 300.0

_CHILD = """
import re, sys
from rabc import load_scenario
try:
    load_scenario(sys.argv[1])
    out = "read"
except ValueError as exc:
    out = "refused: " + str(exc)[:120]
hwm = re.search(r"VmHWM:\\s+(\\d+)", open("/proc/self/status").read())  # peak RSS, kB
print(hwm.group(1) if hwm else "", out)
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
    }
    out = {}
    for k, (label, body) in enumerate(bodies.items()):
        p = folder / f"big{k}.toml"
        p.write_text(body + base)
        out[label] = p
    return out


def run(options: dict | None = None) -> dict:
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, path in _files(Path(tmp)).items():
            t0 = time.perf_counter()
            proc = subprocess.run([sys.executable, "-c", _CHILD, str(path)],
                                  capture_output=True, text=True, timeout=600)
            wall = time.perf_counter() - t0
            rss, _, outcome = proc.stdout.strip().partition(" ")
            rows[label] = {"bytes": path.stat().st_size, "wall_s": round(wall, 3),
                           "peak_rss_mb": round(int(rss) / 1024, 1) if rss.isdigit() else None,
                           "outcome": outcome or proc.stderr.strip()[-200:]}
    worst_s = max(r["wall_s"] for r in rows.values())
    worst_mb = max(r["peak_rss_mb"] or float("inf") for r in rows.values())
    return {"files": rows, "summary": {
        "scenario_file_worst_wall_s": worst_s, "scenario_file_worst_peak_rss_mb": worst_mb,
        "scenario_file_ok": worst_s <= TARGET_S and worst_mb <= TARGET_MB}}


def markdown(res: dict) -> str:
    L = ["## Large scenario files (`benchmarks/scenario_files.py`)", "",
         "Each file loaded in a fresh process until it is read or refused (targets: "
         f"{TARGET_S:g} s, {TARGET_MB:g} MB; wall time of the process, start-up and imports "
         "included, and its peak RSS).", "",
         "| file | bytes | wall | peak RSS | outcome |", "|---|---|---|---|---|"]
    for label, r in res["files"].items():
        L.append(f"| {label} | {r['bytes']:,} | {r['wall_s']:.2f} s | "
                 f"{r['peak_rss_mb']:.0f} MB | {r['outcome'].replace('|', '/')} |")
    return "\n".join(L + [""])


if __name__ == "__main__":
    print(json.dumps(run(), indent=1))
