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
When the run carries a certificate (:func:`rabc.certify`), its columns are added.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Mapping, Sequence

import numpy as np

from .._io import atomic_write_text
from ..errors import InputTypeError, ParameterError

__all__ = [
    "BASE_METRICS",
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


def metrics(result, windows: Sequence[tuple[float, float]] = ()) -> dict[str, object]:
    """One row of metrics for ``result`` (see the module docstring)."""
    t = result.time
    e = result.signals["z1"]
    v = result.signals.get("v", np.zeros(1))
    t_end = float(t[-1]) if t.size else 0.0
    span = float(t[-1] - t[0]) if t.size > 1 else 1.0
    row: dict[str, object] = {
        "success": bool(result.success),
        "status": result.status.label,
        "t_final": t_end,
        "max_abs_error": float(np.max(np.abs(e))) if e.size else float("nan"),
        "rms_error": math.sqrt(integral(e**2, t) / span),
        "iae": integral(np.abs(e), t),
        "ise": integral(e**2, t),
        "max_abs_v": float(np.max(np.abs(v))) if v.size else float("nan"),
        "tv_v": float(np.sum(np.abs(np.diff(v)))),
        "int_v2": integral(v**2, t) if v.size == t.size else float("nan"),
        "nsteps": int(result.stats.nsteps),
    }
    if result.stats.samples:  # sampled data: the controller's samples; plant steps if counted
        row["nsteps"] = int(result.stats.nsteps) or None
        row["samples"] = int(result.stats.samples)
    for t0, t1 in check_windows(windows):
        covered = t.size > 0 and t1 <= t_end + 1e-9 * max(1.0, abs(t_end))
        row[window_key(t0, t1)] = result.max_abs_error(t0, t1) if covered else None
    if result.certificate is not None:
        row.update(result.certificate.metrics())
    return row


def _cell(v: object) -> object:
    if v is None:
        return ""
    if isinstance(v, float):
        return repr(v)
    return v


def write_metrics_csv(path, rows: Sequence[Mapping | object],
                      windows: Sequence[tuple[float, float]] = ()) -> None:
    """Write metrics rows as CSV, atomically (a crash leaves no partial file).

    Each row is a mapping (e.g. ``{"example": ..., **result.metrics(windows)}``) or a Result,
    whose :meth:`~rabc.Result.metrics` with ``windows`` is used. Empty cells mark values that
    do not apply (a window the run does not cover, a certificate that does not apply).
    """
    dicts = [dict(r) if isinstance(r, Mapping) else r.metrics(windows) for r in rows]
    cols: list[str] = []
    for row in dicts:
        cols += [k for k in row if k not in cols]
    buf = io.StringIO()
    w = csv.DictWriter(buf, fieldnames=cols, restval="")
    w.writeheader()
    for row in dicts:
        w.writerow({k: _cell(v) for k, v in row.items()})
    atomic_write_text(path, buf.getvalue())
