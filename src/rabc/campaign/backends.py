"""Where a campaign's runs execute: a local process pool, or a Dask cluster.

Both send chunks of ``(idx, values)`` to :func:`~rabc.campaign.worker.run_items` and hand each
finished :class:`~rabc.campaign.record.RunRecord` to ``record`` in the calling process, which
commits it to the store. :class:`Backend` says which, with its settings.
"""

from __future__ import annotations

import math
import multiprocessing
import multiprocessing.util
import os
import shutil
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from ..errors import ParameterError
from ..scenarios import Scenario
from ..simulation.options import SimOptions
from .record import RunRecord, RunStatus
from .worker import run_items, runner

__all__ = ["DASK_CONNECT_TIMEOUT", "Backend", "run_dask", "run_local", "start_method"]

#: How long to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT = "20s"

Record = Callable[[RunRecord], None]

_LOCAL: dict = {}


@dataclass(frozen=True)
class Backend:
    """Where the runs of a campaign, a tune or a sensitivity analysis execute.

    Attributes
    ----------
    workers : int, optional
        Local worker processes (default: every core); ``1`` runs in this process.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); then ``workers`` is ignored.
    chunk_size : int, optional
        Runs per Dask task (default: about four tasks per worker thread, at most 50 runs).
    mp_context : str, optional
        How local workers start (``fork``, ``forkserver``, ``spawn``); default: ``fork`` on
        Linux when this process runs no other thread, else ``forkserver`` where available.

    Examples
    --------
    >>> Backend(workers=2).workers
    2
    >>> Backend(workers=0)
    Traceback (most recent call last):
    ...
    rabc.errors.ParameterError: workers must be >= 1, got 0
    """

    workers: int | None = None
    scheduler: str | None = None
    chunk_size: int | None = None
    mp_context: str | None = None

    def __post_init__(self) -> None:
        for name in ("workers", "chunk_size"):
            v = getattr(self, name)
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise ParameterError(name, f"{name} must be >= 1, got {v!r}")
        if self.mp_context not in (None, *multiprocessing.get_all_start_methods()):
            raise ParameterError("mp_context", f"mp_context must be one of "
                                 f"{', '.join(multiprocessing.get_all_start_methods())}, "
                                 f"got {self.mp_context!r}")


def _watch_parent(main: int, mp_tmp: str | None) -> None:
    """Exit this worker soon after the process that started the pool is gone (killed, even
    with SIGKILL, so that no idle worker is left behind), removing the temporary folder of
    multiprocessing that the dead process can no longer remove (the forkserver's socket)."""
    first = os.getppid()  # the main process, or the forkserver it started
    while True:
        time.sleep(0.5)
        try:
            os.kill(main, 0)
            alive = os.getppid() == first
        except (ProcessLookupError, PermissionError):  # gone (or the pid was reused)
            alive = False
        if not alive:
            if mp_tmp:
                shutil.rmtree(mp_tmp, ignore_errors=True)
            os._exit(0)


def _local_init(scenario: Scenario, options: SimOptions, parent: int,
                mp_tmp: str | None = None) -> None:
    # Ctrl-C reaches the whole process group; it is the parent's to handle (it stops the
    # workers), so that no run is cut short and recorded as failed
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_watch_parent, args=(parent, mp_tmp), daemon=True).start()
    _LOCAL["args"] = (scenario, options)
    runner(scenario, options)  # build the loop once per worker process


def _local_run(items: list) -> list[RunRecord]:
    return run_items(*_LOCAL["args"], items)


def _chunks(pending: list, workers: int, most: int) -> list[list]:
    size = max(1, min(most, math.ceil(len(pending) / (8 * workers))))
    return [pending[i:i + size] for i in range(0, len(pending), size)]


def start_method(requested: str | None = None) -> str:
    """How worker processes start: ``fork`` where it is safe (Linux, this process running no
    other thread: the workers then begin with everything already imported), else
    ``forkserver``, else ``spawn`` (e.g. Windows)."""
    methods = multiprocessing.get_all_start_methods()
    if requested:
        return requested if requested in methods else "spawn"
    if sys.platform.startswith("linux") and threading.active_count() == 1:
        return "fork"
    return "forkserver" if "forkserver" in methods else "spawn"


def run_local(scenario: Scenario, options: SimOptions, pending: list, workers: int,
              record: Record, mp_context: str | None = None) -> None:
    """Run ``pending`` on a pool of ``workers`` processes (started by :func:`start_method`)."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    mp_context = start_method(mp_context)
    ctx = multiprocessing.get_context(mp_context)
    if mp_context == "forkserver":
        ctx.set_forkserver_preload(["rabc.campaign"])
    elif mp_context == "fork":
        runner(scenario, options)  # built here once: the forked workers start with it
    workers = min(workers, len(pending))
    # forkserver and spawn keep a socket in a temporary folder of multiprocessing, which it
    # removes at exit; if this process is killed, the workers remove it
    mp_tmp = multiprocessing.util.get_temp_dir() if mp_context != "fork" else None
    before = set(multiprocessing.active_children())
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=ctx, initializer=_local_init,
                             initargs=(scenario, options, os.getpid(), mp_tmp))
    try:
        futs = [ex.submit(_local_run, ch) for ch in _chunks(pending, workers, 8)]
        for fut in as_completed(futs):
            for row in fut.result():
                record(row)
    except BrokenProcessPool:
        raise RuntimeError("a worker process died (out of memory, or killed); the finished "
                           "runs are in the store: run the same command again to resume") \
            from None
    except KeyboardInterrupt:  # stop the runs in flight now; the finished ones are stored
        for proc in set(multiprocessing.active_children()) - before:
            proc.terminate()
        raise
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def run_dask(scenario: Scenario, options: SimOptions, pending: list, address: str,
             record: Record, chunk_size: int | None = None) -> None:
    """Run ``pending`` on the Dask cluster whose scheduler is at ``address``."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ParameterError("scheduler", "--scheduler needs dask.distributed: pip install "
                                          "'rabc[cluster]'") from None
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ParameterError("scheduler", f"cannot reach the Dask scheduler at {address!r}: "
                                          f"{' '.join(str(exc).split())}") from None
    try:
        threads = max(1, sum(client.nthreads().values()))
        size = chunk_size or max(1, min(50, math.ceil(len(pending) / (4 * threads))))
        chunks = [pending[i:i + size] for i in range(0, len(pending), size)]
        [sc_future] = client.scatter([scenario], broadcast=True)
        n = len(chunks)
        futs = client.map(run_items, [sc_future] * n, [options] * n, chunks, pure=False)
        items = {f.key: ch for f, ch in zip(futs, chunks, strict=True)}
        for fut in as_completed(futs):
            try:
                rows = fut.result()
            except Exception as exc:  # a lost worker, …: those runs are errors, retryable
                msg = f"Dask task failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
                rows = [RunRecord(item[0], RunStatus.ERROR, item[1], None, msg[:500], "error")
                        for item in items[fut.key]]
            for row in rows:
                record(row)
    finally:
        client.close()
