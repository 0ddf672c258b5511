"""``rabc campaign-report DIR``: rebuild a campaign's summary and figures from its store."""

from __future__ import annotations

import argparse

from ..campaign import rebuild_report
from ._exit import exit_statuses

__all__ = ["add_parser", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "campaign-report", help="rebuild a campaign's summary.md and figures",
        epilog=exit_statuses("summary.md and the figures were written"),
        description="Rebuild summary.md and the figures of a campaign folder from its store "
                    "(campaign.sqlite), without running anything.")
    p.add_argument("dir", metavar="DIR", help="the campaign's output folder")
    return p


def run(args) -> int:
    files = rebuild_report(args.dir)
    print(f"wrote {', '.join(files)} to {args.dir}")
    return 0
