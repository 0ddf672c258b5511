"""The loops the benchmark runs besides the paper's examples."""

from __future__ import annotations

import casadi as ca

from rabc import (
    RABC,
    ClosedLoop,
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    StrictFeedbackSystem,
)

__all__ = ["THIRD_ORDER_T", "third_order_loop"]

#: Horizon of the third-order runs (s).
THIRD_ORDER_T = 20.0


def third_order_loop() -> ClosedLoop:
    """n = 3, mismatched disturbances d1, d2, d3 ≠ 0, all four dead-zone entries unknown
    (slope estimates projected into [0.5, 2]); RABC with k = 5, δ = 1/(t² + 1)."""
    system = StrictFeedbackSystem(
        n=3, phi=lambda x, t: [[ca.sin(x[0])], [x[1] * ca.cos(x[0])], [-x[2]]],
        theta_min=[0.0], theta_max=[2.0], deadzone=DeadZoneModel.all_unknown(0.5, 2.0, 2.0))
    plant = Plant(system, theta=[1.0], deadzone=DeadZone(1.2, 0.8, 0.5, -0.4), x0=[0.2, 0, 0],
                  disturbance=lambda x, t, c: [c["d1"] * ca.sin(t), c["d2"] * ca.cos(2 * t),
                                               c["d3"] * ca.sin(3 * t)],
                  constants={"d1": 0.1, "d2": 0.2, "d3": 0.3})
    spec = RABC(k=5.0, c=1.0, k_s=1.0, Gamma=2.0, gamma=2.0, M=1.0, eps=0.05,
                delta=Delta(1.0, 1.0, 1.0), Theta_max=20.0, theta_hat0=0.5, Theta_hat0=0.0,
                eta_hat0=[1.0, 0.0, 1.0, 0.0])
    return ClosedLoop(plant, spec.synthesize(system), Reference(lambda t: 0.5 * ca.sin(t)))
