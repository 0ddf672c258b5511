"""The exceptions rabc raises for bad input.

A value that is out of range, of the wrong length or otherwise refused is a
:class:`ParameterError`, a :class:`ValueError` that also carries the name of the parameter, so
that a caller can tell which input was refused without matching the message. A value of the
wrong type (a string where a number is needed, a mapping where a sequence is needed) is a
:class:`TypeError`, as in NumPy and SciPy.

Examples
--------
>>> from rabc import DeadZone, ParameterError
>>> try:
...     DeadZone(mr=-1.0, ml=1.0, br=1.0, bl=-1.0)
... except ParameterError as exc:
...     print(exc.name, "|", exc)
mr | mr must be > 0, got -1
"""

from __future__ import annotations

__all__ = ["InputError", "InputTypeError", "ParameterError", "RabcError"]


class RabcError(Exception):
    """Base of the errors rabc raises for bad input: the ``rabc`` command reports them in one
    line and exits with status 2. Any other exception is an internal error of rabc."""


class InputError(RabcError, ValueError):
    """A value was refused (a :class:`ValueError`)."""


class InputTypeError(RabcError, TypeError):
    """A value of the wrong type was refused (a :class:`TypeError`)."""


class ParameterError(RabcError, ValueError):
    """A parameter value was refused.

    Parameters
    ----------
    name : str
        The parameter, as the user wrote it (``"k[1]"``, ``"eps"``, ``"--sample-time"``).
    message : str
        What was wrong and what is allowed, in the user's terms.
    """

    def __init__(self, name: str, message: str) -> None:
        super().__init__(message)
        self.name = name
