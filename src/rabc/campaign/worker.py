"""What a campaign worker does: build the scenario's loop once, then run drawn values.

Used by every backend (this process, a local pool, Dask workers). A run never raises: a
problem is recorded in its :class:`~rabc.campaign.record.RunRecord`, so that the campaign
goes on.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import warnings
from collections.abc import Mapping

import numpy as np

from ..scenarios import Scenario, ScenarioRunner
from ..simulation.options import SimOptions
from .definition import strip_location
from .record import RunRecord, RunStatus

__all__ = ["BUILDS", "noise_seed", "run_items", "run_one", "runner"]

#: Loops built in this process, by (scenario fingerprint, options, thread): workers build once.
_RUNNERS: dict[tuple, ScenarioRunner] = {}
_RUNNERS_LOCK = threading.Lock()
#: How many loops this process has built (a check that workers reuse theirs).
BUILDS = 0


def runner(scenario: Scenario, options: SimOptions) -> ScenarioRunner:
    """This thread's runner of ``scenario`` with ``options`` (built on first use)."""
    global BUILDS
    key = (scenario.fingerprint(), repr(options.as_dict()), threading.get_ident())
    r = _RUNNERS.get(key)
    if r is None:
        with _RUNNERS_LOCK:
            with warnings.catch_warnings():  # reported once by the calling process
                warnings.simplefilter("ignore")
                r = ScenarioRunner(scenario, options=options).prepare()  # code ready before runs
            _RUNNERS[key] = r
            BUILDS += 1
    return r


def noise_seed(scenario: Scenario, idx: int) -> int:
    """The measurement-noise seed of run ``idx`` of a sampled-data campaign: from the
    campaign's seed, the file's ``noise_seed`` and the run index, so that runs repeat and
    differ from each other."""
    camp = scenario.campaign if isinstance(scenario.campaign, dict) else {}
    base = [int(camp.get("seed", 0)), int(scenario.sampled.seed or 0), int(idx)]
    return int(np.random.SeedSequence(base).generate_state(1)[0])


def run_one(run: ScenarioRunner, idx: int, values: Mapping[str, float],
            seed: int | None = None) -> RunRecord:
    """Run one drawn scenario; never raises: a problem is recorded in the record.

    A sampled-data run's noise seed is ``seed``, or :func:`noise_seed` of its index.
    """
    t0 = time.perf_counter()
    compiled = (run.sampled is None and run.loop.library(run.options.compiled) is not None)
    fast = compiled and run.loop.native(run.options.integrator, run.options.compiled)
    worker = (f"{socket.gethostname()}:{os.getpid()}"
              + ("/native" if fast else "/compiled" if compiled else ""))
    metrics, status, kind, message, accepted = None, RunStatus.ERROR, "error", "", None
    try:
        with warnings.catch_warnings():  # e.g. the gain condition (53) of drawn gains:
            warnings.simplefilter("ignore")  # not repeated on the console for every run
            if run.sampled is not None:
                out = run.run(values, seed=noise_seed(run.scenario, idx) if seed is None
                              else seed)
            else:
                out = run.run(values)
        metrics = out.metrics(run.scenario.windows)
        if run.scenario.acceptance:
            accepted = run.scenario.acceptance.evaluate(out.result)
        status = RunStatus.OK if out.success else RunStatus.FAILED
        kind = "" if out.success else out.result.status.label
        message = "" if out.success else out.result.message
    except ValueError as exc:  # drawn values the scenario refuses
        message = strip_location(" ".join(str(exc).split()))
    except Exception as exc:  # anything else is recorded; the campaign goes on
        message = f"{type(exc).__name__}: {' '.join(str(exc).split())[:500]}"
    return RunRecord(int(idx), status, dict(values), metrics, message, kind,
                     time.perf_counter() - t0, worker, acceptance=accepted)


def run_items(scenario: Scenario, options: SimOptions, items: list) -> list[RunRecord]:
    """A chunk of ``(idx, values)`` or ``(idx, values, noise seed)`` runs (a Dask task); the
    loop is built once per thread."""
    r = runner(scenario, options)
    return [run_one(r, *item) for item in items]
