"""What a run may still spend: integrator steps (``max_steps``) and wall time (``timeout``).

CVODES bounds its steps per output interval only (``max_num_steps``), so a continuous run is
integrated in sessions over the output grid, each with a per-interval cap whose worst case (the
intervals of the session times the cap) fits in what is left of the run's steps: the budget is
the run's total, spent while integrating, and never exceeded. An ordinary run is one session
(``SLICE`` steps cover ``CAP_FLOOR`` steps in each of up to 10 000 output intervals). An
interval that needs more than its cap starts a new session there with a cap eight times
larger, up to what is left. The plan depends on step counts only, so a run repeats exactly;
only a run with a ``timeout`` also sizes its sessions by the time left.

A command that runs on a terminal shows the simulated time of a run that lasts longer than
:data:`PROGRESS_AFTER` seconds (:func:`progress_to`). A command whose timeout covers more than
the integration (building the controller, compiling, writing) sets a deadline
(:func:`deadline`): the runs inside it get only the wall time left of it (:func:`time_left`).
"""

from __future__ import annotations

import contextlib
import contextvars
import math
import time
from collections.abc import Callable, Iterator

__all__ = ["CAP_FLOOR", "PROGRESS_AFTER", "SLICE", "STIFF_ADVICE", "Budget", "deadline",
           "progress_to", "time_left"]

#: Worst-case steps of one integration session (between two checks of the budget and clock).
SLICE = 1_000_000
#: The smallest per-interval step cap (the first output interval of Examples 1 and 2 needs ~76).
CAP_FLOOR = 100
#: A run shows its progress on a terminal once it has lasted this long (seconds).
PROGRESS_AFTER = 2.0
#: With a timeout: the steps of the first session (before the rate of steps is known), and the
#: longest a session may last (seconds, at the measured rate).
FIRST_SESSION, SESSION_S = 20_000, 2.0
#: What a run that spends its steps or its wall time is told (the same advice as in
#: docs/tutorial-scenario.md, "A step budget that runs out").
STIFF_ADVICE = ("the loop is unstable there or too stiff for these gains: make it less stiff "
                "(a δ(t) that decays more slowly or has a floor, delta_min, then a lower k_s or "
                "k; not a lower Theta_max)")

_progress: contextvars.ContextVar[Callable | None] = contextvars.ContextVar("rabc_progress",
                                                                            default=None)


_deadline: contextvars.ContextVar[float | None] = contextvars.ContextVar("rabc_deadline",
                                                                         default=None)


@contextlib.contextmanager
def deadline(timeout: float | None) -> Iterator[None]:
    """Inside the block, everything must end within ``timeout`` seconds of its start
    (``None``: no deadline).

    >>> with deadline(60.0):
    ...     0 < time_left() <= 60.0
    True
    >>> time_left() is None
    True
    """
    token = _deadline.set(None if timeout is None else time.perf_counter() + timeout)
    try:
        yield
    finally:
        _deadline.reset(token)


def time_left() -> float | None:
    """Seconds left before the deadline (negative once it has passed; ``None``: none)."""
    end = _deadline.get()
    return None if end is None else end - time.perf_counter()


@contextlib.contextmanager
def progress_to(report: Callable[[float, float, float], None] | None) -> Iterator[None]:
    """Inside the block, runs that last long call ``report(t, t_final, elapsed_s)``."""
    token = _progress.set(report)
    try:
        yield
    finally:
        _progress.reset(token)


class Budget:
    """The steps and wall time left to a run of horizon ``t_final``.

    Examples
    --------
    >>> b = Budget(max_steps=1000, timeout=None, t_final=10.0)
    >>> b.plan(intervals=50)
    (50, 1000)
    >>> b.spend(400); b.steps_left
    600
    """

    def __init__(self, max_steps: int, timeout: float | None, t_final: float) -> None:
        left = time_left()
        #: inside a :func:`deadline`, the timeout is what is left of it
        self.shared = left is not None and (timeout is None or left < timeout)
        if self.shared:
            timeout = max(left, 0.0)
        self.max_steps, self.timeout, self.t_final = int(max_steps), timeout, float(t_final)
        self.used = 0
        self.start = time.perf_counter()
        self.need = CAP_FLOOR  # steps per interval that the run is known to need
        self.per_interval = 0.0  # steps per interval of the last whole session
        self.strict = False  # after an overrun: no session may exceed what is left
        self._report = _progress.get()

    @property
    def steps_left(self) -> int:
        return self.max_steps - self.used

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def expired(self) -> bool:
        """The run has used up its wall time."""
        return self.timeout is not None and self.elapsed() >= self.timeout

    def _allowance(self) -> int:
        """Steps the next session may take: what is left, and with a timeout what the measured
        rate affords in the time left (at most :data:`SESSION_S` seconds)."""
        left = self.steps_left
        if self.timeout is not None:
            if self.used == 0:
                return min(left, FIRST_SESSION)
            rate = self.used / max(self.elapsed(), 1e-6)
            span = min(self.timeout - self.elapsed(), SESSION_S)
            left = min(left, max(1, math.ceil(rate * span)))
        return left

    def plan(self, intervals: int) -> tuple[int, int]:
        """``(m, cap)``: the next session covers ``m`` of the ``intervals`` left, with at most
        ``cap`` steps in each (``cap`` within the allowance). A session takes at most
        :data:`SLICE` steps unless one interval needs more, is expected (at the rate of the last
        session) to stay within the allowance, and in strict mode cannot exceed it."""
        allowance = self._allowance()
        cap = max(1, min(allowance, max(self.need, SLICE // intervals)))
        if self.strict:
            m = allowance // cap
        else:
            m = SLICE // cap
            if self.per_interval > 0:
                m = min(m, math.ceil(allowance / self.per_interval))
        return max(1, min(intervals, m)), cap

    def spend(self, steps: int) -> None:
        """Count ``steps`` taken."""
        self.used += int(steps)

    def reached(self, t: float) -> None:
        """The run has reached ``t``: show it if the run has lasted long."""
        if self._report is not None and self.elapsed() >= PROGRESS_AFTER:
            self._report(t, self.t_final, self.elapsed())

    def overrun(self, used_before: int) -> bool:
        """The last session went past ``max_steps``: it is to be integrated again from its
        start (``used_before`` steps), in strict sessions."""
        if self.used <= self.max_steps:
            return False
        self.used, self.strict = used_before, True
        return True

    def hit_cap(self, cap: int) -> bool:
        """An interval needed more than ``cap`` steps (counted): ``True`` when that was all the
        run had left (the budget is exhausted); otherwise later sessions get larger caps."""
        if self.steps_left <= 0:
            return True
        self.need = max(self.need, 8 * cap)
        self.per_interval = max(self.per_interval, cap)
        return False

    def settle(self, steps: int, m: int) -> None:
        """After a whole session of ``m`` intervals in ``steps`` steps."""
        self.per_interval = steps / m
        self.need = max(CAP_FLOOR, min(self.need, 8 * math.ceil(self.per_interval)))

    def timeout_message(self, t: float) -> str:
        steps = f", {self.used} integrator steps" if self.used else ""
        of = " left of the command's timeout" if self.shared else ""
        return (f"timeout: the run reached t = {t:.6g} s of t_final = {self.t_final:g} s in "
                f"{self.elapsed():.3g} s of wall time (timeout = {self.timeout:.3g} s"
                f"{of}{steps}); "
                f"{STIFF_ADVICE}; raise timeout only for a run that is otherwise as wanted")

    def budget_message(self, t: float, largest: str) -> str:
        return (f"step budget exhausted at t = {t:.6g} s of t_final = {self.t_final:g} s: "
                f"the next output step needs more steps than are left of max_steps = "
                f"{self.max_steps} (the default is 2 000 000); {largest}; {STIFF_ADVICE}; "
                "raise max_steps only for a run that is otherwise as wanted")
