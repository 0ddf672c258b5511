"""``--timeout`` (a wall-clock limit per run), ``--t-final`` (the horizon) and the progress of
a long run on a terminal."""

from __future__ import annotations

import argparse
import contextlib
import math
import sys

from ..errors import InputError
from ..scenarios import ScenarioError
from ..simulation.budget import progress_to

__all__ = ["add_t_final_argument", "add_timeout_argument", "terminal_progress", "with_t_final"]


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
