"""The dead-zone inverse of a sampled run under noise: its switching width follows the noise.

With measurement noise whose effect on ``u_d`` is far wider than the inverse's ``ε``, the
smooth inverse (9) jumps from one branch to the other at every sign change of the noise (the
command hunts across the dead band). ``inverse_width = κ`` raises ``ε`` to ``κ σ_ud``:
``σ_ud`` from the declared sensor noise (the law reads the readings) or from the estimator's
covariance (the law reads an estimate), through ``∂u_d/∂x`` by AD.
"""

from __future__ import annotations

import casadi as ca

__all__ = ["inverse_signals", "noise_aware_inverse"]


def inverse_signals(law) -> tuple[int, ...] | None:
    """Indices of ``u_d`` and ``θ̂_d`` among the law's signals, when its command is the smooth
    inverse of ``u_d`` (``None`` otherwise: no dead-zone inverse, or CF-RABC with its own
    limit, whose inverse acts on the limited ``û``)."""
    names = list(law.signal_names)
    want = ["u_d", *(f"theta_d_hat[{k}]" for k in range(4))]
    if ("v_max" in law.params.defaults or "eps" not in law.params.defaults
            or not all(nm in names for nm in want)):
        return None
    return tuple(names.index(nm) for nm in want)


def noise_aware_inverse(sig: ca.SX, idx: tuple[int, ...], eps: ca.SX | float,
                        width: ca.SX | float) -> ca.SX:
    """The smooth dead-zone inverse (9) with its switching width ``ε`` raised to ``width``
    where that is larger: ``v = (u_d + θ̂_d2)/θ̂_d1 Φ_r(u_d) + (u_d + θ̂_d4)/θ̂_d3 Φ_l(u_d)``
    with ``Φ_r = (1 + tanh(u_d / max(ε, width)))/2``.

    ``width`` is a multiple of the standard deviation of ``u_d`` that the measurement noise and
    quantisation drive (through ``∂u_d/∂x``, by AD). With the paper's ``ε`` far below it, the
    inverse jumps from one branch to the other at every sign change of the noise on ``u_d``
    (a command hunting across the dead band); with ``ε`` at the noise's size it blends the
    branches while ``u_d`` is inside what the measurement resolves, and is the paper's inverse
    once ``|u_d|`` is well outside. Tao & Kokotović (IEEE TAC 39(1), 1994) switch their
    adaptive inverse on the sign of ``u_d``; the paper's smooth inverse replaces that switch by
    ``Φ_r`` of width ``ε``; here ``ε`` follows the noise.
    """
    ud, t1, t2, t3, t4 = (sig[k] for k in idx)
    pr = 0.5 * (1 + ca.tanh(ud / ca.fmax(eps, width)))
    return (ud + t2) / t1 * pr + (ud + t4) / t3 * (1 - pr)
