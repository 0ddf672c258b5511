"""What both of the paper's examples share; their definitions are the shipped scenario files."""

from __future__ import annotations

from functools import lru_cache

from ..reference import Reference
from ..scenario import Scenario, load

T_FINAL = 80.0


@lru_cache(maxsize=None)
def scenario(name: str) -> Scenario:
    """The shipped scenario ``name`` (``"example1"`` or ``"example2"``), read once."""
    return load(name)


def reference() -> Reference:
    """``y_d(t) = atan(sin t)(1 - e^{-0.01 t³})`` (§IV), from the shipped scenario files."""
    return scenario("example1").reference()
