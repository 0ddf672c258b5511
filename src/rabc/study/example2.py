"""Example 2 (66): ``ẋ1 = x2``, ``ẋ2 = u(v) - σ x2 + d``, n = 2.

The plant, reference and RABC gains are those of the shipped scenario file
``rabc/scenarios/example2.toml`` (``rabc simulate example2`` runs the same loop).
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
    "controllers",
    "loop",
    "plant",
    "rabc",
    "rabc1",
    "reference",
    "scenario",
    "system",
]

CONTROLLERS = ("rabc", "rac", "rabc1")


def scenario() -> Scenario:
    """The shipped scenario ``example2.toml``."""
    return _scenario("example2")


def system() -> StrictFeedbackSystem:
    """Known structure: θ = σ ∈ [0, 10], φ_1 = 0, φ_2 = -x2, known slopes m_r = m_l = 1."""
    return scenario().system()


def plant(sys: StrictFeedbackSystem | None = None) -> Plant:
    """True values: σ = 3, b_r = 5, b_l = -3, d = 0.5 sin t, x(0) = 0 [resolved]."""
    return scenario().plant(sys or system())


def reference() -> Reference:
    """``y_d(t) = atan(sin t)(1 - e^{-0.01 t³})``."""
    return scenario().reference()


def rabc(**changes) -> RABC:
    """The paper's RABC gains for Example 2 (c1 = ks1 = 1, γ = diag{15, 7}, Θ boxes [0, 60],
    projection widths 0.1 [resolved])."""
    spec = scenario().controller()
    return spec.with_(**changes) if changes else spec


def rabc1(**changes) -> RABC:
    """RABC1: RABC without dead-zone compensation, the same other parameters."""
    return rabc(compensate_deadzone=False, **changes)


def controllers() -> Mapping[str, ControllerSpec]:
    """Every controller the paper compares in Example 2, by name."""
    return {"rabc": rabc(), "rabc1": rabc1(), **paper_baselines(2)}


def loop(name: str = "rabc", **changes) -> ClosedLoop:
    """The closed loop of Example 2 with one of its controllers."""
    specs = controllers()
    name = controller_type(name) or name  # any spelling: "RABC", "rabc"
    if name not in specs:
        raise InputError(f"Example 2 has no controller {name!r}; choose one of {list(specs)}")
    spec = specs[name].with_(**changes) if changes else specs[name]
    sys_ = system()
    return ClosedLoop(plant(sys_), spec.synthesize(sys_), reference())
