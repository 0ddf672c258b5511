"""Baseline controllers of the paper's comparison (RAC, AVSC).

ABC and RABC1 are configurations of :class:`rabc.RABC` (``robust=False`` and
``compensate_deadzone=False``).
"""

from __future__ import annotations

__all__ = ["paper_baselines"]


def paper_baselines(example: int) -> dict:
    """The baselines of Example 1 or 2 with the paper's parameters, by name."""
    return {}
