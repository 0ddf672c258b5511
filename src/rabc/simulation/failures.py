"""Where and why a continuous run failed, in words, with the partial result kept.

A run is one CVODES session; when it fails, what it reached is kept and the failure is
described: the state or signal that became NaN or Inf (with the time it starts, bisected), the
state that left its bound, or the integrator's own failure. The step budget and the wall-time
limit are :mod:`rabc.simulation.budget`'s.
"""

from __future__ import annotations

import contextlib
import io
import math
import re
import sys
import threading
from collections.abc import Iterator, Mapping, Sequence

import numpy as np

from .result import Status

__all__ = ["check_states", "cvodes_flag", "describe_failure", "largest_state", "quiet",
           "user_names"]

#: what to try when a loop diverges, in the terms of a scenario file
TRY = "lower gains k or adaptation rates (Gamma, gamma), or an x0 nearer y_d(0)"


class _Held:
    """``sys.stderr`` while a :func:`quiet` block runs: what a thread inside one writes is held
    for that block, what any other thread writes goes to the stream it replaced."""

    def __init__(self, stream) -> None:
        self.stream, self.local, self.depth = stream, threading.local(), 0

    def write(self, text: str) -> int:
        held = getattr(self.local, "held", None)
        return (held if held is not None else self.stream).write(text)

    def flush(self) -> None:
        if getattr(self.local, "held", None) is None:
            self.stream.flush()

    def __getattr__(self, name: str):
        return getattr(self.stream, name)


_HOLD_LOCK = threading.Lock()


@contextlib.contextmanager
def quiet() -> Iterator[None]:
    """Hold back what CasADi prints during the block (it writes through Python's
    ``sys.stderr``: the numeric inputs of every nested Function a failure passes through,
    kilobytes of them, and SUNDIALS' notices): dropped when the block raises (the failure is
    described in words instead), passed on when it does not. Other threads' output is not
    touched."""
    with _HOLD_LOCK:
        if not isinstance(sys.stderr, _Held):
            sys.stderr = _Held(sys.stderr)
        proxy = sys.stderr
        proxy.depth += 1
    outer, proxy.local.held = getattr(proxy.local, "held", None), io.StringIO()
    try:
        yield
        text = proxy.local.held.getvalue()
    finally:
        proxy.local.held = outer
        with _HOLD_LOCK:
            proxy.depth -= 1
            if proxy.depth == 0 and sys.stderr is proxy:
                sys.stderr = proxy.stream
    if text:
        sys.stderr.write(text)


def user_names(loop, names: Sequence[str]) -> list[str]:
    """``names`` (of the loop's states or signals) with the plant's own state names in place
    of ``x1 … xn``, where the plant names its states (``psi`` for ``x1``)."""
    own = {f"x{i + 1}": nm for i, nm in enumerate(loop.plant.system.state_names)}
    return [own.get(nm, nm) for nm in names]


def cvodes_flag(text: str) -> str:
    """The ``CV_...`` flag in a CasADi error message (or its last line)."""
    m = re.search(r"CV_[A-Z_]+", text)
    return m.group(0) if m else text.strip().splitlines()[-1][:200]


def check_states(xs: np.ndarray, names: Sequence[str],
                 bound: np.ndarray) -> tuple[int, Status, str] | None:
    """``(column, status, description)`` of the first non-finite or out-of-bound state, or
    ``None``."""
    with np.errstate(invalid="ignore"):
        if (np.abs(xs) <= bound.reshape(-1, 1)).all():  # NaN compares False: fast path
            return None
    bad = ~np.isfinite(xs)
    with np.errstate(invalid="ignore"):
        big = np.abs(xs) > bound.reshape(-1, 1)
    hit = bad | big
    if not hit.any():
        return None
    col = int(np.min(np.flatnonzero(hit.any(axis=0))))
    row = int(np.flatnonzero(hit[:, col])[0])
    if bad[row, col]:
        return col, Status.NONFINITE, f"state {names[row]} became NaN or Inf"
    return col, Status.STATE_BOUND, (f"state {names[row]} left the bound ±{bound[row]:g} "
                                     f"(state_bound; value {xs[row, col]:.4g})")


def largest_state(loop, t: float, s: np.ndarray) -> str:
    """``"the largest state at t = … s was x1 = …"``."""
    j = int(np.argmax(np.abs(s)))
    name = user_names(loop, loop.state_names)[j]
    return f"the largest state at t = {t:.6g} s was {name} = {s[j]:.4g}"


def describe_failure(loop, t_fail: float, t_last: float, s: np.ndarray, P: np.ndarray,
                     flag: str, stats: Mapping[str, float], dt: float) -> tuple[Status, str]:
    """The status and message of an integrator failure at ``t_fail``.

    ``s`` is the last good state, at ``t_last``; ``dt`` the output step.
    """
    def first_bad(t: float):
        sig = np.asarray(loop.signals_fn(t, s, P)).ravel()
        bad = np.flatnonzero(~np.isfinite(sig))
        if bad.size:
            return f"signal {user_names(loop, loop.signal_names)[bad[0]]}"
        rhs = np.asarray(loop.rhs(t, s, P)).ravel()
        bad = np.flatnonzero(~np.isfinite(rhs))
        return (f"the derivative of state {user_names(loop, loop.state_names)[bad[0]]}"
                if bad.size else None)

    # a value that turns NaN or Inf in time, with the last good state? probe from t_fail to
    # two output steps on, then bisect for the time it starts
    span = max(t_fail - t_last, 0.0) + 2.0 * dt
    probes = [t_fail + span * f for f in (0, 1e-12, 1e-9, 1e-6, 1e-3, 1e-2, 0.1, 0.25, 0.5, 1)]
    good = t_last
    for tp in probes:
        what = first_bad(tp)
        if what is None:
            good = tp
            continue
        lo, hi = good, tp
        if first_bad(lo) is None:
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if first_bad(mid) is None:
                    lo = mid
                else:
                    hi = mid
        what = first_bad(hi)
        return Status.NONFINITE, (f"{what} became NaN or Inf at t = {hi:.6g} s; the integrator "
                                  f"stopped at t = {t_fail:.6g} s ({flag})")
    largest = largest_state(loop, t_last, s)
    if "RHSFUNC" in flag:
        return Status.NONFINITE, (
            f"the closed-loop right-hand side (or its Jacobian) became NaN or Inf at "
            f"t = {t_fail:.6g} s ({flag}); {largest}; the state may be escaping to infinity "
            f"there; try {TRY}")
    h = float(stats.get("hcur", float("nan")))
    step = f", step size {h:.3g}" if math.isfinite(h) else ""
    return Status.INTEGRATOR_FAILURE, (
        f"integrator failed at t = {t_fail:.6g} s ({flag}{step}); {largest}; the closed loop "
        f"is likely unstable or ill-conditioned there; try {TRY}")
