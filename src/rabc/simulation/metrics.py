"""The metrics of a run, and the metrics table (``metrics.csv``).

Every run gets the same columns: whether it succeeded and how it ended, the horizon reached,
``max |e|``, the RMS error, IAE ``∫|e|``, ISE ``∫e²``, ``max |v|``, the total variation of the
command ``TV(v)`` (a chattering index), ``∫v²`` and the integrator's step count (a sampled-data
run adds ``samples``, the controller's samples, and leaves ``nsteps`` empty unless its plant
integrator's steps are counted: the fixed-step ``rk4`` one). Windowed maxima
``max |e|`` over ``[t0, t1]`` are added for the windows a caller asks for (a scenario's
``[metrics] windows``, the paper's windows in the study): the column is
``max_abs_error_<t0>_<t1>``. A window the run does not cover (it ends after the run's last
time, e.g. because the run stopped early) is left empty rather than given a made-up number.
Given a certificate (:func:`rabc.certify`, e.g. through :class:`rabc.Outcome`), its columns
are added. A row is a :class:`Metrics` record.
"""

from __future__ import annotations

import csv
import io
import math
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from .._io import atomic_write_text
from ..errors import InputTypeError, ParameterError

__all__ = [
    "BASE_METRICS",
    "CertificateMetrics",
    "Metrics",
    "WindowError",
    "check_windows",
    "integral",
    "metrics",
    "window_key",
    "write_metrics_csv",
]

#: The columns every run has, before the windows and the certificate's.
BASE_METRICS = ("success", "status", "t_final", "max_abs_error", "rms_error", "iae", "ise",
                "max_abs_v", "tv_v", "int_v2", "nsteps")


def window_key(t0: float, t1: float) -> str:
    """The column of ``max |e|`` over ``[t0, t1]``.

    >>> window_key(50.0, 80.0), window_key(0.5, 2)
    ('max_abs_error_50_80', 'max_abs_error_0.5_2')
    """
    return f"max_abs_error_{t0:g}_{t1:g}"


def check_windows(windows: Iterable) -> tuple[tuple[float, float], ...]:
    """``windows`` as a tuple of ``(t0, t1)`` pairs with ``0 <= t0 < t1``."""
    out = []
    for k, w in enumerate(windows):
        try:
            t0, t1 = (float(v) for v in w)
        except (TypeError, ValueError):
            raise InputTypeError(f"windows[{k}] must be a pair [t0, t1], got {w!r}") from None
        if not (math.isfinite(t0) and math.isfinite(t1) and 0 <= t0 < t1):
            raise ParameterError("windows", f"windows[{k}] = [{t0:g}, {t1:g}] must satisfy "
                                            "0 <= t0 < t1")
        out.append((t0, t1))
    return tuple(out)


def integral(y: np.ndarray, x: np.ndarray) -> float:
    """``∫ y dx`` by the trapezoid rule on the grid ``x``."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(x))) if x.size > 1 else 0.0


@dataclass(frozen=True)
class WindowError:
    """``max |e|`` over ``[t0, t1]``; ``value`` is ``None`` when the run does not cover the
    window (it ended before ``t1``)."""

    t0: float
    t1: float
    value: float | None

    @property
    def key(self) -> str:
        """Its column, :func:`window_key`."""
        return window_key(self.t0, self.t1)


@dataclass(frozen=True)
class CertificateMetrics:
    """The certificate's columns of a metrics row (see :meth:`rabc.Certificate.metrics`).

    Attributes
    ----------
    applies : bool
        A certificate applies to the controller; when not, only ``gain_lambda_min`` is set.
    ok : bool or None
        Theorem 1 holds along the run (``None`` where none applies).
    worst_margin, worst_time, growth_58 : float or None
        The smallest margin of (57)/(58) in units of its tolerance, where it occurs, and the
        largest growth of ``V_n`` allowed by (58).
    assumption_violations : str or None
        The assumptions the run violates, ``"; "``-separated.
    gain_lambda_min : float or None
        ``λ_min(Λ)`` of the gain condition (53) (``None`` for a design without one).
    """

    applies: bool
    ok: bool | None = None
    worst_margin: float | None = None
    worst_time: float | None = None
    growth_58: float | None = None
    assumption_violations: str | None = None
    gain_lambda_min: float | None = None

    def columns(self) -> list[tuple[str, object]]:
        """``(column, value)`` in the order of ``metrics.csv``."""
        return [("gain_lambda_min", self.gain_lambda_min),
                ("certificate_ok", self.ok if self.applies else "n/a"),
                ("certificate_worst_margin", self.worst_margin),
                ("certificate_worst_time", self.worst_time),
                ("certificate_growth_58", self.growth_58),
                ("assumption_violations", self.assumption_violations)]



@dataclass(frozen=True)
class Metrics:
    """The metrics of one run: one row of ``metrics.csv`` (see the module docstring).

    Columns are also reachable by name (:meth:`column`), the names a scenario's
    ``rank_by`` and ``[tune]`` constraints use. It round-trips through JSON
    (:meth:`to_json`, :meth:`from_json`: the campaign stores keep it so).

    Examples
    --------
    >>> m = Metrics(True, "success", 2.0, 0.1, 0.05, 0.1, 0.01, 3.0, 4.0, 5.0, 120,
    ...             windows=(WindowError(1.0, 2.0, 0.02),))
    >>> m.column("max_abs_error_1_2"), Metrics.from_json(m.to_json()) == m
    (0.02, True)
    """

    success: bool
    status: str
    t_final: float
    max_abs_error: float
    rms_error: float
    iae: float
    ise: float
    max_abs_v: float
    tv_v: float
    int_v2: float
    nsteps: int | None
    samples: int | None = None
    windows: tuple[WindowError, ...] = ()
    certificate: CertificateMetrics | None = None

    def window(self, t0: float, t1: float) -> float | None:
        """``max |e|`` over ``[t0, t1]`` (``None`` when the run does not cover it)."""
        return self.column(window_key(t0, t1))

    def columns(self) -> list[tuple[str, object]]:
        """``(column, value)`` in the order of ``metrics.csv``."""
        out: list[tuple[str, object]] = [(k, getattr(self, k)) for k in BASE_METRICS]
        if self.samples is not None:
            out.append(("samples", self.samples))
        out += [(w.key, w.value) for w in self.windows]
        if self.certificate is not None:
            out += self.certificate.columns()
        return out

    def column(self, name: str) -> object:
        """The value of the column ``name`` (``KeyError`` naming the columns there are)."""
        for k, v in self.columns():
            if k == name:
                return v
        raise KeyError(f"no metric {name!r}; available: "
                       f"{', '.join(k for k, _ in self.columns())}")

    def to_json(self) -> dict[str, object]:
        """The columns as a JSON object (plain Python numbers)."""
        return {k: _plain(v) for k, v in self.columns()}

    @classmethod
    def from_json(cls, row: Mapping[str, object]) -> Metrics:
        """The inverse of :meth:`to_json` (also reads the rows of older stores)."""
        windows = []
        for k, v in row.items():
            m = _WINDOW.fullmatch(k)
            if m:
                windows.append(WindowError(float(m[1]), float(m[2]), v))
        cert = (_certificate_of(row) if "certificate_ok" in row or "gain_lambda_min" in row
                else None)
        return cls(*(row[k] for k in BASE_METRICS), samples=row.get("samples"),
                   windows=tuple(windows), certificate=cert)


_WINDOW = re.compile(r"max_abs_error_([^_]+)_([^_]+)")


def _certificate_of(row: Mapping[str, object]) -> CertificateMetrics:
    ok = row.get("certificate_ok")
    return CertificateMetrics(applies=ok != "n/a", ok=None if ok == "n/a" else ok,
                              worst_margin=row.get("certificate_worst_margin"),
                              worst_time=row.get("certificate_worst_time"),
                              growth_58=row.get("certificate_growth_58"),
                              assumption_violations=row.get("assumption_violations"),
                              gain_lambda_min=row.get("gain_lambda_min"))


def _plain(v: object) -> object:
    if v is None or isinstance(v, str):
        return v
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    return float(v)


def metrics(result, windows: Sequence[tuple[float, float]] = (),
            certificate: CertificateMetrics | None = None) -> Metrics:
    """The metrics of ``result`` (see the module docstring), with the columns of its
    ``certificate`` (:meth:`rabc.Certificate.metrics`) when one is given."""
    t = result.time
    e = result.signals["z1"]
    v = result.signals.get("v", np.zeros(1))
    t_end = float(t[-1]) if t.size else 0.0
    span = float(t[-1] - t[0]) if t.size > 1 else 1.0
    sampled = bool(result.stats.samples)  # the controller's samples; plant steps if counted
    wins = []
    for t0, t1 in check_windows(windows):
        covered = t.size > 0 and t1 <= t_end + 1e-9 * max(1.0, abs(t_end))
        wins.append(WindowError(t0, t1, result.max_abs_error(t0, t1) if covered else None))
    return Metrics(
        success=bool(result.success),
        status=result.status.label,
        t_final=t_end,
        max_abs_error=float(np.max(np.abs(e))) if e.size else float("nan"),
        rms_error=math.sqrt(integral(e**2, t) / span),
        iae=integral(np.abs(e), t),
        ise=integral(e**2, t),
        max_abs_v=float(np.max(np.abs(v))) if v.size else float("nan"),
        tv_v=float(np.sum(np.abs(np.diff(v)))),
        int_v2=integral(v**2, t) if v.size == t.size else float("nan"),
        nsteps=(int(result.stats.nsteps) or None) if sampled else int(result.stats.nsteps),
        samples=int(result.stats.samples) if sampled else None,
        windows=tuple(wins),
        certificate=certificate,
    )


def _cell(v: object) -> object:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return v


def write_metrics_csv(path, rows: Sequence[Metrics],
                      labels: Sequence[Mapping[str, str]] = ()) -> None:
    """Write metrics rows as CSV, atomically (a crash leaves no partial file).

    ``labels`` (one per row, e.g. ``{"example": "example1", "controller": "rabc"}``) come
    first. Empty cells mark values that do not apply (a window the run does not cover, a
    certificate that does not apply).
    """
    if labels and len(labels) != len(rows):
        raise ValueError(f"write_metrics_csv: {len(labels)} labels for {len(rows)} rows")
    dicts = [{**(labels[i] if labels else {}), **dict(m.columns())} for i, m in enumerate(rows)]
    cols: list[str] = []
    for row in dicts:
        cols += [k for k in row if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, restval="")
    w.writeheader()
    for row in dicts:
        w.writerow({k: _cell(v) for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())
