"""The SQLite record of a campaign: one row per run, committed as each run finishes."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sqlite3
import time
from collections.abc import Mapping
from pathlib import Path

from ..errors import ParameterError
from .record import RunRecord, RunStatus

__all__ = ["STORE_NAME", "Store"]

STORE_NAME = "campaign.sqlite"


class Store:
    """The SQLite record of a campaign: one row per run, committed as each run finishes.

    Columns of ``runs``: ``idx`` (primary key), ``status`` (``ok``: reached ``t_final``;
    ``failed``: the simulation stopped early; ``error``: the run could not be made), ``kind``
    (how a failed run ended: a :class:`~rabc.simulation.result.Status` label such as
    ``state_bound``, or ``error``), ``drawn`` and ``metrics`` (JSON), ``message``, ``wall_s``,
    ``worker``, ``attempts``, ``finished_at``, ``digest``, the SHA-256 of the row's results
    (``idx`` … ``message``, and ``acceptance``), checked whenever the row is read, and
    ``acceptance`` (JSON: the ``[acceptance]`` criteria on the run; a store of an older
    version gets the column, empty, when it is opened for writing). The ``meta`` table holds the
    campaign's fingerprint and definition.

    A row that does not match its digest (or is not UTF-8 JSON) is *damaged*: :meth:`statuses`
    leaves it out, so that a resumed campaign runs it again (:attr:`damaged` says why), and
    :meth:`rows` refuses the store, naming the row. Rows written before digests existed are
    read unchecked. ``lock=True`` holds an exclusive lock on the store (``<name>.lock``) until
    :meth:`close`: a second campaign on the same folder is refused while it runs.
    """

    def __init__(self, folder: str | Path, *, readonly: bool = False,
                 name: str = STORE_NAME, lock: bool = False) -> None:
        self.path = Path(folder) / name
        self.damaged: dict[int, str] = {}
        self._lock = _lock(self.path) if lock and not readonly else None
        # a reader leaves no journal files it made behind (see close)
        self._journals = [j for j in (self.path.with_name(self.path.name + x)
                                      for x in ("-wal", "-shm")) if readonly and not j.exists()]
        if readonly and not self.path.is_file():
            raise ParameterError("out", f"no campaign store {str(self.path)!r}; run "
                                        "`rabc campaign` first")
        try:
            uri = f"file:{self.path}?mode=ro" if readonly else str(self.path)
            self.db = sqlite3.connect(uri, uri=readonly, timeout=60, isolation_level=None)
            self.db.text_factory = bytes  # decoded here, so that a damaged row is named
            if not readonly:
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=NORMAL")  # WAL: safe against crashes
                self.db.executescript(_SCHEMA)
            cols = {r[1].decode() for r in self.db.execute("PRAGMA table_info(runs)")}
            # a store written before failures had kinds, before rows had digests, or before
            # runs were checked against [acceptance]
            for col in ("kind", "digest", "acceptance"):
                if col not in cols and not readonly:
                    self.db.execute(f"ALTER TABLE runs ADD COLUMN {col} TEXT")
                    cols.add(col)
            self._select = ", ".join(c if c in cols else "NULL" for c in _COLUMNS)
            self.db.execute("SELECT count(*) FROM runs").fetchone()
        except sqlite3.DatabaseError as exc:
            if hasattr(self, "db"):
                self.db.close()
            self._release()
            if _full(exc):
                raise self._full_error(exc) from None
            raise ParameterError("out", f"{self.path} is not a campaign store ({exc})") from None

    def close(self) -> None:
        self.db.close()
        self._release()

    def _release(self) -> None:
        if not self.path.with_name(self.path.name + ".lock").exists():  # no campaign writes
            for j in self._journals:
                j.unlink(missing_ok=True)
        self._journals = []
        if self._lock is not None:
            # removed while held: a process that opened it before checks its inode
            with contextlib.suppress(OSError):
                os.unlink(self._lock.name)
            self._lock.close()  # (closing the file releases the lock)
            self._lock = None

    def _full_error(self, exc: Exception) -> ParameterError:
        try:
            kept = self.db.execute("SELECT count(*) FROM runs").fetchone()[0]
            what = f"the {kept} runs recorded before are kept in it"
        except (sqlite3.Error, AttributeError):
            what = "nothing was recorded"
        return ParameterError("out", f"cannot write to {self.path}: {exc}; {what}. Free some "
                                     "space and run the same command again to resume")

    def _write(self, sql: str, args=()) -> None:
        try:
            self.db.execute(sql, args)
        except sqlite3.OperationalError as exc:
            if _full(exc):
                raise self._full_error(exc) from None
            raise

    def meta(self) -> dict:
        out = {}
        for k, v in self.db.execute("SELECT key, value FROM meta"):
            try:
                out[k.decode()] = json.loads(v.decode())
            except (UnicodeDecodeError, ValueError) as exc:
                raise ParameterError("out", f"{self.path}: the meta entry {k!r} is not UTF-8 "
                                            f"JSON ({exc}); the store is damaged") from None
        return out

    def claim(self, fingerprint: str, definition: dict) -> None:
        """Bind the store to a campaign; refuse a different one (one transaction: concurrent
        claims of one store agree)."""
        self._write("BEGIN IMMEDIATE")
        try:
            meta = self.meta()
            if not meta:
                for k, v in (("fingerprint", fingerprint), ("definition", definition),
                             ("created", time.time())):
                    self._write("INSERT INTO meta VALUES (?, ?)", (k, json.dumps(v)))
            self._write("COMMIT")
        except BaseException:
            if self.db.in_transaction:
                self.db.execute("ROLLBACK")
            raise
        if meta and meta.get("fingerprint") != fingerprint:
            changes = _diff(meta.get("definition", {}), definition)
            raise ParameterError(
                "out", f"{self.path} holds a different campaign (changed: {changes}); the results "
                "would not belong together. Use another --out folder, or delete the store to "
                "start over")

    def statuses(self) -> Mapping[int, RunStatus]:
        """The status of every sound row (damaged rows, in :attr:`damaged`, are left out)."""
        out, self.damaged = {}, {}
        for raw in self._raw():
            try:
                out[raw[0]] = _decode(raw).status
            except _Damaged as exc:
                self.damaged[raw[0]] = str(exc)
        return out

    def put(self, run: RunRecord) -> None:
        """Insert or replace the row of one run, and commit."""
        vals = (int(run.idx), run.status.value, run.kind, json.dumps(dict(run.drawn)),
                None if run.metrics is None else json.dumps(run.metrics.to_json()),
                run.message)
        acc = None if run.acceptance is None else json.dumps(run.acceptance.to_json())
        self._write(
            "INSERT INTO runs (idx, status, kind, drawn, metrics, message, wall_s, worker, "
            "attempts, finished_at, digest, acceptance) "
            "VALUES (?, ?, ?, ?, ?, ?, ?, ?, 1, ?, ?, ?) "
            "ON CONFLICT(idx) DO UPDATE SET status=excluded.status, kind=excluded.kind, "
            "drawn=excluded.drawn, metrics=excluded.metrics, message=excluded.message, "
            "wall_s=excluded.wall_s, worker=excluded.worker, attempts=attempts+1, "
            "finished_at=excluded.finished_at, digest=excluded.digest, "
            "acceptance=excluded.acceptance",
            vals + (run.wall_s, run.worker, time.time(), _digest(vals, acc), acc))

    def rows(self, skip_damaged: bool = False) -> list[RunRecord]:
        """Every row, checked; a damaged row is a :class:`~rabc.errors.ParameterError` naming
        the store and the row, or, with ``skip_damaged``, left out (and in :attr:`damaged`),
        so that it is run again."""
        out, self.damaged = [], {}
        for raw in self._raw():
            try:
                out.append(_decode(raw))
            except _Damaged as exc:
                if skip_damaged:
                    self.damaged[raw[0]] = str(exc)
                    continue
                raise ParameterError("out", f"{self.path}: the row of run {raw[0]} is damaged "
                                            f"({exc}); it is not summarised. Run the same "
                                            "`rabc campaign` command again to compute it "
                                            "again") from None
        return out

    def _raw(self):
        return self.db.execute(f"SELECT {self._select} FROM runs ORDER BY idx")


_COLUMNS = ("idx", "status", "kind", "drawn", "metrics", "message", "wall_s", "worker",
            "attempts", "finished_at", "digest", "acceptance")


class _Damaged(Exception):
    pass


def _digest(vals: tuple, acceptance: str | None = None) -> str:
    """SHA-256 of a row's results: ``(idx, status, kind, drawn, metrics, message)``, the JSON
    columns as stored, and its ``acceptance`` column where it has one (so that the rows of
    stores written before it keep their digests)."""
    vals = tuple(vals) + (() if acceptance is None else (acceptance,))
    return hashlib.sha256(json.dumps(list(vals)).encode()).hexdigest()


def _decode(raw: tuple) -> RunRecord:
    idx, st, kd, dr, me, msg, wall, worker, attempts, finished, digest, acc = raw
    vals = []
    for nm, b in zip(("status", "kind", "drawn", "metrics", "message", "acceptance"),
                     (st, kd, dr, me, msg, acc), strict=True):
        try:
            vals.append(b.decode("utf-8") if isinstance(b, bytes) else b)
        except UnicodeDecodeError as exc:
            raise _Damaged(f"its {nm} column is not UTF-8 text (byte {exc.start})") from None
    st, kd, dr, me, msg, acc = vals
    if digest is not None and (_digest((idx, st, kd or "", dr, me, msg or ""), acc)
                               != digest.decode()):
        raise _Damaged("it does not match its digest: it was changed after it was written")
    try:
        drawn, metrics = json.loads(dr), json.loads(me) if me else None
    except (TypeError, ValueError) as exc:
        raise _Damaged(f"its drawn or metrics column is not JSON: {exc}") from None
    try:
        acceptance = json.loads(acc) if acc else None
    except ValueError as exc:
        raise _Damaged(f"its acceptance column is not JSON: {exc}") from None
    if isinstance(worker, bytes):
        worker = worker.decode("utf-8", "replace")
    try:
        return RunRecord.from_json({
            "idx": idx, "status": st, "kind": kd, "drawn": drawn, "metrics": metrics,
            "message": msg, "wall_s": wall, "worker": worker, "attempts": attempts,
            "finished_at": finished, "acceptance": acceptance})
    except (KeyError, TypeError, ValueError) as exc:  # (e.g. a store of an older version)
        raise _Damaged(f"it is not a run record ({type(exc).__name__}: {exc})") from None


def _full(exc: Exception) -> bool:
    return "full" in str(exc)


def _lock(path: Path):
    """An exclusive lock on ``<path>.lock`` (the open file; closing it releases the lock)."""
    try:
        import fcntl
    except ImportError:  # (not POSIX: no lock)
        return None
    lock_path = path.with_name(path.name + ".lock")
    fh = open(lock_path, "a+")  # noqa: SIM115 (held open: closing it releases the lock)
    try:
        fcntl.flock(fh, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        fh.seek(0)
        holder = fh.read().strip()
        fh.close()
        who = f" (process {holder})" if holder.isdigit() else ""
        raise ParameterError("out", f"another campaign is running on {path}{who}: it holds "
                                    f"{lock_path}. Wait for it to end (then run this command "
                                    "again to resume), or use another --out folder") from None
    try:
        same = os.fstat(fh.fileno()).st_ino == os.stat(lock_path).st_ino
    except OSError:
        same = False
    if not same:  # the holder removed it as it ended: lock the file that is there now
        fh.close()
        return _lock(path)
    fh.seek(0)
    fh.truncate()
    fh.write(str(os.getpid()))
    fh.flush()
    return fh


_SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    idx INTEGER PRIMARY KEY,
    status TEXT NOT NULL CHECK (status IN ('ok', 'failed', 'error')),
    kind TEXT,
    drawn TEXT NOT NULL,
    metrics TEXT,
    message TEXT,
    wall_s REAL,
    worker TEXT,
    attempts INTEGER NOT NULL DEFAULT 1,
    finished_at REAL,
    digest TEXT,
    acceptance TEXT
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
