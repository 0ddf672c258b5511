"""Edits of scenario texts in tests: an edit whose pattern is not in the text fails the test,
instead of silently leaving the text (and the test's premise) unchanged."""

from __future__ import annotations


def edit(text: str, old: str, new: str, *, times: int = 1) -> str:
    """``text`` with ``old`` replaced by ``new``; ``old`` must occur exactly ``times`` times.

    >>> edit("t_final = 80.0\\n", "t_final = 80.0", "t_final = 1.0")
    't_final = 1.0\\n'
    >>> edit("t_final = 20.0\\n", "t_final = 80.0", "t_final = 1.0")
    Traceback (most recent call last):
    AssertionError: 't_final = 80.0' occurs 0 times in the text, expected 1
    """
    found = text.count(old)
    if found != times:
        raise AssertionError(f"{old!r} occurs {found} times in the text, expected {times}")
    return text.replace(old, new)
