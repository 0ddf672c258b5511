"""Input validation helpers: every error names the parameter and what is allowed."""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np


def real(name: str, value: object) -> float:
    """Return ``value`` as a finite float, or raise ``ValueError`` naming ``name``."""
    try:
        f = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(f):
        raise ValueError(f"{name} must be finite, got {f}")
    return f


def positive(name: str, value: object) -> float:
    """A finite real number > 0."""
    f = real(name, value)
    if f <= 0:
        raise ValueError(f"{name} must be > 0, got {f:g}")
    return f


def nonnegative(name: str, value: object) -> float:
    """A finite real number >= 0."""
    f = real(name, value)
    if f < 0:
        raise ValueError(f"{name} must be >= 0, got {f:g}")
    return f


def vector(name: str, value: object, length: int | None = None) -> np.ndarray:
    """A 1-D float array of finite values, with an optional required length.

    A scalar is broadcast to ``length`` when a length is given.
    """
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None:
        raise ValueError(f"{name} must be a number or a sequence of numbers, got {value!r}")
    if arr.ndim == 0 and length is not None:
        arr = np.full(length, float(arr))
    arr = np.atleast_1d(arr)
    if arr.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {arr.shape}")
    if length is not None and arr.size != length:
        raise ValueError(f"{name} must have length {length}, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def positive_vector(name: str, value: object, length: int | None = None) -> np.ndarray:
    """A vector whose entries are all > 0."""
    arr = vector(name, value, length)
    bad = np.flatnonzero(arr <= 0)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name}[{i}] must be > 0, got {arr[i]:g}")
    return arr


def nonnegative_vector(name: str, value: object, length: int | None = None) -> np.ndarray:
    """A vector whose entries are all >= 0."""
    arr = vector(name, value, length)
    bad = np.flatnonzero(arr < 0)
    if bad.size:
        i = int(bad[0])
        raise ValueError(f"{name}[{i}] must be >= 0, got {arr[i]:g}")
    return arr


def box(name: str, lower: object, upper: object, length: int) -> tuple[np.ndarray, np.ndarray]:
    """A box ``lower <= upper`` of the given length."""
    lo = vector(f"{name}_min", lower, length)
    hi = vector(f"{name}_max", upper, length)
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ValueError(
            f"{name}_min[{i}] = {lo[i]:g} exceeds {name}_max[{i}] = {hi[i]:g}; "
            f"a box needs {name}_min <= {name}_max"
        )
    return lo, hi


def no_extra(kind: str, kwargs: dict, allowed: Sequence[str] = ()) -> None:
    """Reject unknown keyword arguments with ``TypeError`` (python-control style)."""
    extra = sorted(set(kwargs) - set(allowed))
    if extra:
        raise TypeError(f"{kind} got unknown keyword argument(s): {', '.join(extra)}")
