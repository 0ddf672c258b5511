"""Example 2 (66): ``ẋ1 = x2``, ``ẋ2 = u(v) - σ x2 + d``, n = 2."""

from __future__ import annotations

import casadi as ca

from ..closedloop import ClosedLoop
from ..deadzone import DeadZone, DeadZoneModel
from ..delta import Delta
from ..design.rabc import RABC
from ..system import Plant, StrictFeedbackSystem
from .common import T_FINAL, reference

__all__ = ["system", "plant", "reference", "rabc", "rabc1", "controllers", "loop", "T_FINAL"]

CONTROLLERS = ("rabc", "rac", "rabc1")


def system() -> StrictFeedbackSystem:
    """Known structure: θ = σ ∈ [0, 10], φ_1 = 0, φ_2 = -x2, known slopes m_r = m_l = 1."""
    return StrictFeedbackSystem(
        n=2,
        phi=lambda x, t: [[0.0 * x[0]], [-x[1]]],
        theta_min=[0.0],
        theta_max=[10.0],
        deadzone=DeadZoneModel.known_slopes(1.0, 1.0),
        theta_names=("sigma",),
    )


def plant(sys: StrictFeedbackSystem | None = None) -> Plant:
    """True values: σ = 3, b_r = 5, b_l = -3, d = 0.5 sin t, x(0) = 0 [resolved]."""
    return Plant(
        system=sys or system(),
        theta=[3.0],
        deadzone=DeadZone(mr=1.0, ml=1.0, br=5.0, bl=-3.0),
        x0=[0.0, 0.0],
        disturbance=lambda x, t, c: [0.0 * t, c["d_amp"] * ca.sin(t)],
        constants={"d_amp": 0.5},
    )


def rabc(**changes) -> RABC:
    """The paper's RABC gains for Example 2 (c1 = ks1 = 1, γ = diag{15, 7}, Θ boxes [0, 60],
    projection widths 0.1 [resolved])."""
    spec = RABC(
        k=[200.0, 20.0], c=[1.0, 1.0], k_s=[1.0, 1.0], eps=0.1,
        delta=Delta(5000.0, 1.0, 1.0),
        Theta_min=0.0, Theta_max=60.0,
        theta_hat0=0.0, Theta_hat0=0.0, eta_hat0=0.0,
        Gamma=80.0, gamma=[15.0, 7.0], M=50.0,
    )
    return spec.with_(**changes)


def rabc1(**changes) -> RABC:
    """RABC1: RABC without dead-zone compensation, the same other parameters."""
    return rabc(compensate_deadzone=False, **changes)


def controllers() -> dict:
    """Every controller the paper compares in Example 2, by name."""
    from ..controllers import paper_baselines

    return {"rabc": rabc(), "rabc1": rabc1(), **paper_baselines(2)}


def loop(name: str = "rabc", **changes) -> ClosedLoop:
    """The closed loop of Example 2 with one of its controllers."""
    specs = controllers()
    if name not in specs:
        raise ValueError(f"Example 2 has no controller {name!r}; choose one of {list(specs)}")
    spec = specs[name].with_(**changes) if changes else specs[name]
    sys_ = system()
    return ClosedLoop(plant(sys_), spec.synthesize(sys_), reference())
