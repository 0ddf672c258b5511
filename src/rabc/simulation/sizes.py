"""What a run would hold, estimated before anything is allocated: its output points and the
memory of its logged signals.

A continuous run stores ``⌈t_final / dt⌉ + 1`` output points, a sampled-data run
``t_final / Ts`` samples of ``substeps`` points each; every point holds one float per logged
signal. A run of more than :data:`MAX_POINTS` points, or whose signals would take more than
:data:`MAX_BYTES`, is refused with the numbers (it would exhaust the memory long before it
finished: 10⁷ points of Example 2's 34 signals and states take 2.7 GB).

Examples
--------
>>> grid_points(80.0, 0.01)
8001.0
>>> try:
...     check_points(80.0, 1e-12, columns=34)
... except ParameterError as exc:
...     print(exc.name)
...     for part in str(exc).split("; "):
...         print(part)
dt
dt = 1e-12 gives 8e+13 output points (t_final / dt = 80 / 1e-12)
at most 10 000 000 are allowed: raise dt or shorten t_final
"""

from __future__ import annotations

import math

from ..errors import ParameterError

__all__ = ["MAX_BYTES", "MAX_POINTS", "check_points", "grid_points", "sampled_points",
           "size_problem"]

#: The most output points a run may store (samples × substeps for a sampled-data run).
MAX_POINTS = 10_000_000
#: The most memory a run's logged signals may take (bytes): 2 GiB.
MAX_BYTES = 2 * 2**30


def grid_points(t_final: float, dt: float) -> float:
    """Output points of a continuous run (a float: ``inf`` where the ratio overflows)."""
    ratio = t_final / dt
    return math.ceil(ratio - 1e-9) + 1.0 if math.isfinite(ratio) else math.inf


def sampled_points(t_final: float, Ts: float, substeps: int = 1) -> tuple[float, float]:
    """``(samples, output points)`` of a sampled-data run (``inf`` where they overflow)."""
    samples = t_final / Ts
    if not math.isfinite(samples):
        return math.inf, math.inf
    samples = float(math.floor(samples + 1e-9))
    return samples, samples * substeps + 1.0


def _bytes(n: float) -> str:
    for unit, size in (("TB", 1e12), ("GB", 1e9), ("MB", 1e6)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.3g} bytes"


def size_problem(points: float, columns: int, *, what: str, lower: str) -> str | None:
    """Why a run of ``points`` output points of ``columns`` signals is too large (``None``:
    it is not). ``what`` says where the points come from, ``lower`` how to make fewer."""
    if points > MAX_POINTS:
        return (f"gives {points:.3g} output points ({what}); at most "
                f"{MAX_POINTS:,} are allowed".replace(",", " ") + f": {lower}")
    need = points * columns * 8.0
    if need > MAX_BYTES:
        return (f"gives {points:.3g} output points ({what}) of {columns} signals, about "
                f"{_bytes(need)} of memory; at most {_bytes(MAX_BYTES)} is allowed: {lower}")
    return None


def check_points(t_final: float, step: float, *, columns: int, name: str = "dt",
                 substeps: int = 1, sampled: bool = False, subject: str | None = None) -> None:
    """Refuse a run to ``t_final`` on steps of ``step`` (``dt``, or the sample time ``Ts``
    with ``sampled``) whose grid would be too large: a
    :class:`~rabc.errors.ParameterError` naming ``name`` (its message starts with
    ``subject``, by default ``"name = step"``). ``columns``: the signals the run logs per
    point.

    >>> check_points(80.0, 1e-3, columns=34, name="Ts", sampled=True)
    """
    if sampled:
        points = sampled_points(t_final, step, substeps)[1]
        what = (f"t_final / {name} = {t_final:g} / {step:g} samples"
                + (f" of {substeps} points each" if substeps > 1 else ""))
    else:
        points = grid_points(t_final, step)
        what = f"t_final / {name} = {t_final:g} / {step:g}"
    reason = size_problem(points, columns, what=what, lower=f"raise {name} or shorten t_final")
    if reason is not None:
        raise ParameterError(name, f"{subject or f'{name} = {step:g}'} {reason}")
