"""``rabc reproduce``: re-run the paper's study and write figures, metrics and a report."""

from __future__ import annotations

import argparse
import sys
import time

from ..analysis.verdict import verdict
from ..study.reproduce import certify_cases, reproduce
from ._exit import EXIT_CHECK_FAILED, exit_statuses

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser("reproduce", help="re-run the paper's Examples 1 and 2",
                       epilog=exit_statuses(
                           "every run reached t_final and every check of it held (a claim "
                           "of the paper not reproduced is reported, not an error)",
                           "a run stopped early or a check of it did not hold; every "
                           "output was still written"),
                       description="Re-run the paper's comparative study and write "
                                   "fig1.png … fig9.png, metrics.csv and report.md into a "
                                   "folder. Every run is certified; the exit status is 1 "
                                   "when a run stops early or a check of it fails. A claim "
                                   "of the paper that is not reproduced is a finding, "
                                   "reported, not an error.")
    p.add_argument("--out", default="rabc-out", help="output folder (default: rabc-out)")
    p.add_argument("--example", type=int, choices=(1, 2), action="append",
                   help="run only this example (may be repeated)")
    p.add_argument("--certify", action="store_true",
                   help="also run the certification cases (a third-order plant with an "
                        "asymmetric dead-zone, RABC and CF-RABC) and write certification.csv; "
                        "the paper's study is unchanged")
    return p


def run(args) -> int:
    examples = args.example or [1, 2]
    t0 = time.perf_counter()

    def progress(msg: str) -> None:
        print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", file=sys.stderr, flush=True)

    study = reproduce(args.out, examples, progress=progress)
    failed = []
    for ex, res in study.runs.items():
        for name, run in res.items():
            v, r = verdict(run, study.loops[ex][name].law), run.result
            if not v.ok:
                failed.append(f"example {ex} {name}")
            print(f"example {ex} {name:6s} max|e| = {r.max_abs_error():.3e}  "
                  f"max|e|[70,80] = {r.max_abs_error(70, 80):.3e}  {v.line()}")
    for claim in study.checks():
        print(f"{claim.verdict:15s} {claim.where}: {claim.statement}"
              + (f" ({'; '.join(claim.missing)})" if claim.missing else ""))
    if args.certify:
        for name, (loop, run) in certify_cases(args.out, progress).items():
            v = verdict(run, loop.law)
            if not v.ok:
                failed.append(f"certification case {name}")
            print(f"certification {name:7s} {run.certificate.message}")
        print(f"wrote {args.out}/certification.csv")
    print(f"wrote figures, {args.out}/metrics.csv and {args.out}/report.md in "
          f"{time.perf_counter() - t0:.1f} s")
    if failed:
        print(f"rabc reproduce: a run stopped early or a check did not hold: "
              f"{', '.join(failed)} (exit status {EXIT_CHECK_FAILED})", file=sys.stderr)
        return EXIT_CHECK_FAILED
    return 0
