"""Controller types by name, for scenario files and the command line.

Every controller type is a frozen specification with ``synthesize(system) -> ControllerLaw``
and ``with_(**changes)``; all share the same closed-loop assembly, Result and metrics. ABC and
RABC1 are configurations of :class:`~rabc.design.rabc.RABC` (``robust=False`` and
``compensate_deadzone=False``); RAC (reference [26] of the paper) and AVSC (reference [7]) are
their own specifications; CF-RABC (``"cf-rabc"``, the command-filtered design) is its own
specification with RABC's fields and its filters'.

Examples
--------
>>> sorted(CONTROLLER_TYPES)
['abc', 'avsc', 'cf-rabc', 'rabc', 'rabc1', 'rac']
>>> controller_spec("rac", alpha=6.0).name
'rac'

A type is found however its name is written: case, ``-``, ``_`` and spaces do not matter.

>>> controller_type("CF_RABC"), controller_type("cf-rabc"), controller_type("CFRABC")
('cf-rabc', 'cf-rabc', 'cf-rabc')
"""

from __future__ import annotations

import re

from ..errors import ParameterError
from .avsc import AVSC
from .cfrabc import CFRABC
from .rabc import ABC, RABC, RABC1
from .rac import RAC

#: A controller specification (its ``synthesize(system)`` gives the ControllerLaw).
ControllerSpec = RABC | CFRABC | RAC | AVSC  # (ABC and RABC1 are RABC specifications)

__all__ = ["CONTROLLER_TYPES", "controller_spec", "controller_type"]

#: name -> factory taking keyword parameters and returning a specification
CONTROLLER_TYPES = {"rabc": RABC, "abc": ABC, "rabc1": RABC1, "rac": RAC, "avsc": AVSC,
                    "cf-rabc": CFRABC}


def _key(name: str) -> str:
    return re.sub(r"[-_\s]", "", name).lower()


def controller_type(name: str) -> str | None:
    """The :data:`CONTROLLER_TYPES` name written ``name`` (``"CF_RABC"``, ``"CF-RABC"``,
    ``"cf_rabc"`` are all ``"cf-rabc"``), or ``None`` when there is no such type."""
    if not isinstance(name, str):
        return None
    return next((k for k in CONTROLLER_TYPES if _key(k) == _key(name)), None)


def controller_spec(kind: str, **params: object) -> ControllerSpec:
    """Build the specification of controller type ``kind`` (any spelling, see
    :func:`controller_type`) from keyword parameters."""
    name = controller_type(kind)
    if name is None:
        raise ParameterError("type", f"unknown controller type {kind!r}; choose one of "
                                     f"{', '.join(CONTROLLER_TYPES)}")
    return CONTROLLER_TYPES[name](**params)
