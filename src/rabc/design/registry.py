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
"""

from __future__ import annotations

from ..errors import ParameterError
from .avsc import AVSC
from .cfrabc import CFRABC
from .rabc import ABC, RABC, RABC1
from .rac import RAC

#: A controller specification (its ``synthesize(system)`` gives the ControllerLaw).
ControllerSpec = RABC | CFRABC | RAC | AVSC  # (ABC and RABC1 are RABC specifications)

__all__ = ["CONTROLLER_TYPES", "controller_spec"]

#: name -> factory taking keyword parameters and returning a specification
CONTROLLER_TYPES = {"rabc": RABC, "abc": ABC, "rabc1": RABC1, "rac": RAC, "avsc": AVSC,
                    "cf-rabc": CFRABC}


def controller_spec(kind: str, **params: object) -> ControllerSpec:
    """Build the specification of controller type ``kind`` from keyword parameters."""
    if kind not in CONTROLLER_TYPES:
        raise ParameterError("type", f"unknown controller type {kind!r}; choose one of "
                                     f"{', '.join(CONTROLLER_TYPES)}")
    return CONTROLLER_TYPES[kind](**params)
