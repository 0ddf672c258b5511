"""The backend options (``--workers``, ``--scheduler``, ``--chunk-size``) of the commands that
run many simulations: campaign, tune and sensitivity."""

from __future__ import annotations

import argparse
import re

from ..campaign.backends import Backend
from ..errors import InputError

__all__ = ["add_backend_arguments", "backend_of"]


def add_backend_arguments(p: argparse.ArgumentParser) -> None:
    """Add ``--workers``, ``--scheduler`` and ``--chunk-size`` to ``p``."""
    p.add_argument("--workers", metavar="K", type=int, default=None,
                   help="local worker processes (default: every core; 1 runs in this process)")
    p.add_argument("--scheduler", metavar="ADDRESS", default=None,
                   help="run on a Dask cluster: the scheduler's address, e.g. tcp://host:8786")
    p.add_argument("--chunk-size", metavar="N", type=int, default=None,
                   help="runs per Dask task (default: about four tasks per worker thread)")


def backend_of(args: argparse.Namespace) -> Backend:
    """The :class:`~rabc.campaign.backends.Backend` of the parsed options (a bad value is
    refused naming its option)."""
    for flag, v in (("--workers", args.workers), ("--chunk-size", args.chunk_size)):
        if v is not None and v < 1:
            raise InputError(f"{flag} must be >= 1, got {v}")
    if args.scheduler is not None and not _ADDRESS.fullmatch(args.scheduler):
        raise InputError(f"--scheduler must be the address of a Dask scheduler, "
                         f"[PROTOCOL://]HOST:PORT with PROTOCOL one of {', '.join(_PROTOCOLS)} "
                         f"(e.g. tcp://host:8786), got {args.scheduler!r}")
    return Backend(workers=args.workers, scheduler=args.scheduler, chunk_size=args.chunk_size)


_PROTOCOLS = ("tcp", "tls", "ws", "wss", "ucx")
_ADDRESS = re.compile(r"(?:(?:" + "|".join(_PROTOCOLS) + r")://)?(?:[A-Za-z0-9_.-]+|"
                      r"\[[0-9A-Fa-f:.]+\]):\d{1,5}")
