"""The certification cases: loops on which every term of the certificate can show.

The paper's examples are of order one and two with equal dead-zone slopes, and their
``δ(t) = 5000/(t² + 1)`` leaves an allowance far larger than anything the loop does: a wrong
controller tracks about as well and the inequality still holds. These cases are built so that
each piece of the proof matters:

- a third-order plant (``n = 3``): the tuning-function correction ``ρ_3`` and the smooth
  ``Θ̂`` law of step 1 are active, and CF-RABC has two command filters;
- ``θ`` enters every step (``p = 2``), so a wrong regressor or adaptation law shows in ``θ̃``;
- an asymmetric dead-zone (``m_r = 1.5``, ``m_l = 0.8``, ``b_r = 0.5``, ``b_l = −0.3``), its
  dead bands unknown;
- the plant starts off the reference (``x_1(0) = 0.5``, ``y_d(0) = 0``) and every step is
  disturbed, with a small ``δ(t) = 0.05 + 0.1/(t² + 1)``.

They are not part of the paper's study: ``rabc reproduce --certify`` runs them after it.

Examples
--------
>>> from rabc.analysis.certificate import certify
>>> loop = loop_for("rabc")
>>> certify(loop, loop.simulate(1.0)).ok
True
"""

from __future__ import annotations

from collections.abc import Mapping

import casadi as ca

from ..design.cfrabc import CFRABC
from ..design.rabc import RABC
from ..errors import InputError
from ..model.deadzone import DeadZone, DeadZoneModel
from ..model.delta import Delta
from ..model.plant import Plant
from ..model.reference import Reference
from ..model.system import StrictFeedbackSystem
from ..simulation.closedloop import ClosedLoop

__all__ = ["CONTROLLERS", "T_FINAL", "controllers", "loop_for", "plant", "reference", "system"]

#: The designs the cases certify.
CONTROLLERS = ("rabc", "cf_rabc")
#: Length of a certification run (s).
T_FINAL = 10.0


def system() -> StrictFeedbackSystem:
    """``ẋ_i = θᵀφ_i(x) + x_{i+1}``, ``ẋ_3 = θᵀφ_3(x) + u``: ``φ_1 = [tanh x_1, 0]``,
    ``φ_2 = [0, tanh x_2]``, ``φ_3 = [sin x_1, tanh x_3]``, ``θ ∈ [0, 2]²``; the dead-zone's
    slopes known, its dead bands in ``[0, 1]`` and ``[−1, 0]``."""
    return StrictFeedbackSystem(
        n=3, phi=lambda x, t: [[ca.tanh(x[0]), 0], [0, ca.tanh(x[1])],
                               [ca.sin(x[0]), ca.tanh(x[2])]],
        theta_min=[0.0, 0.0], theta_max=[2.0, 2.0],
        deadzone=DeadZoneModel.known_slopes(1.5, 0.8, br_max=1.0, bl_min=-1.0))


def plant(sys: StrictFeedbackSystem | None = None) -> Plant:
    """``θ = [0.8, 1.2]``, the dead-zone ``(1.5, 0.8, 0.5, −0.3)``, ``x(0) = [0.5, 0, 0]``,
    ``d = 0.1 [sin t, cos t, sin 2t]``."""
    return Plant(sys or system(), theta=[0.8, 1.2], deadzone=DeadZone(1.5, 0.8, 0.5, -0.3),
                 x0=[0.5, 0.0, 0.0],
                 disturbance=lambda x, t, c: [c["A"] * ca.sin(t), c["A"] * ca.cos(t),
                                              c["A"] * ca.sin(2 * t)],
                 constants={"A": 0.1})


def reference() -> Reference:
    """``y_d(t) = 0.5 sin t``."""
    return Reference(lambda t: 0.5 * ca.sin(t))


def controllers() -> Mapping[str, RABC | CFRABC]:
    """RABC and CF-RABC with the same gains, rates and ``δ``."""
    shared = dict(k=[4.0, 4.0, 4.0], c=1.0, k_s=1.0, Gamma=2.0, gamma=1.0, M=1.0, eps=0.05,
                  delta=Delta(0.1, 1.0, 1.0), delta_min=0.05, Theta_max=20.0, theta_hat0=[0.2, 0.2],
                  eta_hat0=[0.2, -0.2])
    return {"rabc": RABC(**shared), "cf_rabc": CFRABC(**shared)}


def loop_for(name: str = "rabc", spec: RABC | CFRABC | None = None) -> ClosedLoop:
    """The certification loop with one of :data:`CONTROLLERS` (or with ``spec``, synthesised
    for the same system)."""
    specs = controllers()
    if spec is None:
        if name not in specs:
            raise InputError(f"the certification cases have no controller {name!r}; choose "
                             f"one of {list(specs)}")
        spec = specs[name]
    sys_ = system()
    return ClosedLoop(plant(sys_), spec.synthesize(sys_), reference())
