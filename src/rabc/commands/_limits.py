"""``--timeout`` (a wall-clock limit per run), ``--t-final`` (the horizon) and the progress of
a long run on a terminal.

``rabc simulate`` spends its timeout on everything it does (:func:`command_deadline`):
building the controller, compiling it, the run (which gets what is left and keeps what it
reached) and writing the outputs (bounded, see :mod:`rabc.commands.simulate`). CasADi builds a
controller without returning to Python, so a watchdog ends the command
:data:`WATCHDOG_GRACE` seconds after its timeout if it is still building (or running): one line
says what it was doing, and nothing is written.
"""

from __future__ import annotations

import argparse
import contextlib
import math
import os
import sys
import threading

from ..design.cost import build_seconds, describe_build
from ..errors import InputError
from ..scenarios import ScenarioError
from ..simulation.budget import deadline, progress_to
from ._exit import EXIT_CHECK_FAILED

__all__ = ["WATCHDOG_GRACE", "Deadline", "add_t_final_argument", "add_timeout_argument",
           "check_build_time", "command_deadline", "terminal_progress", "with_t_final"]

#: Seconds past the timeout at which the watchdog ends a command still building or running (a
#: run checks its clock between sessions of at most two seconds and stops by itself).
WATCHDOG_GRACE = 3.0


def _seconds(text: str) -> float:
    """A number of seconds > 0 (argparse's type: its message names the option)."""
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"must be a number of seconds > 0, got {text!r}")
    return value


def add_timeout_argument(parser: argparse.ArgumentParser) -> None:
    """``--timeout SECONDS``: it replaces the file's ``[simulation] timeout``."""
    parser.add_argument("--timeout", metavar="SECONDS", type=_seconds, default=None,
                        help="wall-clock limit of each run: a run that takes longer stops "
                             "with status timeout and keeps what it reached (replaces "
                             "[simulation] timeout)")


def add_t_final_argument(parser: argparse.ArgumentParser) -> None:
    """``--t-final SECONDS``: it replaces the file's ``[simulation] t_final``."""
    parser.add_argument("--t-final", metavar="SECONDS", type=_seconds, default=None,
                        help="simulate to this time instead of [simulation] t_final (a "
                             "sample time must divide it)")


def with_t_final(scenario, t_final: float | None):
    """``scenario`` run to ``--t-final`` (``None``: its own ``t_final``); a setting of the file
    that the new horizon breaks is refused naming the option."""
    try:
        return scenario.with_t_final(t_final)
    except ScenarioError as exc:
        raise InputError(f"--t-final {t_final:g} does not fit the file: {exc}") from None


def check_build_time(scenario, timeout: float | None, option: str) -> None:
    """Refuse a ``timeout`` (given by ``option``) shorter than the predicted time of building
    the scenario's controller (:func:`rabc.design.cost.build_seconds`)."""
    if timeout is not None and build_seconds(scenario.order) > timeout:
        raise InputError(f"{option} {timeout:g} s is shorter than the controller takes to "
                         f"build: {describe_build(scenario.order)}; raise {option} above "
                         f"{build_seconds(scenario.order):.2g} s")


@contextlib.contextmanager
def terminal_progress(command: str, stream=None):
    """Inside the block, a run that lasts more than two seconds shows its simulated time on
    ``stream`` (standard error) when that is a terminal."""
    stream = stream or sys.stderr
    if not stream.isatty():
        yield
        return
    shown = []

    def report(t: float, t_final: float, elapsed: float) -> None:
        stream.write(f"\rrabc {command}: t = {t:.4g} s of {t_final:g} s ({elapsed:.0f} s)  ")
        stream.flush()
        shown.append(True)

    try:
        with progress_to(report):
            yield
    finally:
        if shown:
            stream.write("\n")
            stream.flush()


class Deadline:
    """What a command is doing under its timeout (:func:`command_deadline`)."""

    def __init__(self, command: str, timeout: float | None) -> None:
        self.command, self.timeout, self.doing = command, timeout, "starting"
        self._timer: threading.Timer | None = None

    def stop_watchdog(self) -> None:
        """From here on (writing the outputs, in bounded time) the watchdog does not fire."""
        if self._timer is not None:
            self._timer.cancel()

    def _expired(self) -> None:
        sys.stderr.write(f"rabc {self.command}: timeout: {self.doing} was not done "
                         f"{WATCHDOG_GRACE:g} s after the timeout of {self.timeout:g} s; "
                         "stopped, nothing was written\n")
        sys.stderr.flush()
        os._exit(EXIT_CHECK_FAILED)  # CasADi does not return to Python: end the process


@contextlib.contextmanager
def command_deadline(command: str, timeout: float | None):
    """Inside the block, the command's runs share ``timeout`` (``None``: no limit), and a
    watchdog ends the process if the block is still busy :data:`WATCHDOG_GRACE` seconds after
    it. Yields the :class:`Deadline` (set ``doing`` to what is under way)."""
    d = Deadline(command, timeout)
    if timeout is None:
        yield d
        return
    d._timer = threading.Timer(timeout + WATCHDOG_GRACE, d._expired)
    d._timer.daemon = True
    with deadline(timeout):
        d._timer.start()
        try:
            yield d
        finally:
            d.stop_watchdog()
