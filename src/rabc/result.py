"""Simulation results: the time grid, named signals, metrics and export."""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ._io import atomic_write_text

__all__ = ["Result", "metrics_table", "write_metrics_csv"]


@dataclass
class Result:
    """The outcome of one simulation.

    Attributes
    ----------
    time : ndarray, shape (N,)
    signals : dict of str to ndarray
        Every logged signal by its stable name: ``x1``, ``yd``, ``z1``, ``alpha1``, ``u_d``,
        ``v``, ``u``, ``d1``, ``theta_hat[0]``, ``Theta_hat[0]``, ``eta_hat[0]``,
        ``theta_d_hat[0]``, ….
    success : bool
        ``False`` when the run stopped early; :attr:`message` says when and why.
    message : str
    stats : dict
        Integrator statistics (``nsteps``, …) and wall time.
    params : dict
        The numeric values the run used, by name.
    controller, example : str
        Labels for tables and plots.
    """

    time: np.ndarray
    signals: dict[str, np.ndarray]
    success: bool = True
    message: str = "ok"
    stats: dict = field(default_factory=dict)
    params: dict = field(default_factory=dict)
    controller: str = ""
    example: str = ""
    extra: dict = field(default_factory=dict)

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(
                f"no signal {name!r}; available: {', '.join(self.signals)}"
            ) from None

    @property
    def error(self) -> np.ndarray:
        """The tracking error ``e = y - y_d = z_1``."""
        return self.signals["z1"]

    def window(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """Boolean mask of the grid points with ``t0 <= t <= t1``."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        return (self.time >= lo - 1e-12) & (self.time <= hi + 1e-12)

    def max_abs_error(self, t0: float | None = None, t1: float | None = None) -> float:
        """``max |z_1|`` over ``[t0, t1]`` (NaN when the window holds no point)."""
        m = self.window(t0, t1)
        return float(np.max(np.abs(self.error[m]))) if m.any() else float("nan")

    def rms_error(self) -> float:
        return float(np.sqrt(_trapz(self.error**2, self.time) / _span(self.time)))

    def iae(self) -> float:
        """Integral of ``|e|``."""
        return float(_trapz(np.abs(self.error), self.time))

    def ise(self) -> float:
        """Integral of ``e²``."""
        return float(_trapz(self.error**2, self.time))

    def metrics(self) -> dict[str, object]:
        """The standard metrics row (see :func:`metrics_table`)."""
        v = self.signals.get("v", np.zeros(1))
        row: dict[str, object] = {
            "example": self.example,
            "controller": self.controller,
            "success": self.success,
            "t_final": float(self.time[-1]) if self.time.size else 0.0,
            "max_abs_error": self.max_abs_error(),
            "max_abs_error_0_10": self.max_abs_error(0, 10),
            "max_abs_error_50_80": self.max_abs_error(50, 80),
            "max_abs_error_70_80": self.max_abs_error(70, 80),
            "rms_error": self.rms_error(),
            "iae": self.iae(),
            "ise": self.ise(),
            "max_abs_v": float(np.max(np.abs(v))),
            "tv_v": float(np.sum(np.abs(np.diff(v)))),
            "nsteps": int(self.stats.get("nsteps", 0)),
        }
        row.update(self.extra.get("metrics", {}))
        return row

    def to_csv(self, path, names: Sequence[str] | None = None) -> None:
        """Write ``time`` and the signals (all, or ``names``) as CSV, atomically."""
        names = list(names or self.signals)
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["time", *names])
        cols = np.column_stack([self.time, *[self.signals[nm] for nm in names]])
        for row in cols:
            w.writerow([repr(float(x)) for x in row])
        atomic_write_text(path, buf.getvalue())

    def to_pandas(self):
        """The signals as a ``pandas.DataFrame`` indexed by time (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(self.signals, index=pd.Index(self.time, name="time"))

    def __repr__(self) -> str:
        status = "ok" if self.success else f"FAILED: {self.message}"
        return (f"Result({self.example} {self.controller}, {self.time.size} points, "
                f"t_final={self.time[-1] if self.time.size else 0:g}, {status})")


def _trapz(y, x) -> float:
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x))) if x.size > 1 else 0.0


def _span(x) -> float:
    return float(x[-1] - x[0]) if x.size > 1 else 1.0


def metrics_table(results: Sequence[Result]) -> list[dict[str, object]]:
    """One metrics row per result."""
    return [r.metrics() for r in results]


def write_metrics_csv(path, results: Sequence[Result]) -> None:
    """Write :func:`metrics_table` as CSV, atomically (a crash leaves no partial file)."""
    rows = metrics_table(results)
    cols: list[str] = []
    for row in rows:
        cols += [k for k in row if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, restval="")
    w.writeheader()
    for row in rows:
        w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())
