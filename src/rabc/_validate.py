"""Input validation helpers: every error names the parameter and what is allowed.

A value of the wrong type raises :class:`TypeError`; a value of the right type that is not
allowed raises :class:`~rabc.errors.ParameterError` (a :class:`ValueError`) carrying the
parameter's name.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from .errors import InputTypeError, ParameterError

__all__ = [
    "box",
    "integer",
    "nonnegative",
    "nonnegative_vector",
    "nonpositive",
    "nonpositive_vector",
    "positive",
    "positive_vector",
    "real",
    "vector",
]


def real(name: str, value: object) -> float:
    """Return ``value`` as a finite float.

    >>> real("eps", "0.1")
    Traceback (most recent call last):
    ...
    rabc.errors.InputTypeError: eps must be a real number, got '0.1'
    """
    if isinstance(value, (str, bytes, bool, Mapping)) or value is None:
        raise InputTypeError(f"{name} must be a real number, got {value!r}")
    try:
        f = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a real number, got {value!r}") from None
    if not math.isfinite(f):
        raise ParameterError(name, f"{name} must be finite, got {f}")
    return f


def positive(name: str, value: object) -> float:
    """A finite real number > 0."""
    f = real(name, value)
    if f <= 0:
        raise ParameterError(name, f"{name} must be > 0, got {f:g}")
    return f


def nonnegative(name: str, value: object) -> float:
    """A finite real number >= 0."""
    f = real(name, value)
    if f < 0:
        raise ParameterError(name, f"{name} must be >= 0, got {f:g}")
    return f


def nonpositive(name: str, value: object) -> float:
    """A finite real number <= 0."""
    f = real(name, value)
    if f > 0:
        raise ParameterError(name, f"{name} must be <= 0, got {f:g}")
    return f


def integer(name: str, value: object, lo: int = 1) -> int:
    """An integer ``>= lo`` (a float with an integral value is accepted)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputTypeError(f"{name} must be an integer, got {value!r}")
    if not float(value).is_integer():
        raise ParameterError(name, f"{name} must be an integer, got {value!r}")
    if int(value) < lo:
        raise ParameterError(name, f"{name} must be an integer >= {lo}, got {int(value)}")
    return int(value)


def vector(name: str, value: object, length: int | None = None) -> np.ndarray:
    """A 1-D float array of finite values, with an optional required length.

    A scalar is broadcast to ``length`` when a length is given.
    """
    if isinstance(value, (str, bytes, Mapping)) or value is None:
        raise InputTypeError(f"{name} must be a number or a sequence of numbers, got {value!r}")
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise InputTypeError(f"{name} must be a number or a sequence of numbers, got "
                        f"{value!r}") from None
    if arr.ndim == 0 and length is not None:
        arr = np.full(length, float(arr))
    arr = np.atleast_1d(arr)
    if arr.ndim != 1:
        raise ParameterError(name, f"{name} must be one-dimensional, got shape {arr.shape}")
    if length is not None and arr.size != length:
        raise ParameterError(name, f"{name} must have length {length}, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise ParameterError(name, f"{name} must be finite, got {arr.tolist()}")
    return arr


def positive_vector(name: str, value: object, length: int | None = None) -> np.ndarray:
    """A vector whose entries are all > 0."""
    arr = vector(name, value, length)
    bad = np.flatnonzero(arr <= 0)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(name, f"{name}[{i}] must be > 0, got {arr[i]:g}")
    return arr


def nonnegative_vector(name: str, value: object, length: int | None = None) -> np.ndarray:
    """A vector whose entries are all >= 0."""
    arr = vector(name, value, length)
    bad = np.flatnonzero(arr < 0)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(name, f"{name}[{i}] must be >= 0, got {arr[i]:g}")
    return arr


def nonpositive_vector(name: str, value: object, length: int | None = None) -> np.ndarray:
    """A vector whose entries are all <= 0."""
    arr = vector(name, value, length)
    bad = np.flatnonzero(arr > 0)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(name, f"{name}[{i}] must be <= 0, got {arr[i]:g}")
    return arr


def box(name: str, lower: object, upper: object, length: int) -> tuple[np.ndarray, np.ndarray]:
    """A box ``lower <= upper`` of the given length."""
    lo = vector(f"{name}_min", lower, length)
    hi = vector(f"{name}_max", upper, length)
    bad = np.flatnonzero(lo > hi)
    if bad.size:
        i = int(bad[0])
        raise ParameterError(
            f"{name}_min",
            f"{name}_min[{i}] = {lo[i]:g} exceeds {name}_max[{i}] = {hi[i]:g}; "
            f"a box needs {name}_min <= {name}_max")
    return lo, hi

