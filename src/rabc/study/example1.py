"""Example 1 (59): ``ẋ = b u(v) + a (1 - e^{-x})/(1 + e^{-x}) + d(t)``, n = 1.

The plant, reference and RABC gains are those of the shipped scenario file
``rabc/scenarios/example1.toml`` (``rabc simulate example1`` runs the same loop).
"""

from __future__ import annotations

from collections.abc import Mapping

from ..design.rabc import RABC
from ..design.registry import ControllerSpec, controller_type
from ..errors import InputError
from ..model.plant import Plant
from ..model.reference import Reference
from ..model.system import StrictFeedbackSystem
from ..scenarios import Scenario
from ..simulation.closedloop import ClosedLoop
from .common import T_FINAL, paper_baselines
from .common import scenario as _scenario

__all__ = [
    "CONTROLLERS",
    "T_FINAL",
    "abc",
    "controllers",
    "loop",
    "plant",
    "rabc",
    "reference",
    "scenario",
    "system",
]

CONTROLLERS = ("rabc", "rac", "abc", "avsc")


def scenario() -> Scenario:
    """The shipped scenario ``example1.toml``."""
    return _scenario("example1")


def system() -> StrictFeedbackSystem:
    """Known structure: ``φ(x) = (1 - e^{-x})/(1 + e^{-x})``, θ = a ∈ [0, 5], symmetric dead-zone
    with known slopes ``m_r = m_l = 1``."""
    return scenario().system()


def plant(sys: StrictFeedbackSystem | None = None) -> Plant:
    """True values: a = 1, b_r = -b_l = 1, d = 0.6 sin t, x(0) = 0 [resolved]."""
    return scenario().plant(sys or system())


def reference() -> Reference:
    """``y_d(t) = atan(sin t)(1 - e^{-0.01 t³})``."""
    return scenario().reference()


def rabc(**changes) -> RABC:
    """The paper's RABC gains for Example 1 (projection widths 0.1 [resolved])."""
    spec = scenario().controller()
    return spec.with_(**changes) if changes else spec


def abc(**changes) -> RABC:
    """ABC: RABC without the robust term, the same other parameters."""
    return rabc(robust=False, **changes)


def controllers() -> Mapping[str, ControllerSpec]:
    """Every controller the paper compares in Example 1, by name."""
    return {"rabc": rabc(), "abc": abc(), **paper_baselines(1)}


def loop(name: str = "rabc", **changes) -> ClosedLoop:
    """The closed loop of Example 1 with one of its controllers."""
    specs = controllers()
    name = controller_type(name) or name  # any spelling: "RABC", "rabc"
    if name not in specs:
        raise InputError(f"Example 1 has no controller {name!r}; choose one of {list(specs)}")
    spec = specs[name].with_(**changes) if changes else specs[name]
    sys_ = system()
    return ClosedLoop(plant(sys_), spec.synthesize(sys_), reference())
