"""A campaign or tune that holds still at a known point, for the tests that kill or interrupt
one: in the process that records the runs, :func:`hold_after` makes the store's ``n``-th write
print ``stored n`` on standard output and then wait until a signal ends the wait (SIGKILL, or
SIGINT, which raises ``KeyboardInterrupt`` there as anywhere). A test reads that line instead
of polling the store, so that it stops the run at exactly ``n`` stored runs."""

from __future__ import annotations

import os
import select
import subprocess
import sys
import threading
from pathlib import Path

import rabc

#: ``PYTHONPATH`` for a subprocess that imports rabc and this module
PYTHONPATH = os.pathsep.join([str(Path(rabc.__file__).parents[1]), str(Path(__file__).parent)])


def hold_after(n: int) -> None:
    """Make the ``n``-th write of every :class:`~rabc.campaign.store.Store` of this process
    announce itself and then wait for a signal."""
    from rabc.campaign.store import Store

    put, count = Store.put, [0]

    def put_then_hold(self, *args, **kwargs):
        put(self, *args, **kwargs)
        count[0] += 1
        if count[0] == n:
            print(f"stored {n}", flush=True)
            threading.Event().wait()  # until a signal: SIGKILL, or SIGINT's KeyboardInterrupt

    Store.put = put_then_hold


def command(n: int, argv: list[str]) -> list[str]:
    """The command line of ``rabc ARGV`` that holds after ``n`` stored runs (SIGINT set to
    raise ``KeyboardInterrupt``, as in a terminal: a process started in the background by a
    shell, as a CI job may be, inherits it ignored)."""
    code = ("import signal, sys; signal.signal(signal.SIGINT, signal.default_int_handler); "
            f"from hold import hold_after; hold_after({n}); from rabc.cli import main; "
            "sys.exit(main(sys.argv[1:]))")
    return [sys.executable, "-c", code, *argv]


def wait_until_held(proc: subprocess.Popen, n: int, timeout: float = 300.0) -> None:
    """Wait for ``proc`` (started with ``stdout=PIPE``, text) to report ``n`` stored runs."""
    ready, _, _ = select.select([proc.stdout], [], [], timeout)
    line = proc.stdout.readline() if ready else "(nothing within the timeout)"
    assert line == f"stored {n}\n", f"the run did not hold after {n} stored runs: {line!r}"
