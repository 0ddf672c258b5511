"""A run and its certificate, side by side (the Result itself is never changed)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

from ..simulation.closedloop import ClosedLoop
from ..simulation.metrics import Metrics, metrics
from ..simulation.result import Result
from .certificate import Certificate, certify

__all__ = ["Outcome", "certified"]


@dataclass(frozen=True)
class Outcome:
    """One run (:class:`~rabc.simulation.result.Result`) and, where it was checked, its
    certificate (:func:`rabc.certify`).

    What needs both reads them from here: the metrics row (with the certificate's columns),
    the campaign and tune stores, the reports and the verdicts.

    Attributes
    ----------
    result : Result
    certificate : Certificate or None
        ``None`` when the run was not certified (a sampled-data run, ``certificate=False``,
        a run of a single grid point).

    Examples
    --------
    >>> from rabc.study import example1
    >>> loop = example1.loop("rabc")
    >>> out = certified(loop, loop.simulate(1.0))
    >>> out.success, out.certificate.ok, out.metrics().certificate.ok
    (True, True, True)
    """

    result: Result
    certificate: Certificate | None = None

    @property
    def success(self) -> bool:
        """The run reached ``t_final``."""
        return self.result.success

    def metrics(self, windows: Sequence[tuple[float, float]] = ()) -> Metrics:
        """The run's metrics with the certificate's columns (when it has one)."""
        cert = self.certificate.metrics() if self.certificate is not None else None
        return metrics(self.result, windows, cert)


def certified(loop: ClosedLoop, result: Result, check: bool = True) -> Outcome:
    """``result`` with its certificate (:func:`rabc.certify`), or with none when ``check`` is
    false or the run holds a single grid point."""
    cert = certify(loop, result) if check and result.time.size > 1 else None
    return Outcome(result, cert)
