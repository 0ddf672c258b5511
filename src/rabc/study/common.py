"""What both of the paper's examples share; their definitions are the shipped scenario files."""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache

from ..design.avsc import AVSC
from ..design.rac import RAC
from ..design.registry import ControllerSpec
from ..errors import InputError
from ..model.delta import Delta
from ..model.reference import Reference
from ..scenarios import Scenario, load
from ..simulation.options import T_FINAL

__all__ = ["T_FINAL", "WINDOWS", "paper_baselines", "reference", "scenario"]

#: The time windows the paper's claims and figures read (transient, Fig. 6/7 insets, Fig. 3).
WINDOWS = ((0.0, 10.0), (50.0, 80.0), (70.0, 80.0))


@cache
def scenario(name: str) -> Scenario:
    """The shipped scenario ``name`` (``"example1"`` or ``"example2"``), read once."""
    return load(name)


def reference() -> Reference:
    """``y_d(t) = atan(sin t)(1 - e^{-0.01 t³})`` (§IV), from the shipped scenario files."""
    return scenario("example1").reference()


def paper_baselines(example: int) -> Mapping[str, ControllerSpec]:
    """The non-RABC baselines of Example 1 or 2 with the paper's parameters, by name.

    Example 1 (§IV): RAC with ``h1 = 2``, ``h = 2``, ``α = 6``, ``σ(t) = 5000/(t² + 1)``,
    ``β̂(0) = 0``; AVSC with ``l1 = 100``, ``Γ_a = 200``, ``Γ_b = 40``, ``Γ_d = 30``,
    ``ρ1 = 5·10⁻⁴``, ``b = 1``, and **[resolved]** ``â(0) = 0.5``, ``θ̂_d(0) = 0``,
    ``D̂(0) = 0.5``; the inverse uses RABC's ``ε = 0.01``.
    Example 2: RAC with ``s = z1/2 + z2``, ``h2 = 2``, ``h = 2``, ``α = 2``,
    ``σ(t) = 5000/(t² + 1)``, ``β̂(0) = 0``.

    Examples
    --------
    >>> sorted(paper_baselines(1)), sorted(paper_baselines(2))
    (['avsc', 'rac'], ['rac'])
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
    raise InputError(f"example must be 1 or 2, got {example!r}")
