"""Controller types by name, and the baselines of the paper's comparison.

Every controller type is a frozen specification with ``synthesize(system) -> ControllerLaw``
and ``with_(**changes)``; all share the same closed-loop assembly, Result and metrics. ABC and
RABC1 are configurations of :class:`rabc.RABC` (``robust=False`` and
``compensate_deadzone=False``).
"""

from __future__ import annotations

from ..design.rabc import ABC, RABC, RABC1

__all__ = ["CONTROLLER_TYPES", "controller_spec", "paper_baselines"]

#: name -> factory taking keyword parameters and returning a specification
CONTROLLER_TYPES = {"rabc": RABC, "abc": ABC, "rabc1": RABC1}


def controller_spec(kind: str, **params):
    """Build the specification of controller type ``kind`` from keyword parameters."""
    if kind not in CONTROLLER_TYPES:
        raise ValueError(f"unknown controller type {kind!r}; choose one of "
                         f"{', '.join(CONTROLLER_TYPES)}")
    return CONTROLLER_TYPES[kind](**params)


def paper_baselines(example: int) -> dict:
    """The non-RABC baselines of Example 1 or 2 with the paper's parameters, by name."""
    return {}
