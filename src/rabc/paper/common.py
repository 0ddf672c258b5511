"""What both of the paper's examples share."""

from __future__ import annotations

import casadi as ca

from ..reference import Reference

T_FINAL = 80.0


def reference() -> Reference:
    """``y_d(t) = atan(sin t)(1 - e^{-0.01 t³})`` (§IV)."""
    return Reference(lambda t: ca.atan(ca.sin(t)) * (1 - ca.exp(-0.01 * t**3)),
                     text="atan(sin(t)) * (1 - exp(-0.01*t^3))")
