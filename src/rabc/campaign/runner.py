"""Running a campaign: the pending runs of its design, on a backend, into its store."""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from .._io import ensure_writable_dir
from ..analysis.acceptance import PassShare, pass_shares
from ..analysis.health import count_warnings, health_warnings
from ..errors import RabcError
from ..scenarios import Scenario
from ..simulation.options import SimOptions
from .backends import Backend, Record, run_dask, run_local
from .definition import campaign_def
from .record import RunRecord, RunStatus
from .report import write_report
from .store import STORE_NAME, Store
from .worker import run_one, runner

__all__ = ["CampaignSummary", "campaign_options", "execute", "run_campaign"]


@dataclass
class CampaignSummary:
    """What a campaign call did: the output folder, the counts and the files written.

    ``counts`` holds the runs in the store by status (``ok``, ``failed``, ``error``: the
    values of :class:`~rabc.campaign.record.RunStatus`);
    ``kinds`` the failed and refused runs by how they ended (``state_bound``, ``error``, …);
    ``certificate_failed`` the runs that reached ``t_final`` but whose certificate (Theorem 1)
    does not hold (runs to which none applies do not count); ``warnings`` the runs that
    reached ``t_final`` with a health warning, by kind (:func:`rabc.analysis.health.
    count_warnings`; ``"any"``: with at least one); ``accepted`` the runs that pass the
    scenario's ``[acceptance]`` criteria, with its Wilson interval (``None`` without criteria).
    """

    out: Path
    total: int
    counts: Mapping[str, int]
    ran: int
    wall_s: float
    files: list[str] = field(default_factory=list)
    kinds: Mapping[str, int] = field(default_factory=dict)
    certificate_failed: int = 0
    warnings: Mapping[str, int] = field(default_factory=dict)
    accepted: PassShare | None = None

    @property
    def complete(self) -> bool:
        """Every run of the design is in the store."""
        return sum(self.counts.values()) == self.total

    def line(self) -> str:
        c = self.counts
        now = (f"{self.ran} simulated now, in {self.wall_s:.1f} s" if self.ran
               else "all were in the store")
        bad = c["failed"] + c["error"]
        how = (" (" + ", ".join(f"{k} {v}" for k, v in sorted(self.kinds.items())) + ")"
               if bad and self.kinds else "")
        cert = (f"; the certificate fails in {self.certificate_failed} of the {c['ok']} runs "
                "that finished" if self.certificate_failed else "")
        w = self.warnings
        health = (f"; health warnings in {w['any']} of the {c['ok']} runs that finished ("
                  + ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in w.items()
                              if v and k != "any") + ")" if w.get("any") else "")
        acc = f"; acceptance: {self.accepted.line()}" if self.accepted is not None else ""
        return (f"{c['ok']} ok, {c['failed']} failed, {c['error']} errors{how} of "
                f"{self.total} runs{cert}{acc} ({now}){health}")


def campaign_options(scenario: Scenario, compiled: bool | None = None) -> SimOptions:
    """The settings of every run of the campaign: ``[simulation]``, with the campaign's
    output step ``dt`` when it sets one."""
    cd = campaign_def(scenario)
    changes = {"compiled": compiled} if compiled is not None else {}
    if cd.dt is not None:
        changes["dt"] = cd.dt
    return scenario.options.replace(**changes)


def run_campaign(scenario: Scenario, out: str | Path, *, backend: Backend | None = None,
                 retry_failed: bool = False, progress: bool = True,
                 compiled: bool | None = None) -> CampaignSummary:
    """Run (or resume) the campaign of ``scenario`` into the folder ``out``.

    Every run is certified (Theorem 1) and recorded in the store as it finishes.

    Parameters
    ----------
    scenario : Scenario
        With a ``[campaign]`` table.
    out : path
        Output folder: the store ``campaign.sqlite``, ``summary.md`` and the figures.
    backend : Backend, optional
        Where the runs execute: local worker processes (default: every core), this process
        (``Backend(workers=1)``) or a Dask cluster (``Backend(scheduler=...)``).
    retry_failed : bool
        Run again the runs whose status is ``failed`` or ``error``.
    progress : bool
        Show a progress bar on stderr.
    compiled : bool, optional
        Compile the loop to C (``True``), interpret it (``False``), or compile where a C
        compiler is found (default). The results are the same.

    Returns
    -------
    CampaignSummary

    Examples
    --------
    >>> import tempfile
    >>> from rabc.scenarios import loads, packaged
    >>> text = packaged("example2").read_text().replace("t_final = 80.0", "t_final = 1.0")
    >>> sc = loads(text + '''
    ... [campaign]
    ... runs = 3
    ... seed = 1
    ... [campaign.parameters]
    ... "plant.deadzone.br" = { dist = "uniform", low = 4.0, high = 6.0 }
    ... ''')
    >>> summary = run_campaign(sc, tempfile.mkdtemp(), backend=Backend(workers=1),
    ...                        progress=False)
    >>> summary.counts
    {'ok': 3, 'failed': 0, 'error': 0}
    """
    cd = campaign_def(scenario)
    options = campaign_options(scenario, compiled)
    created = not Path(out).exists()
    out = ensure_writable_dir(out)
    before = {p.name for p in out.iterdir()}
    try:  # a refusal leaves the folder as it found it
        store = Store(out, lock=True)
        try:
            definition = {"scenario": scenario.data, "campaign": cd.to_json(),
                          "sources": scenario.sources}
            store.claim(scenario.fingerprint(), json.loads(json.dumps(definition,
                                                                      default=str)))
            design = cd.design()
        except BaseException:
            store.close()
            raise
    except RabcError:
        _restore(out, before, created)
        raise
    try:
        have = store.statuses()
        for idx, why in sorted(store.damaged.items()):
            warnings.warn(f"{store.path}: the row of run {idx} is damaged ({why}); it is run "
                          "again", stacklevel=2)
        redo = (RunStatus.FAILED, RunStatus.ERROR) if retry_failed else ()
        pending = [(i, design[i]) for i in range(len(design))
                   if i not in have or have[i] in redo]
        counts = {st.value: 0 for st in RunStatus}
        for st in have.values():
            if st not in redo:
                counts[st.value] += 1
        t0 = time.perf_counter()
        if pending:
            bar = _progress(len(design), len(design) - len(pending), counts, progress,
                            monitor=False)

            def record(run: RunRecord) -> None:
                store.put(run)
                counts[run.status.value] += 1
                bar.set_postfix_str(f"ok={counts['ok']} failed="
                                    f"{counts['failed'] + counts['error']}", refresh=False)
                bar.update(1)

            try:
                execute(scenario, options, pending, record, backend)
            except RabcError:  # refused before any run (a scheduler out of reach)
                if sum(counts.values()) == len(have):
                    store.close()
                    _restore(out, before, created)
                raise
            finally:
                bar.close()
        wall = time.perf_counter() - t0
        files = write_report(store, out, scenario, options)
        kinds: dict[str, int] = {}
        cert_failed = 0
        rows = store.rows()
        accepted = (pass_shares(scenario.acceptance, [r.acceptance for r in rows])[0]
                    if scenario.acceptance else None)
        for run in rows:
            if not run.ok:
                how = run.kind or run.status.value
                kinds[how] = kinds.get(how, 0) + 1
            elif run.metrics.certificate is not None and run.metrics.certificate.ok is False:
                cert_failed += 1
        warned = count_warnings(health_warnings(dict(r.metrics.columns())) for r in rows if r.ok)
        return CampaignSummary(out, len(design), counts, len(pending), wall, files, kinds,
                               cert_failed, warnings=warned, accepted=accepted)
    finally:
        store.close()


def _restore(out: Path, before: set[str], created: bool) -> None:
    """Remove what a refused campaign added to ``out`` (the store and its journal files),
    and ``out`` itself when this call created it."""
    for p in out.iterdir():
        if p.name not in before and p.name.startswith(STORE_NAME):
            p.unlink(missing_ok=True)
    if created:
        with contextlib.suppress(OSError):
            out.rmdir()


def execute(scenario: Scenario, options: SimOptions, pending: list, record: Record,
            backend: Backend | None = None) -> None:
    """Run ``pending`` ``(idx, values[, noise seed])`` items of ``scenario`` on ``backend``
    and hand each :class:`~rabc.campaign.record.RunRecord` to ``record`` as it finishes (in
    this process, on a local pool, or on a Dask cluster)."""
    backend = backend or Backend()
    if backend.scheduler:
        run_dask(scenario, options, pending, backend.scheduler, record, backend.chunk_size)
    elif (backend.workers or _cores()) <= 1:
        r = runner(scenario, options)
        for item in pending:
            record(run_one(r, *item))
    else:
        run_local(scenario, options, pending, backend.workers or _cores(), record,
                  backend.mp_context)


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _progress(total: int, initial: int, counts: dict, enabled: bool, monitor: bool = True):
    from tqdm.auto import tqdm

    if not monitor:  # no monitoring thread (so that local workers can start by fork)
        tqdm.monitor_interval = 0
    bar = tqdm(total=total, initial=initial, unit="run", desc="campaign", file=sys.stderr,
               dynamic_ncols=True, mininterval=0.5, smoothing=0.05, disable=not enabled)
    bar.set_postfix_str(f"ok={counts['ok']} failed={counts['failed'] + counts['error']}",
                        refresh=False)
    return bar
