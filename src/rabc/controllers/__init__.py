"""Controller types by name, and the baselines of the paper's comparison.

Every controller type is a frozen specification with ``synthesize(system) -> ControllerLaw``
and ``with_(**changes)``; all share the same closed-loop assembly, Result and metrics. ABC and
RABC1 are configurations of :class:`rabc.RABC` (``robust=False`` and
``compensate_deadzone=False``); RAC (reference [26] of the paper) and AVSC (reference [7]) are
their own specifications, :class:`RAC` and :class:`AVSC`.

Examples
--------
>>> sorted(paper_baselines(1)), sorted(paper_baselines(2))
(['avsc', 'rac'], ['rac'])
>>> controller_spec("rac", alpha=6.0).name
'rac'
"""

from __future__ import annotations

from ..delta import Delta
from ..design.rabc import ABC, RABC, RABC1
from .avsc import AVSC
from .rac import RAC

__all__ = ["CONTROLLER_TYPES", "controller_spec", "paper_baselines", "RAC", "AVSC"]

#: name -> factory taking keyword parameters and returning a specification
CONTROLLER_TYPES = {"rabc": RABC, "abc": ABC, "rabc1": RABC1, "rac": RAC, "avsc": AVSC}


def controller_spec(kind: str, **params):
    """Build the specification of controller type ``kind`` from keyword parameters."""
    if kind not in CONTROLLER_TYPES:
        raise ValueError(f"unknown controller type {kind!r}; choose one of "
                         f"{', '.join(CONTROLLER_TYPES)}")
    return CONTROLLER_TYPES[kind](**params)


def paper_baselines(example: int) -> dict:
    """The non-RABC baselines of Example 1 or 2 with the paper's parameters, by name.

    Example 1 (§IV): RAC with ``h1 = 2``, ``h = 2``, ``α = 6``, ``σ(t) = 5000/(t² + 1)``,
    ``β̂(0) = 0``; AVSC with ``l1 = 100``, ``Γ_a = 200``, ``Γ_b = 40``, ``Γ_d = 30``,
    ``ρ1 = 5·10⁻⁴``, ``b = 1``, and **[resolved]** ``â(0) = 0.5``, ``θ̂_d(0) = 0``,
    ``D̂(0) = 0.5``; the inverse uses RABC's ``ε = 0.01``.
    Example 2: RAC with ``s = z1/2 + z2``, ``h2 = 2``, ``h = 2``, ``α = 2``,
    ``σ(t) = 5000/(t² + 1)``, ``β̂(0) = 0``.
    """
    sigma = Delta(5000.0, 1.0, 1.0)
    if example == 1:
        return {
            "rac": RAC(alpha=6.0, h=2.0, h_z=2.0, sigma=sigma, beta_hat0=0.0),
            "avsc": AVSC(l1=100.0, Gamma_a=200.0, Gamma_b=40.0, Gamma_d=30.0, rho1=5e-4,
                         b=1.0, eps=0.01, theta_hat0=0.5, eta_hat0=0.0, D_hat0=0.5),
        }
    if example == 2:
        return {"rac": RAC(alpha=2.0, h=2.0, h_z=2.0, lam=0.5, sigma=sigma, beta_hat0=0.0)}
    raise ValueError(f"example must be 1 or 2, got {example!r}")
