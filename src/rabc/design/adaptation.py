"""Robust modifications of the adaptation laws: a smooth dead-band, bias compensation, leakage.

The laws (50)–(52) integrate whatever error drives them, measurement noise included; under
noise the estimates drift without end (``docs/theory.md`` §7a). Classical modifications stop
that, each off by default:

- **Dead-band** (the signed laws ``ϑ̇``, ``η̇``). Every law is multiplied by ``s(z; d) = S_N(r)``,
  ``r = clip((z² - d²)/(3 d²), 0, 1)``, with ``S_N`` the smoothstep polynomial of order ``N``
  (``S_N(0) = 0``, ``S_N(1) = 1``, its first ``N`` derivatives zero at both ends): the law is
  off while ``|z| <= d``, fully on from ``|z| >= 2 d``, and ``C^N`` in between. ``η̇`` is
  driven by ``z_n``; ``ϑ̇ = Γ τ_n`` by ``z_1`` (the tracking error), which every step can
  compute, so ``s(z_1) Γ`` replaces ``Γ`` in the tuning functions and ``ρ_i`` and their
  cancellation stays exact. ``d = 0`` gives ``s = 1`` exactly: the unmodified law.
- **Threshold.** ``d_i = deadband_i + κ σ_{z_i}`` with ``σ_{z_i}² = Σ_j (∂z_i/∂x_j)² σ_j²``:
  the first-order standard deviation of the noise that measurement noise ``σ_j`` on each state
  puts on ``z_i`` (``∂z_i/∂x_j = δ_ij - ∂α_{i-1}/∂x_j`` from AD, so it follows the gains and
  the state), and ``κ = 3`` by default: Gaussian noise alone exceeds ``3σ`` in 0.27 % of the
  samples.
- **Bias compensation** (the unsigned laws ``κ̇_i = γ_i c_i f(z_i)``, ``f = |z|`` or
  ``z tanh(z/δ)``). Noise does not average out of ``f``: pure noise ``n`` drives ``Θ̂_i`` at the
  mean rate ``γ_i c_i E f(n) > 0`` (``E|n| = σ sqrt(2/π)``). The law subtracts that mean,
  ``κ̇_i = s(z_i; deadband_i) κ̇₀_i - γ_i c_i E f(n)``, ``n ~ N(0, σ_{z_i}²)``, so that
  its mean rate is zero at zero error and the response to errors above the noise is kept.
  ``Theta_law = "deadband"`` instead puts ``κ̇_i`` behind the dead-band of the threshold
  (``Θ̂`` stops where the error enters the band).
- **Leakage** (σ-modification): ``κ̇`` and ``η̇`` get ``- ℓ (estimate - nominal)``, the nominal
  value being the initial estimate; the estimate forgets with time constant ``1/ℓ``. It is not
  applied to ``θ̂``: its law enters the tuning functions, and ``θ̂`` is projected already.

Examples
--------
>>> import numpy as np
>>> s = [float(deadband_factor(z, 1.0, 3)) for z in (0.5, 1.5, 2.5)]
>>> s[0], 0.0 < s[1] < 1.0, s[2]
(0.0, True, 1.0)
>>> float(deadband_factor(1e-9, 0.0, 3))   # d = 0: the law unchanged
1.0
>>> round(float(noise_mean(2.0)), 4)         # E|n| = σ sqrt(2/π)
1.5958
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import ParameterError
from ..model.values import Expr

__all__ = ["NOISE_FACTOR", "THETA_LAWS", "Adaptation", "deadband_factor", "modified", "noise_mean",
           "noise_std", "smoothstep", "threshold"]

#: ``κ``: the automatic threshold is ``κ`` standard deviations of the noise on ``z_i``
NOISE_FACTOR = 3.0

#: How the ``Θ̂`` laws treat the declared noise: subtract its mean rate, or stop in the band
THETA_LAWS = ("compensate", "deadband")

#: Gauss–Hermite rule (probabilists'; weights summing to 1) for ``E f(n)`` of the smooth law
_GH_NODES, _GH_WEIGHTS = np.polynomial.hermite_e.hermegauss(32)
_GH_WEIGHTS = _GH_WEIGHTS / math.sqrt(2 * math.pi)

Vec = float | Sequence[float] | np.ndarray


@dataclass(frozen=True)
class Adaptation:
    """The robust modifications of RABC's adaptation laws (all off by default).

    Parameters
    ----------
    deadband : float or array (n)
        Fixed part of the dead-band threshold ``d_i`` on ``z_i``, ``>= 0``.
    noise : float or array (n)
        Declared measurement noise ``σ_j`` (standard deviation) on each state; adds
        ``κ σ_{z_i}`` to ``d_i`` (``κ`` = :data:`NOISE_FACTOR`). What ``deadband = "auto"``
        of a scenario sets from ``[simulation] noise``.
    leakage : float
        ``ℓ >= 0`` of the σ-modification of ``κ̇`` and ``η̇`` (per second).
    noise_factor : float
        ``κ > 0`` of the threshold ``κ σ_{z_i}``.
    Theta_law : {"compensate", "deadband"}
        What the declared noise does to the ``Θ̂`` laws: ``"compensate"`` subtracts the mean
        rate noise alone drives (the law keeps responding to errors below the threshold);
        ``"deadband"`` stops them below the threshold like the other laws.

    Examples
    --------
    >>> from rabc.study import example2
    >>> spec = example2.rabc(adaptation=Adaptation(noise=1e-4))
    >>> law = spec.synthesize(example2.system())
    >>> "adapt_gain" in law.signals
    True
    """

    deadband: Vec = 0.0
    noise: Vec = 0.0
    leakage: float = 0.0
    noise_factor: float = NOISE_FACTOR
    Theta_law: str = "compensate"

    def __post_init__(self) -> None:
        V.positive("noise_factor", self.noise_factor)
        if self.Theta_law not in THETA_LAWS:
            raise ParameterError("Theta_law", f"Theta_law must be one of "
                                 f"{', '.join(THETA_LAWS)}, got {self.Theta_law!r}")

    def add_params(self, params, n: int, xi0: np.ndarray, rate_sizes: Sequence[int]) -> None:
        """Declare ``deadband``, ``noise``, ``leakage`` (per adaptation state; 0 on ``ϑ``) and
        ``adapt_nominal`` (the initial estimates) in a :class:`~rabc.model.params.ParamLayout`.
        """
        params.add("deadband", V.nonnegative_vector("deadband", self.deadband, n), "nonnegative")
        params.add("noise", V.nonnegative_vector("noise", self.noise, n), "nonnegative")
        params.add("noise_factor", [float(self.noise_factor)], "positive")
        ell = V.nonnegative("leakage", self.leakage)
        p = rate_sizes[0]
        params.add("leakage", [0.0] * p + [ell] * (xi0.size - p), "nonnegative")
        params.add("adapt_nominal", xi0)


def smoothstep(r: Expr, N: int) -> Expr:
    """``S_N(r)`` on ``[0, 1]``: ``r^{N+1} Σ_k C(N+k, k) C(2N+1, N-k) (-r)^k``."""
    return r ** (N + 1) * sum(math.comb(N + k, k) * math.comb(2 * N + 1, N - k) * (-r) ** k
                              for k in range(N + 1))


def deadband_factor(z: Expr, d: Expr, N: int) -> Expr:
    """The dead-band factor ``s(z; d)`` (0 for ``|z| <= d``, 1 for ``|z| >= 2d`` or ``d = 0``)."""
    if not isinstance(z, (ca.SX, ca.MX)) and not isinstance(d, (ca.SX, ca.MX)):
        z, d = ca.DM(z), ca.DM(d)
    dd = ca.if_else(d > 0, d, 1)  # no 0/0 in the branch that is not taken
    r = ca.fmin(ca.fmax((z**2 - dd**2) / (3 * dd**2), 0), 1)
    return ca.if_else(d > 0, smoothstep(r, N), 1)


def noise_std(pr: Mapping[str, ca.MX], i: int, dalpha_dx: Sequence[Expr]) -> ca.MX:
    """``σ_{z_i} = sqrt(σ_i² + Σ_{j<i} (∂α_{i-1}/∂x_j)² σ_j²)`` of step ``i`` (0-based)."""
    sig = pr["noise"]
    var = sig[i] ** 2 + sum((dalpha_dx[j] ** 2 * sig[j] ** 2 for j in range(i)), ca.MX(0))
    return ca.if_else(var > 0, ca.sqrt(ca.if_else(var > 0, var, 1)), 0)  # no ∞ · 0 in AD


def threshold(pr: Mapping[str, ca.MX], i: int, dalpha_dx: Sequence[Expr]) -> ca.MX:
    """``d_i = deadband_i + κ σ_{z_i}`` of step ``i`` (0-based)."""
    return pr["deadband"][i] + pr["noise_factor"][0] * noise_std(pr, i, dalpha_dx)


def noise_mean(sigma: Expr, delta: Expr | None = None) -> Expr:
    """``E f(n)``, ``n ~ N(0, σ²)``, of the ``Θ̂`` law's ``f(z) = |z|`` (``delta=None``:
    ``σ sqrt(2/π)``) or ``f(z) = z tanh(z/δ)`` (32-point Gauss–Hermite rule)."""
    if delta is None:
        return math.sqrt(2 / math.pi) * sigma
    return sum((float(w) * sigma * float(x) * ca.tanh(sigma * float(x) / delta)
                for x, w in zip(_GH_NODES, _GH_WEIGHTS, strict=True)), ca.MX(0))


def modified(xi_dot0: Expr, s: Expr, pr: Mapping[str, ca.MX], m: int, estimate: Expr,
             bias: Expr = 0.0) -> Expr:
    """``s ξ̇₀ - b - ℓ_m (estimate - nominal_m)``: the law of adaptation state ``m`` with the
    dead-band factor ``s``, the bias compensation ``b`` and the leakage."""
    return s * xi_dot0 - bias - pr["leakage"][m] * (estimate - pr["adapt_nominal"][m])
