"""The SQLite record of a campaign: one row per run, committed as each run finishes."""

from __future__ import annotations

import json
import sqlite3
import time
from collections.abc import Mapping
from pathlib import Path

from ..errors import ParameterError

__all__ = ["Store", "STORE_NAME"]

STORE_NAME = "campaign.sqlite"


class Store:
    """The SQLite record of a campaign: one row per run, committed as each run finishes.

    Columns of ``runs``: ``idx`` (primary key), ``status`` (``ok``: reached ``t_final``;
    ``failed``: the simulation stopped early; ``error``: the run could not be made), ``kind``
    (how a failed run ended: a :class:`~rabc.simulation.result.Status` label such as
    ``state_bound``, or ``error``), ``drawn`` and ``metrics`` (JSON), ``message``, ``wall_s``,
    ``worker``, ``attempts``, ``finished_at``.
    The ``meta`` table holds the campaign's fingerprint and definition.
    """

    def __init__(self, folder: str | Path, *, readonly: bool = False,
                 name: str = STORE_NAME) -> None:
        self.path = Path(folder) / name
        if readonly and not self.path.is_file():
            raise ParameterError("out", f"no campaign store {str(self.path)!r}; run "
                                        "`rabc campaign` first")
        try:
            uri = f"file:{self.path}?mode=ro" if readonly else str(self.path)
            self.db = sqlite3.connect(uri, uri=readonly, timeout=60, isolation_level=None)
            if not readonly:
                self.db.execute("PRAGMA journal_mode=WAL")
                self.db.execute("PRAGMA synchronous=NORMAL")  # WAL: safe against crashes
                self.db.executescript(_SCHEMA)
                cols = {r[1] for r in self.db.execute("PRAGMA table_info(runs)")}
                if "kind" not in cols:  # a store written before failures had kinds
                    self.db.execute("ALTER TABLE runs ADD COLUMN kind TEXT")
            self.db.execute("SELECT count(*) FROM runs").fetchone()
        except sqlite3.DatabaseError as exc:
            raise ParameterError("out", f"{self.path} is not a campaign store ({exc})") from None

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
            raise ParameterError(
                "out", f"{self.path} holds a different campaign (changed: {changes}); the results "
                "would not belong together. Use another --out folder, or delete the store to "
                "start over")

    def statuses(self) -> dict[int, str]:
        return dict(self.db.execute("SELECT idx, status FROM runs"))

    def put(self, row: Mapping) -> None:
        """Insert or replace the row of one run, and commit."""
        self.db.execute(
            "INSERT INTO runs (idx, status, kind, drawn, metrics, message, wall_s, worker, "
            "attempts, finished_at) VALUES (?, ?, ?, ?, ?, ?, ?, ?, 1, ?) "
            "ON CONFLICT(idx) DO UPDATE SET status=excluded.status, kind=excluded.kind, "
            "drawn=excluded.drawn, metrics=excluded.metrics, message=excluded.message, "
            "wall_s=excluded.wall_s, worker=excluded.worker, attempts=attempts+1, "
            "finished_at=excluded.finished_at",
            (int(row["idx"]), row["status"], row.get("kind", ""), json.dumps(row["drawn"]),
             None if row.get("metrics") is None else json.dumps(row["metrics"]),
             row.get("message", ""), row.get("wall_s"), row.get("worker", ""), time.time()))

    def rows(self) -> list[dict]:
        cur = self.db.execute("SELECT idx, status, kind, drawn, metrics, message, wall_s, "
                              "worker, attempts, finished_at FROM runs ORDER BY idx")
        out = []
        for idx, st, kd, dr, me, msg, w, wk, att, fin in cur:
            out.append({"idx": idx, "status": st, "kind": kd or "", "drawn": json.loads(dr),
                        "metrics": json.loads(me) if me else None, "message": msg or "",
                        "wall_s": w, "worker": wk, "attempts": att, "finished_at": fin})
        return out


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
