"""The record of one campaign (or tune) run, as the store keeps it."""

from __future__ import annotations

import enum
from collections.abc import Mapping
from dataclasses import dataclass, field

from ..analysis.acceptance import AcceptanceResult
from ..simulation.metrics import Metrics

__all__ = ["RunRecord", "RunStatus"]


class RunStatus(enum.Enum):
    """How a run of a campaign went."""

    OK = "ok"
    """The simulation reached ``t_final``."""
    FAILED = "failed"
    """The simulation stopped early (:attr:`RunRecord.kind` says how)."""
    ERROR = "error"
    """The run could not be made (values the scenario refuses, a lost worker, …)."""


@dataclass(frozen=True)
class RunRecord:
    """One run: its index, status, drawn values, metrics and where it ran.

    Attributes
    ----------
    idx : int
        The run's index in the campaign's design (the store's key).
    status : RunStatus
    drawn : mapping of str to float
        The run's values, by dotted path.
    metrics : Metrics or None
        ``None`` for a run that could not be made.
    message : str
        Why a run failed or could not be made (empty otherwise).
    kind : str
        How a failed run ended: a :class:`~rabc.simulation.result.Status` label such as
        ``state_bound``, or ``error``; empty for a run that is ok.
    wall_s : float or None
        Wall time of the run.
    worker : str
        ``host:pid`` of the process that ran it, with ``/native`` or ``/compiled``.
    acceptance : AcceptanceResult or None
        The scenario's ``[acceptance]`` criteria on the run (``None`` when it has none, or the
        run could not be made).
    attempts, finished_at
        Set by the store: how often the run was made, and when (Unix time) it was last
        recorded.

    Examples
    --------
    >>> r = RunRecord(3, RunStatus.ERROR, {"plant.deadzone.br": -1.0}, None, "br < 0", "error")
    >>> RunRecord.from_json(r.to_json()) == r
    True
    """

    idx: int
    status: RunStatus
    drawn: Mapping[str, float]
    metrics: Metrics | None = None
    message: str = ""
    kind: str = ""
    wall_s: float | None = None
    worker: str = ""
    attempts: int = 1
    finished_at: float | None = field(default=None, compare=False)
    acceptance: AcceptanceResult | None = None

    @property
    def ok(self) -> bool:
        return self.status is RunStatus.OK

    def to_json(self) -> dict[str, object]:
        return {"idx": self.idx, "status": self.status.value, "drawn": dict(self.drawn),
                "metrics": None if self.metrics is None else self.metrics.to_json(),
                "message": self.message, "kind": self.kind, "wall_s": self.wall_s,
                "worker": self.worker, "attempts": self.attempts,
                "finished_at": self.finished_at,
                "acceptance": None if self.acceptance is None else self.acceptance.to_json()}

    @classmethod
    def from_json(cls, d: Mapping[str, object]) -> RunRecord:
        me, acc = d.get("metrics"), d.get("acceptance")
        return cls(int(d["idx"]), RunStatus(d["status"]), dict(d["drawn"]),
                   None if me is None else Metrics.from_json(me), d.get("message") or "",
                   d.get("kind") or "", d.get("wall_s"), d.get("worker") or "",
                   int(d.get("attempts") or 1), d.get("finished_at"),
                   None if acc is None else AcceptanceResult.from_json(acc))
