"""Monte-Carlo campaigns: many drawn runs of one scenario, a crash-safe store, two backends.

A ``[campaign]`` table in a scenario file says how many runs to draw and from which
distributions::

    [campaign]
    runs = 1000                  # per grid point when there are grid parameters
    seed = 2015
    dt = 0.05                    # optional: output grid of each run (metrics only)
    rank_by = "max_abs_error"    # optional: the metric that orders the worst runs
    [campaign.parameters]        # any numeric field of the scenario, by dotted path
    "plant.deadzone.br" = { dist = "uniform", low = 3.5, high = 6.5 }
    "controller.k[0]" = { dist = "loguniform", low = 50.0, high = 400.0 }
    "plant.theta.sigma.true" = { dist = "normal", mean = 3.0, std = 0.5, clip = [2.0, 4.0] }
    "plant.constants.d_amp" = { dist = "choice", values = [0.25, 0.5] }
    "controller.eps" = { dist = "grid", values = [0.05, 0.1, 0.2] }   # full factorial

Every draw is made up front in the calling process: each parameter has its own random stream,
``numpy.random.default_rng([seed, crc32(path)])``. The runs are therefore the same whatever the
backend and the number of workers.

Backends: a local process pool (default; every worker builds the loop once, in its
initializer) or a Dask cluster (``scheduler="tcp://host:8786"``; chunks of runs, every worker
thread builds the loop once and keeps it). Each finished run is committed to the SQLite store
``campaign.sqlite`` of the output folder; a re-run skips what is there.

Examples
--------
>>> import tempfile
>>> from rabc.scenario import loads, packaged
>>> text = packaged("example2").read_text().replace("t_final = 80.0", "t_final = 1.0")
>>> sc = loads(text + '''
... [campaign]
... runs = 3
... seed = 1
... [campaign.parameters]
... "plant.deadzone.br" = { dist = "uniform", low = 4.0, high = 6.0 }
... ''')
>>> out = tempfile.mkdtemp()
>>> summary = run_campaign(sc, out, workers=1, progress=False)
>>> summary.counts
{'ok': 3, 'failed': 0, 'error': 0}
"""

from __future__ import annotations

import itertools
import json
import math
import multiprocessing
import os
import socket
import sqlite3
import sys
import threading
import time
import warnings
import zlib
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ._io import atomic_write_text, ensure_writable_dir
from .scenario import Scenario, ScenarioRunner

__all__ = [
    "Distribution",
    "CampaignDef",
    "Store",
    "CampaignSummary",
    "campaign_def",
    "run_campaign",
    "report",
    "STORE_NAME",
]

STORE_NAME = "campaign.sqlite"
CAMPAIGN_KEYS = ("runs", "seed", "dt", "rank_by", "parameters")
DISTRIBUTIONS = {
    "uniform": (("low", "high"), ()),
    "normal": (("mean", "std"), ("clip",)),
    "loguniform": (("low", "high"), ()),
    "choice": (("values",), ()),
    "grid": (("values",), ()),
}
MAX_RUNS = 1_000_000
#: How long to wait for a Dask scheduler to answer.
DASK_CONNECT_TIMEOUT = "20s"


# -- the definition --------------------------------------------------------------------------
@dataclass(frozen=True)
class Distribution:
    """One drawn parameter: ``kind`` is uniform, normal, loguniform, choice or grid.

    Examples
    --------
    >>> d = Distribution("uniform", {"low": 1.0, "high": 2.0})
    >>> x = d.draw(np.random.default_rng(0), 1000)
    >>> bool(x.min() >= 1.0 and x.max() <= 2.0)
    True
    """

    kind: str
    args: dict

    def draw(self, rng: np.random.Generator, size: int) -> np.ndarray:
        a = self.args
        if self.kind == "uniform":
            return rng.uniform(a["low"], a["high"], size)
        if self.kind == "loguniform":
            return np.exp(rng.uniform(math.log(a["low"]), math.log(a["high"]), size))
        if self.kind == "normal":
            x = rng.normal(a["mean"], a["std"], size)
            return np.clip(x, *a["clip"]) if "clip" in a else x
        if self.kind == "choice":
            return np.asarray(a["values"], dtype=float)[rng.integers(0, len(a["values"]), size)]
        raise ValueError(f"a {self.kind} parameter is not drawn at random")

    def extremes(self) -> list[float]:
        """The values a draw can reach at its ends (for checking them before running)."""
        a = self.args
        if self.kind in ("uniform", "loguniform"):
            return [a["low"], a["high"]]
        if self.kind == "normal":
            return list(a["clip"]) if "clip" in a else [a["mean"]]
        return list(a["values"])

    def describe(self) -> str:
        a = self.args
        if self.kind in ("uniform", "loguniform"):
            return f"{self.kind} [{a['low']:g}, {a['high']:g}]"
        if self.kind == "normal":
            clip = f", clipped to [{a['clip'][0]:g}, {a['clip'][1]:g}]" if "clip" in a else ""
            return f"normal (mean {a['mean']:g}, std {a['std']:g}{clip})"
        return f"{self.kind} {{{', '.join(f'{v:g}' for v in a['values'])}}}"


@dataclass(frozen=True)
class CampaignDef:
    """A checked ``[campaign]`` table.

    Attributes
    ----------
    runs : int
        Random draws (per grid point when there are grid parameters).
    seed : int
    dt : float or None
        Output grid of each run; ``None`` keeps ``[simulation] dt``.
    rank_by : str
        The metric that orders the worst runs.
    parameters : dict
        Dotted path -> :class:`Distribution`, in the file's order.
    """

    runs: int
    seed: int
    dt: float | None
    rank_by: str
    parameters: dict = field(default_factory=dict)

    @property
    def grid(self) -> list[tuple[str, list[float]]]:
        return [(p, list(d.args["values"])) for p, d in self.parameters.items()
                if d.kind == "grid"]

    @property
    def total(self) -> int:
        """Number of runs: grid points × ``runs``."""
        return math.prod(len(v) for _, v in self.grid) * self.runs

    def design(self) -> list[dict[str, float]]:
        """The drawn values of every run, in run-index order (grid point major)."""
        total = self.total
        draws = {}
        for path, dist in self.parameters.items():
            if dist.kind != "grid":
                rng = np.random.default_rng([self.seed, zlib.crc32(path.encode())])
                draws[path] = dist.draw(rng, total)
        grid = self.grid
        out = []
        for g, combo in enumerate(itertools.product(*[v for _, v in grid])):
            for r in range(self.runs):
                idx = g * self.runs + r
                values = {}
                for path in self.parameters:
                    if path in draws:
                        values[path] = float(draws[path][idx])
                    else:
                        values[path] = float(combo[[p for p, _ in grid].index(path)])
                out.append(values)
        return out

    def to_json(self) -> dict:
        return {"runs": self.runs, "seed": self.seed, "dt": self.dt, "rank_by": self.rank_by,
                "parameters": {p: {"dist": d.kind, **d.args} for p, d in self.parameters.items()}}


def _metric_names() -> list[str]:
    from .result import Result

    probe = Result(time=np.array([0.0, 1.0]), signals={"z1": np.zeros(2), "v": np.zeros(2)})
    return [k for k, v in probe.metrics().items()
            if isinstance(v, (int, float)) and not isinstance(v, bool)]


def campaign_def(scenario: Scenario) -> CampaignDef:
    """Check the ``[campaign]`` table of ``scenario`` (errors name ``file:line``)."""
    from .scenario import _Checker, _isnum, _kind  # the scenario's own checks and wording

    C: _Checker = scenario._check
    camp = scenario.campaign
    if camp is None:
        raise scenario.error((), "this scenario has no [campaign] table; add one with runs, "
                                 "seed and [campaign.parameters]")
    base = ("campaign",)
    C.keys(camp, base, CAMPAIGN_KEYS)
    for k in ("seed", "parameters"):
        if k not in camp:
            raise C.err(base, f"missing key {k!r} in [campaign]")
    seed = int(C.number(camp["seed"], base + ("seed",), lo=0, integer=True))
    params_raw = camp["parameters"]
    if not isinstance(params_raw, dict) or not params_raw:
        raise C.err(base + ("parameters",), "must be a table of \"dotted.path\" = "
                                            "{ dist = ..., ... } with at least one entry")
    fields = scenario.numeric_fields()
    params: dict[str, Distribution] = {}

    def leaves(table, path):  # accept both "plant.deadzone.br" = {...} and dotted keys
        for k, v in table.items():
            if isinstance(v, dict) and "dist" not in v and v:
                yield from leaves(v, path + (k,))
            else:
                yield path + (k,), v

    for kpath, spec in leaves(params_raw, base + ("parameters",)):
        name = ".".join(kpath[2:])
        if name not in fields:
            raise C.err(kpath, scenario._unknown_field(name, fields))
        if not isinstance(spec, dict):
            raise C.err(kpath, f"must be a table {{ dist = \"uniform\", low = ..., high = ... }}, "
                               f"got {_kind(spec)}")
        if "dist" not in spec:
            raise C.err(kpath, f"missing key 'dist' (one of {', '.join(DISTRIBUTIONS)})")
        kind = C.string(spec["dist"], kpath + ("dist",), tuple(DISTRIBUTIONS))
        req, opt = DISTRIBUTIONS[kind]
        C.keys(spec, kpath, ("dist", *req, *opt))
        for k in req:
            if k not in spec:
                raise C.err(kpath, f"missing key {k!r}: a {kind} distribution needs "
                                   f"{', '.join(req)}")
        args: dict = {}
        if kind in ("uniform", "loguniform"):
            lo = C.number(spec["low"], kpath + ("low",),
                          lo=0 if kind == "loguniform" else None, lo_open=True)
            hi = C.number(spec["high"], kpath + ("high",))
            if hi < lo:
                raise C.err(kpath + ("high",), f"high = {hi:g} is below low = {lo:g}")
            args = {"low": lo, "high": hi}
        elif kind == "normal":
            args = {"mean": C.number(spec["mean"], kpath + ("mean",)),
                    "std": C.number(spec["std"], kpath + ("std",), lo=0, lo_open=True)}
            if "clip" in spec:
                clip = C.numbers(spec["clip"], kpath + ("clip",), 2, scalar_ok=False)
                if clip[1] < clip[0]:
                    raise C.err(kpath + ("clip",), "clip must be [lower, upper] with lower "
                                                   "<= upper")
                args["clip"] = clip
        else:
            vals = spec["values"]
            if not isinstance(vals, list) or not vals or not all(_isnum(v) for v in vals):
                raise C.err(kpath + ("values",), "must be a non-empty array of numbers")
            args = {"values": [float(v) for v in vals]}
        dist = Distribution(kind, args)
        for x in dist.extremes():  # a value the draw can reach must make a valid scenario
            try:
                scenario.with_values({name: x})
            except ValueError as exc:
                raise C.err(kpath, f"the value {x:g} it can draw is not valid: "
                                   f"{_strip_location(str(exc))}") from None
        params[name] = dist

    has_grid = any(d.kind == "grid" for d in params.values())
    if "runs" in camp:
        runs = int(C.number(camp["runs"], base + ("runs",), lo=1, integer=True))
    elif has_grid:
        runs = 1
    else:
        raise C.err(base, "missing key 'runs' in [campaign] (the number of drawn runs)")
    dt = None
    if "dt" in camp:
        dt = C.number(camp["dt"], base + ("dt",), lo=0, lo_open=True, hi=scenario.t_final)
    names = _metric_names()
    rank_by = C.string(camp.get("rank_by", "max_abs_error"), base + ("rank_by",), names)
    cd = CampaignDef(runs=runs, seed=seed, dt=dt, rank_by=rank_by, parameters=params)
    if cd.total > MAX_RUNS:
        raise C.err(base, f"the campaign has {cd.total:,} runs; the limit is {MAX_RUNS:,}")
    return cd


def _strip_location(msg: str) -> str:
    """Drop the leading ``file:line:col: `` of a scenario message."""
    parts = msg.split(": ", 1)
    return parts[1] if len(parts) == 2 and parts[0].count(":") >= 2 else msg


# -- the store -------------------------------------------------------------------------------
class Store:
    """The SQLite record of a campaign: one row per run, committed as each run finishes.

    Columns of ``runs``: ``idx`` (primary key), ``status`` (``ok``: reached ``t_final``;
    ``failed``: the simulation stopped early; ``error``: the run could not be made), ``drawn``
    and ``metrics`` (JSON), ``message``, ``wall_s``, ``worker``, ``attempts``, ``finished_at``.
    The ``meta`` table holds the campaign's fingerprint and definition.
    """

    def __init__(self, folder: str | Path, *, readonly: bool = False) -> None:
        self.path = Path(folder) / STORE_NAME
        if readonly and not self.path.is_file():
            raise ValueError(f"no campaign store {str(self.path)!r}; run `rabc campaign` first")
        try:
            uri = f"file:{self.path}?mode=ro" if readonly else str(self.path)
            self.db = sqlite3.connect(uri, uri=readonly, timeout=60, isolation_level=None)
            if not readonly:
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=NORMAL")  # WAL: safe against crashes
                self.db.executescript(_SCHEMA)
            self.db.execute("SELECT count(*) FROM runs").fetchone()
        except sqlite3.DatabaseError as exc:
            raise ValueError(f"{self.path} is not a campaign store ({exc})") from None

    def close(self) -> None:
        self.db.close()

    def meta(self) -> dict:
        return {k: json.loads(v) for k, v in self.db.execute("SELECT key, value FROM meta")}

    def claim(self, fingerprint: str, definition: dict) -> None:
        """Bind the store to a campaign; refuse a different one."""
        meta = self.meta()
        if not meta:
            with self.db:
                self.db.execute("BEGIN")
                for k, v in (("fingerprint", fingerprint), ("definition", definition),
                             ("created", time.time())):
                    self.db.execute("INSERT INTO meta VALUES (?, ?)", (k, json.dumps(v)))
            return
        if meta.get("fingerprint") != fingerprint:
            changes = _diff(meta.get("definition", {}), definition)
            raise ValueError(
                f"{self.path} holds a different campaign (changed: {changes}); the results "
                "would not belong together. Use another --out folder, or delete the store to "
                "start over")

    def statuses(self) -> dict[int, str]:
        return dict(self.db.execute("SELECT idx, status FROM runs"))

    def put(self, row: Mapping) -> None:
        """Insert or replace the row of one run, and commit."""
        self.db.execute(
            "INSERT INTO runs (idx, status, drawn, metrics, message, wall_s, worker, "
            "attempts, finished_at) VALUES (?, ?, ?, ?, ?, ?, ?, 1, ?) "
            "ON CONFLICT(idx) DO UPDATE SET status=excluded.status, drawn=excluded.drawn, "
            "metrics=excluded.metrics, message=excluded.message, wall_s=excluded.wall_s, "
            "worker=excluded.worker, attempts=attempts+1, finished_at=excluded.finished_at",
            (int(row["idx"]), row["status"], json.dumps(row["drawn"]),
             None if row.get("metrics") is None else json.dumps(row["metrics"]),
             row.get("message", ""), row.get("wall_s"), row.get("worker", ""), time.time()))

    def rows(self) -> list[dict]:
        cur = self.db.execute("SELECT idx, status, drawn, metrics, message, wall_s, worker, "
                              "attempts, finished_at FROM runs ORDER BY idx")
        out = []
        for idx, st, dr, me, msg, w, wk, att, fin in cur:
            out.append({"idx": idx, "status": st, "drawn": json.loads(dr),
                        "metrics": json.loads(me) if me else None, "message": msg or "",
                        "wall_s": w, "worker": wk, "attempts": att, "finished_at": fin})
        return out


_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    idx INTEGER PRIMARY KEY,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed', 'error')),
    drawn TEXT NOT NULL,
    metrics TEXT,
    message TEXT,
    wall_s REAL,
    worker TEXT,
    attempts INTEGER NOT NULL DEFAULT 1,
    finished_at REAL
);
"""


def _flat(d, prefix="") -> dict:
    out = {}
    if isinstance(d, dict):
        for k, v in d.items():
            out.update(_flat(v, f"{prefix}.{k}" if prefix else str(k)))
    else:
        out[prefix] = d
    return out


def _diff(old: dict, new: dict, limit: int = 3) -> str:
    a, b = _flat(old), _flat(new)
    keys = [k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k)]
    parts = [f"{k}: {_short(a.get(k, '(absent)'))} -> {_short(b.get(k, '(absent)'))}"
             for k in keys[:limit]]
    more = f", and {len(keys) - limit} more" if len(keys) > limit else ""
    return "; ".join(parts) + more if parts else "the definition"


def _short(v) -> str:
    s = json.dumps(v) if not isinstance(v, str) else repr(v)
    return s if len(s) <= 40 else s[:39] + "…"


# -- one run ---------------------------------------------------------------------------------
#: Loops built in this process, by (scenario fingerprint, dt, thread) — workers build once.
_RUNNERS: dict[tuple, ScenarioRunner] = {}
_RUNNERS_LOCK = threading.Lock()
#: How many loops this process has built (a check that workers reuse theirs).
BUILDS = 0


def _runner(scenario: Scenario, dt: float | None, jit: bool = False) -> ScenarioRunner:
    global BUILDS
    key = (scenario.fingerprint(), dt, jit, threading.get_ident())
    r = _RUNNERS.get(key)
    if r is None:
        with _RUNNERS_LOCK:
            with warnings.catch_warnings():  # reported once by the calling process
                warnings.simplefilter("ignore")
                r = ScenarioRunner(scenario, dt=dt, jit=jit)
            _RUNNERS[key] = r
            BUILDS += 1
    return r


def run_one(runner: ScenarioRunner, idx: int, values: Mapping[str, float]) -> dict:
    """Run one drawn scenario; never raises: a problem is recorded in the row."""
    t0 = time.perf_counter()
    row: dict = {"idx": int(idx), "drawn": dict(values), "metrics": None, "message": "",
                 "worker": f"{socket.gethostname()}:{os.getpid()}"
                           + ("/jit" if runner.jit else "")}
    try:
        with warnings.catch_warnings():  # e.g. the gain condition (53) of drawn gains:
            warnings.simplefilter("ignore")  # not repeated on the console for every run
            res = runner.run(values)
        m = res.metrics()
        m.pop("example", None)
        m.pop("controller", None)
        row["metrics"] = {k: (bool(v) if isinstance(v, (bool, np.bool_)) else
                              int(v) if isinstance(v, (int, np.integer)) else
                              v if isinstance(v, str) else float(v))
                          for k, v in m.items()}
        row["status"] = "ok" if res.success else "failed"
        row["message"] = "" if res.success else res.message
    except ValueError as exc:  # drawn values the scenario refuses
        row["status"], row["message"] = "error", _strip_location(" ".join(str(exc).split()))
    except Exception as exc:  # anything else is recorded; the campaign goes on
        row["status"] = "error"
        row["message"] = f"{type(exc).__name__}: {' '.join(str(exc).split())[:500]}"
    row["wall_s"] = time.perf_counter() - t0
    return row


# local process pool: the initializer builds the loop once per worker process
_LOCAL: dict = {}


def _local_init(scenario: Scenario, dt: float | None, jit: bool) -> None:
    _LOCAL["runner"] = _runner(scenario, dt, jit)


def _local_run(idx: int, values: dict) -> dict:
    return run_one(_LOCAL["runner"], idx, values)


def _dask_chunk(scenario: Scenario, dt: float | None, jit: bool, items: list) -> list[dict]:
    """A chunk of runs on a Dask worker; its loop is built on the first chunk and kept."""
    runner = _runner(scenario, dt, jit)
    return [run_one(runner, idx, values) for idx, values in items]


# -- running a campaign ----------------------------------------------------------------------
@dataclass
class CampaignSummary:
    """What a campaign call did: the output folder, the counts and the files written."""

    out: Path
    total: int
    counts: dict
    ran: int
    wall_s: float
    files: list = field(default_factory=list)

    def line(self) -> str:
        c = self.counts
        now = (f"{self.ran} simulated now, in {self.wall_s:.1f} s" if self.ran
               else "all were in the store")
        return (f"{c['ok']} ok, {c['failed']} failed, {c['error']} errors of {self.total} runs "
                f"({now})")


def run_campaign(scenario: Scenario, out: str | Path, *, workers: int | None = None,
                 scheduler: str | None = None, retry_failed: bool = False,
                 progress: bool = True, chunk_size: int | None = None,
                 jit: bool = True, mp_context: str = "forkserver") -> CampaignSummary:
    """Run (or resume) the campaign of ``scenario`` into the folder ``out``.

    Parameters
    ----------
    scenario : Scenario
        With a ``[campaign]`` table.
    out : path
        Output folder: the store ``campaign.sqlite``, ``summary.md`` and the figures.
    workers : int, optional
        Local worker processes (default: every core); ``1`` runs in this process.
    scheduler : str, optional
        Address of a Dask scheduler (``tcp://host:8786``); then ``workers`` is ignored.
    retry_failed : bool
        Run again the runs whose status is ``failed`` or ``error``.
    progress : bool
        Show a progress bar on stderr.
    chunk_size : int, optional
        Runs per Dask task (default: about four tasks per worker thread, at most 50 runs).
    jit : bool
        Compile each worker's integrator to C when a C compiler is found (same results,
        faster runs); CasADi's virtual machine otherwise.

    Returns
    -------
    CampaignSummary
    """
    cd = campaign_def(scenario)
    out = ensure_writable_dir(out)
    store = Store(out)
    try:
        definition = {"scenario": scenario.data, "campaign": cd.to_json(),
                      "sources": [s.name for s in scenario._where.sources]}
        store.claim(scenario.fingerprint(), json.loads(json.dumps(definition, default=str)))
        design = cd.design()
        have = store.statuses()
        redo = ("failed", "error") if retry_failed else ()
        pending = [(i, design[i]) for i in range(len(design))
                   if i not in have or have[i] in redo]
        counts = {"ok": 0, "failed": 0, "error": 0}
        for st in have.values():
            if st not in redo:
                counts[st] += 1
        t0 = time.perf_counter()
        if pending:
            bar = _progress(len(design), len(design) - len(pending), counts, progress)

            def record(row: dict) -> None:
                store.put(row)
                counts[row["status"]] += 1
                bar.set_postfix_str(f"ok={counts['ok']} failed="
                                    f"{counts['failed'] + counts['error']}", refresh=False)
                bar.update(1)

            try:
                if scheduler:
                    _run_dask(scenario, cd.dt, jit, pending, scheduler, record, chunk_size)
                elif (workers or _cores()) <= 1:
                    runner = _runner(scenario, cd.dt, jit)
                    for idx, values in pending:
                        record(run_one(runner, idx, values))
                else:
                    _run_local(scenario, cd.dt, jit, pending, workers or _cores(), record,
                               mp_context)
            finally:
                bar.close()
        wall = time.perf_counter() - t0
        files = _write_report(store, out)
        return CampaignSummary(out, len(design), counts, len(pending), wall, files)
    finally:
        store.close()


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


def _progress(total: int, initial: int, counts: dict, enabled: bool):
    from tqdm.auto import tqdm

    bar = tqdm(total=total, initial=initial, unit="run", desc="campaign", file=sys.stderr,
               dynamic_ncols=True, mininterval=0.5, smoothing=0.05, disable=not enabled)
    bar.set_postfix_str(f"ok={counts['ok']} failed={counts['failed'] + counts['error']}",
                        refresh=False)
    return bar


def _run_local(scenario, dt, jit, pending, workers, record, mp_context) -> None:
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    if mp_context not in multiprocessing.get_all_start_methods():
        mp_context = "spawn"  # e.g. no forkserver on Windows
    ctx = multiprocessing.get_context(mp_context)
    if mp_context == "forkserver":
        ctx.set_forkserver_preload(["rabc.campaign"])
    ex = ProcessPoolExecutor(max_workers=min(workers, len(pending)), mp_context=ctx,
                             initializer=_local_init, initargs=(scenario, dt, jit))
    try:
        futs = [ex.submit(_local_run, idx, values) for idx, values in pending]
        for fut in as_completed(futs):
            record(fut.result())
    except BrokenProcessPool:
        raise ValueError("a worker process died (out of memory, or killed); the finished "
                         "runs are in the store: run the same command again to resume") from None
    finally:
        ex.shutdown(wait=True, cancel_futures=True)


def _run_dask(scenario, dt, jit, pending, address, record, chunk_size) -> None:
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise ValueError("--scheduler needs dask.distributed: pip install 'rabc[cluster]'") \
            from None
    try:
        client = Client(address, timeout=DASK_CONNECT_TIMEOUT)
    except (OSError, TimeoutError) as exc:
        raise ValueError(f"cannot reach the Dask scheduler at {address!r}: "
                         f"{' '.join(str(exc).split())}") from None
    try:
        threads = max(1, sum(client.nthreads().values()))
        size = chunk_size or max(1, min(50, math.ceil(len(pending) / (4 * threads))))
        chunks = [pending[i:i + size] for i in range(0, len(pending), size)]
        [sc_future] = client.scatter([scenario], broadcast=True)
        n = len(chunks)
        futs = client.map(_dask_chunk, [sc_future] * n, [dt] * n, [jit] * n, chunks,
                          pure=False)
        items = {f.key: ch for f, ch in zip(futs, chunks)}
        for fut in as_completed(futs):
            try:
                rows = fut.result()
            except Exception as exc:  # a lost worker, …: those runs are errors, retryable
                msg = f"Dask task failed: {type(exc).__name__}: {' '.join(str(exc).split())}"
                rows = [{"idx": i, "status": "error", "drawn": v, "metrics": None,
                         "message": msg[:500], "worker": ""} for i, v in items[fut.key]]
            for row in rows:
                record(row)
    finally:
        client.close()


# -- the report ------------------------------------------------------------------------------
_PCT = (0, 5, 25, 50, 75, 95, 100)


def report(out: str | Path) -> list[str]:
    """Rebuild ``summary.md`` and the figures of the campaign in ``out`` from its store."""
    store = Store(out, readonly=True)
    try:
        return _write_report(store, Path(out))
    finally:
        store.close()


def _write_report(store: Store, out: Path) -> list[str]:
    from . import plots

    meta = store.meta()
    rows = store.rows()
    definition = meta.get("definition", {})
    camp = definition.get("campaign", {})
    params = list(camp.get("parameters", {}))
    rank_by = camp.get("rank_by", "max_abs_error")
    total = _total(camp)
    scen = definition.get("scenario", {})
    ok = [r for r in rows if r["status"] == "ok"]
    bad = [r for r in rows if r["status"] != "ok"]
    counts = {s: sum(r["status"] == s for r in rows) for s in ("ok", "failed", "error")}
    names = [k for k in (ok[0]["metrics"] if ok else {})
             if k not in ("success", "t_final") and isinstance(ok[0]["metrics"][k], (int, float))]
    M = {k: np.array([r["metrics"][k] for r in ok], dtype=float) for k in names}
    M = {k: v for k, v in M.items() if np.isfinite(v).any()}
    X = {p: np.array([r["drawn"].get(p, np.nan) for r in ok], dtype=float) for p in params}

    md = [f"# Campaign: {scen.get('name', out.name)}", ""]
    if scen.get("description"):
        md += [scen["description"], ""]
    walls = [r["wall_s"] for r in rows if r["wall_s"]]
    md += [f"- runs: {len(rows)} of {total} in the store "
           f"({counts['ok']} ok, {counts['failed']} failed, {counts['error']} errors)",
           f"- seed: {camp.get('seed')}; controller: "
           f"{scen.get('controller', {}).get('type', '?')}; t_final = "
           f"{scen.get('simulation', {}).get('t_final')} s; output grid dt = "
           f"{camp.get('dt') or scen.get('simulation', {}).get('dt', 0.01)} s",
           f"- simulation time per run: mean {np.mean(walls):.3f} s, max {np.max(walls):.3f} s"
           if walls else "- simulation time per run: -",
           "", "## Drawn parameters", "", "| parameter | distribution |", "|---|---|"]
    for p, spec in camp.get("parameters", {}).items():
        args = {k: v for k, v in spec.items() if k != "dist"}
        md.append(f"| `{p}` | {Distribution(spec['dist'], args).describe()} |")
    md += ["", f"## Metrics over the {len(ok)} runs that reached t_final", ""]
    if M:
        md += ["| metric | mean | " + " | ".join(f"p{q}" for q in _PCT) + " |",
               "|---|---|" + "---|" * len(_PCT)]
        for k, v in M.items():
            v = v[np.isfinite(v)]
            pct = np.percentile(v, _PCT)
            md.append(f"| {k} | {_g(np.mean(v))} | " + " | ".join(_g(x) for x in pct) + " |")
    else:
        md.append("No run reached t_final.")
    files = []
    if rank_by in M and ok:
        order = np.argsort(-np.nan_to_num(M[rank_by], nan=-np.inf))[:10]
        md += ["", f"## The {len(order)} worst runs by {rank_by}", "",
               f"| run | {rank_by} | " + " | ".join(f"`{p}`" for p in params) + " |",
               "|---|---|" + "---|" * len(params)]
        for j in order:
            r = ok[int(j)]
            md.append(f"| {r['idx']} | {_g(M[rank_by][j])} | "
                      + " | ".join(_g(r["drawn"].get(p, float("nan"))) for p in params) + " |")
    if bad:
        md += ["", f"## Runs that failed ({len(bad)})", "",
               "| run | status | message | " + " | ".join(f"`{p}`" for p in params) + " |",
               "|---|---|---|" + "---|" * len(params)]
        for r in bad[:20]:
            msg = r["message"].replace("|", "/")[:160]
            md.append(f"| {r['idx']} | {r['status']} | {msg} | "
                      + " | ".join(_g(r["drawn"].get(p, float("nan"))) for p in params) + " |")
        if len(bad) > 20:
            md.append(f"| … | | {len(bad) - 20} more in {STORE_NAME} | |")
    if M:
        plots.save(plots.fig_campaign_histograms(M), out / "histograms.png")
        files.append("histograms.png")
        md += ["", "## Figures", "", "![Histograms of the metrics](histograms.png)"]
        for k in dict.fromkeys([rank_by, "rms_error", "max_abs_v"]):
            if k in M and params:
                fname = f"scatter_{k}.png"
                plots.save(plots.fig_campaign_scatter(X, M[k], k), out / fname)
                files.append(fname)
                md.append(f"![{k} against each drawn parameter]({fname})")
    md += ["", f"Rebuild with `rabc campaign-report {out}`; every run is in `{STORE_NAME}`.", ""]
    atomic_write_text(out / "summary.md", "\n".join(md))
    return ["summary.md", *files]


def _total(camp: dict) -> int:
    grid = [len(s["values"]) for s in camp.get("parameters", {}).values() if s["dist"] == "grid"]
    return math.prod(grid) * int(camp.get("runs", 1))


def _g(x: float) -> str:
    return "nan" if not np.isfinite(x) else f"{x:.4g}"
