"""Example 1 (59): ``ẋ = b u(v) + a (1 - e^{-x})/(1 + e^{-x}) + d(t)``, n = 1."""

from __future__ import annotations

import casadi as ca

from ..closedloop import ClosedLoop
from ..deadzone import DeadZone, DeadZoneModel
from ..delta import Delta
from ..design.rabc import RABC
from ..system import Plant, StrictFeedbackSystem
from .common import T_FINAL, reference

__all__ = ["system", "plant", "reference", "rabc", "abc", "controllers", "loop", "T_FINAL"]

CONTROLLERS = ("rabc", "rac", "abc", "avsc")


def system() -> StrictFeedbackSystem:
    """Known structure: ``φ(x) = (1 - e^{-x})/(1 + e^{-x})``, θ = a ∈ [0, 5], symmetric dead-zone
    with known slopes ``m_r = m_l = 1``."""
    return StrictFeedbackSystem(
        n=1,
        phi=lambda x, t: [[(1 - ca.exp(-x[0])) / (1 + ca.exp(-x[0]))]],
        theta_min=[0.0],
        theta_max=[5.0],
        deadzone=DeadZoneModel.symmetric(1.0),
        theta_names=("a",),
    )


def plant(sys: StrictFeedbackSystem | None = None) -> Plant:
    """True values: a = 1, b_r = -b_l = 1, d = 0.6 sin t, x(0) = 0 [resolved]."""
    return Plant(
        system=sys or system(),
        theta=[1.0],
        deadzone=DeadZone(mr=1.0, ml=1.0, br=1.0, bl=-1.0),
        x0=[0.0],
        disturbance=lambda x, t, c: [c["d_amp"] * ca.sin(t)],
        constants={"d_amp": 0.6},
    )


def rabc(**changes) -> RABC:
    """The paper's RABC gains for Example 1 (projection widths 0.1 [resolved])."""
    spec = RABC(
        k=100.0, c=1.0, k_s=1.0, eps=0.01, delta=Delta(5000.0, 1.0, 1.0),
        Theta_min=0.0, Theta_max=30.0,
        theta_hat0=0.5, Theta_hat0=0.5, eta_hat0=0.0,
        Gamma=500.0, gamma=500.0, M=100.0,
    )
    return spec.with_(**changes)


def abc(**changes) -> RABC:
    """ABC: RABC without the robust term, the same other parameters."""
    return rabc(robust=False, **changes)


def controllers() -> dict:
    """Every controller the paper compares in Example 1, by name."""
    from ..controllers import paper_baselines

    return {"rabc": rabc(), "abc": abc(), **paper_baselines(1)}


def loop(name: str = "rabc", **changes) -> ClosedLoop:
    """The closed loop of Example 1 with one of its controllers."""
    specs = controllers()
    if name not in specs:
        raise ValueError(f"Example 1 has no controller {name!r}; choose one of {list(specs)}")
    spec = specs[name].with_(**changes) if changes else specs[name]
    sys_ = system()
    return ClosedLoop(plant(sys_), spec.synthesize(sys_), reference())
