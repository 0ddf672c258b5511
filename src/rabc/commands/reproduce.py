"""``rabc reproduce``: re-run the paper's study and write figures, metrics and a report."""

from __future__ import annotations

import argparse
import sys
import time

from ..study.reproduce import reproduce

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("reproduce", help="re-run the paper's Examples 1 and 2",
                       description="Re-run the paper's comparative study and write "
                                   "fig1.png … fig9.png, metrics.csv and report.md into a "
                                   "folder.")
    p.add_argument("--out", default="rabc-out", help="output folder (default: rabc-out)")
    p.add_argument("--example", type=int, choices=(1, 2), action="append",
                   help="run only this example (may be repeated)")
    return p


def run(args) -> int:
    examples = args.example or [1, 2]
    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    study = reproduce(args.out, examples, progress=progress)
    for ex, res in study.runs.items():
        for name, r in res.items():
            status = "ok" if r.success else f"FAILED ({r.message})"
            print(f"example {ex} {name:6s} max|e| = {r.max_abs_error():.3e}  "
                  f"max|e|[70,80] = {r.max_abs_error(70, 80):.3e}  {status}")
    for claim in study.claims():
        print(f"{claim.verdict:15s} {claim.where}: {claim.statement}")
    print(f"wrote figures, {args.out}/metrics.csv and {args.out}/report.md in "
          f"{time.perf_counter() - t0:.1f} s")
    return 0
