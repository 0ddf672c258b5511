"""AVSC: the adaptive variable-structure controller of the paper's reference [7] (63)–(65).

AVSC compensates the dead-zone with the same smooth inverse as RABC and estimates the plant
parameter, the dead-zone and a disturbance bound; its error is only driven into the band
``|z| <= ρ1``::

    u_d = ū / b                                                             (63)
    ū   = −(l1 + 1)(|z| − ρ1) sg(z) − θ̂ᵀφ_1(x, t) − D̂ sg(z) + ẏ_d
    v   = DI(u_d)                  (the smooth inverse (9) with θ̂_d = A η̂ + a)

    θ̂̇ = Γ_a φ_1 (|z| − ρ1) f1 sg(z)                                          (64)
    η̂̇ = Γ_b Aᵀω̂(v) (|z| − ρ1) f1 sg(z)
    D̂̇ = Γ_d (|z| − ρ1) f1

    f1 = 1 if |z| >= ρ1 else 0
    sg(z) = z/|z| if |z| >= ρ1 else z³ / ((ρ1² − z²)² + |z|³)               (65)

with ``z = x − y_d``. For a plant in physical form, ``ẋ = f_1 + g_1 u + θᵀφ_1 + d``, the
known dynamics are cancelled and the input gain divided out: ``u_d = (ū − f_1)/(b g_1)``
(``g_1 > 0``). In Example 1 the dead-zone has known slopes ``m = 1`` and the symmetric
breakpoint ``η = b_r``; then ``Aᵀω̂ = m (Φ_l(v) − Φ_r(v))``, the regressor of (64).

Choices where the paper's text is unreadable or silent (see ``docs/theory.md``):

- **[resolved]** The garbled (63)–(65) read as above; ``â(0) = 0.5``, ``θ̂_d(0) = 0``,
  ``D̂(0) = 0.5`` (``docs/theory.md``). The source's ``D̂`` law also shows a factor ``sg(z)``;
  it is read without it: ``D̂`` estimates a bound, and the term it cancels in the Lyapunov
  derivative, ``D̂ sg(z) · (|z| − ρ1) f1 sg(z)``, has ``sg(z)² = 1`` wherever ``f1 = 1``.
- The width ``ε`` of the smooth inverse is not given for AVSC; RABC's ``ε = 0.01`` of the same
  example is used ("the same smooth inverse as RABC's").
- ``(|z| − ρ1) f1`` is evaluated as ``max(|z| − ρ1, 0)``, the same function written without
  a jump.
- The estimates are not projected (the paper's AVSC has no projection).
- The paper gives AVSC for Example 1 (``n = 1``) only; other orders are rejected.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from ..model.deadzone import smooth_inverse
from ..model.params import ParamLayout
from ..model.system import StrictFeedbackSystem, values_on
from ..model.values import Expr
from .law import Block, ControllerLaw, Layout

__all__ = ["AVSC", "sg"]

_NO_CERTIFICATE = (
    "AVSC is the baseline of reference [7]; it guarantees only a bounded error (the band "
    "|z| <= rho1), and Theorem 1's Lyapunov function (54) does not describe it, so no "
    "certificate applies."
)


def sg(z: Expr, rho1: Expr) -> Expr:
    """The smoothed sign ``sg(z)`` of (65).

    ``z/|z|`` where ``|z| >= ρ1`` and ``z³/((ρ1² − z²)² + |z|³)`` inside the band. It is C¹
    at ``|z| = ρ1`` (value ±1, slope 0). Works on CasADi symbols and NumPy arrays.

    Examples
    --------
    >>> import numpy as np
    >>> sg(np.array([-1.0, 0.0, 5e-4, 2.0]), 5e-4).tolist()
    [-1.0, 0.0, 1.0, 1.0]
    """
    if isinstance(z, (ca.SX, ca.MX, ca.DM)) or isinstance(rho1, (ca.SX, ca.MX)):
        a = ca.fabs(z)
        inner = z**3 / ((rho1**2 - z**2) ** 2 + a**3)
        return ca.if_else(a >= rho1, ca.sign(z), inner)
    z = np.asarray(z, dtype=float)
    a = np.abs(z)
    with np.errstate(invalid="ignore", divide="ignore"):
        inner = np.where(a > 0, z**3 / ((rho1**2 - z**2) ** 2 + a**3), 0.0)
    return np.where(a >= rho1, np.sign(z), inner)


@dataclass(frozen=True)
class AVSC:
    """Specification of the AVSC baseline (63)–(65) for first-order systems.

    Parameters
    ----------
    l1 : float
        Feedback gain ``l1 > 0``.
    Gamma_a : float or array (p)
        Adaptation rate ``Γ_a > 0`` of ``θ̂`` (``â`` in Example 1).
    Gamma_b : float or array (q)
        Adaptation rate ``Γ_b > 0`` of the dead-zone estimate ``η̂`` (``θ̂_d`` in the paper).
    Gamma_d : float
        Adaptation rate ``Γ_d > 0`` of the disturbance bound ``D̂``.
    rho1 : float
        Width ``ρ1 > 0`` of the error band.
    b : float
        The known input gain ``b > 0`` of (59).
    eps : float
        Width ``ε > 0`` of the smooth dead-zone inverse.
    theta_hat0, eta_hat0 : float or array
        Initial estimates ``θ̂(0)`` (length p) and ``η̂(0)`` (length q).
    D_hat0 : float
        Initial estimate ``D̂(0)``.

    Examples
    --------
    >>> from rabc.study import example1
    >>> law = AVSC().synthesize(example1.system())
    >>> law.state_names
    ['theta_hat[0]', 'eta_hat[0]', 'D_hat']
    """

    l1: float = 100.0
    Gamma_a: float | Sequence[float] = 200.0
    Gamma_b: float | Sequence[float] = 40.0
    Gamma_d: float = 30.0
    rho1: float = 5e-4
    b: float = 1.0
    eps: float = 0.01
    theta_hat0: float | Sequence[float] = 0.5
    eta_hat0: float | Sequence[float] = 0.0
    D_hat0: float = 0.5

    name = "avsc"

    def with_(self, **changes) -> AVSC:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def synthesize(self, system: StrictFeedbackSystem) -> ControllerLaw:
        """Build the AVSC law for a first-order ``system``."""
        if not isinstance(system, StrictFeedbackSystem):
            raise InputTypeError(
                "synthesize() takes the StrictFeedbackSystem (known structure), not a Plant"
            )
        if system.n != 1:
            raise ParameterError("n", f"AVSC is given by the paper for order n = 1 only, got "
                                      f"n = {system.n}")
        if system.g is not None and np.any(_coupling_sign(system) < 0):
            raise ParameterError("g", "AVSC's adaptation laws assume a positive input gain "
                                      "(b g_1 > 0); this system's g_1 is negative")
        p, dzm = system.p, system.deadzone
        q = dzm.q
        params = ParamLayout()
        params.add("l1", V.positive("l1", self.l1), "positive")
        params.add("Gamma_a", V.positive_vector("Gamma_a", self.Gamma_a, p), "positive")
        params.add("Gamma_b", V.positive_vector("Gamma_b", self.Gamma_b, q), "positive")
        params.add("Gamma_d", V.positive("Gamma_d", self.Gamma_d), "positive")
        params.add("rho1", V.positive("rho1", self.rho1), "positive")
        params.add("b", V.positive("b", self.b), "positive")
        params.add("eps", V.positive("eps", self.eps), "positive")
        xi0 = np.concatenate([V.vector("theta_hat0", self.theta_hat0, p),
                              V.vector("eta_hat0", self.eta_hat0, q),
                              [V.real("D_hat0", self.D_hat0)]])

        t = ca.SX.sym("t")
        x = ca.SX.sym("x", 1)
        xi = ca.SX.sym("xi", p + q + 1)
        r = ca.SX.sym("r", 2)
        P = ca.SX.sym("p", params.size)
        pr = params.split(P)
        l1, rho1, b, eps = pr["l1"][0], pr["rho1"][0], pr["b"][0], pr["eps"][0]
        theta_hat = [xi[j] for j in range(p)]
        eta_hat = [xi[p + j] for j in range(q)]
        D_hat = xi[p + q]
        phi = [ca.SX(e) for e in system.regressors([x[0]], t)[0]]

        z = x[0] - r[0]
        g = sg(z, rho1)  # (65)
        dz_f1 = ca.fmax(ca.fabs(z) - rho1, 0)  # (|z| − ρ1) f1
        u_bar = (-(l1 + 1) * (ca.fabs(z) - rho1) * g
                 - sum((th * ph for th, ph in zip(theta_hat, phi, strict=True)), ca.SX(0))
                 - D_hat * g + r[1])  # (63)
        known = system.known([x[0]], t)
        if known is not None:  # the known dynamics f_1, cancelled
            u_bar -= known[0]
        u_d = u_bar / b  # (63)
        if system.g is not None:  # the input gain g_1 of the physical form
            u_d /= system.couplings([x[0]], t)[0]
        thd_hat = dzm.theta_d(eta_hat)
        v = smooth_inverse(u_d, thd_hat, eps)  # (9)
        reg = dzm.regressor(v, eps)
        theta_dot = [pr["Gamma_a"][j] * phi[j] * dz_f1 * g for j in range(p)]  # (64)
        eta_dot = [pr["Gamma_b"][j] * reg[j] * dz_f1 * g for j in range(q)]  # (64)
        D_dot = pr["Gamma_d"][0] * dz_f1  # (64)

        signals = Layout([Block.numbered("z", 1), Block.scalar("u_d"), Block.scalar("sg"),
                          Block.scalar("D_hat"), Block.indexed("theta_hat", p),
                          Block.indexed("eta_hat", q), Block.indexed("theta_d_hat", 4),
                          Block.indexed("omega_reg", q)])
        sig = ca.vertcat(z, u_d, g, D_hat, *theta_hat, *eta_hat,
                         *[ca.SX(e) for e in thd_hat], *[ca.SX(e) for e in reg])
        fn = ca.Function("avsc", [t, x, xi, r, P],
                         [v, ca.vertcat(*theta_dot, *eta_dot, D_dot), sig],
                         ["t", "x", "xi", "r", "p"], ["v", "xi_dot", "signals"])
        return ControllerLaw(
            name=self.name,
            system=system,
            function=fn,
            states=Layout([Block.indexed("theta_hat", p, estimate="theta_hat", rate="Gamma_a"),
                           Block.indexed("eta_hat", q, estimate="eta_hat", rate="Gamma_b"),
                           Block.scalar("D_hat", estimate="D_hat", rate="Gamma_d")]),
            signals=signals,
            xi0=xi0,
            params=params,
            certificate_reason=_NO_CERTIFICATE,
            spec=self,
        )


def _coupling_sign(system: StrictFeedbackSystem) -> np.ndarray:
    """The sign of ``g_1`` at the origin of the operating region (it keeps one sign there)."""
    return np.sign(values_on(system.sample_points()[:1], system.couplings, 1)[0])
