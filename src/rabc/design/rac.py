"""RAC: the robust adaptive controller of the paper's reference [26] (60)–(62), (67)–(68).

RAC treats the dead-zone as a linear term plus a bounded disturbance: it has no dead-zone
inverse and no model compensation. One adaptive gain ``β̂`` scales a robust term built on the
bounding function ``f``::

    v  = −α s − β̂² s f² / (β̂ f s tanh(s/σ(t)) + σ(t))          (60), (67)
    β̂̇ = |s| f                                                  (61), (67)

    n = 1:  s = z1,                 f = ‖φ_1(x,t)‖² + h_z z1² + h          (62)
    n = 2:  s = λ z1 + z2,          f = ‖φ_2(x,t)‖² + h_z z1² + z2² + h    (68)

with ``z1 = x1 − y_d``, ``z2 = x2 − ẏ_d`` and ``σ(t) = a3/(a1 t² + a2)``. In Example 1
``φ_1 = (1 − e^{−x})/(1 + e^{−x})``, so ``f = φ² + h1 z1² + h`` as in (62); in Example 2
``φ_2 = −x2``, so ``f = x2² + h2 z1² + z2² + h`` as in (68). The paper writes the ``z1²``
coefficient as ``h1`` in (62) and ``h2`` in (68); here it is ``h_z`` for both.

Choices where the paper's text is unreadable (see ``docs/theory.md``):

- **[resolved]** The fraction bars and the place of ``α`` are lost in the source; the form above
  is the one that fits the cited stability argument, and factors of ½ that the original may
  have are left out (``docs/theory.md``).
- The ``z1²`` term and the ``z2²`` term of ``f`` are read from (62) and (68); the regressor
  enters ``f`` as ``‖φ_n‖²`` (the squared plant nonlinearity of the last step), which is
  ``φ(x)²`` in Example 1 and ``x2²`` in Example 2.
- ``β̂̇`` has no adaptation rate in the paper; none is added.
- The paper gives RAC for ``n = 1`` and ``n = 2`` only; other orders are rejected.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from ..model.delta import Delta
from ..model.params import ParamLayout
from ..model.system import StrictFeedbackSystem
from .law import Block, ControllerLaw, Layout

__all__ = ["RAC"]

_NO_CERTIFICATE = (
    "RAC is the baseline of reference [26]; Theorem 1's Lyapunov function (54) is built for "
    "RABC's errors, estimates and dead-zone inverse, none of which RAC has, so no "
    "certificate applies."
)


@dataclass(frozen=True)
class RAC:
    """Specification of the RAC baseline (60)–(62) for ``n = 1`` and (67)–(68) for ``n = 2``.

    Parameters
    ----------
    alpha : float
        Linear feedback gain ``α > 0``.
    h : float
        Constant term ``h > 0`` of the bounding function ``f``.
    h_z : float
        Weight ``h_z >= 0`` of ``z1²`` in ``f`` (``h1`` in (62), ``h2`` in (68)).
    sigma : Delta
        ``σ(t) = a3/(a1 t² + a2)`` of the robust term.
    lam : float
        Weight ``λ > 0`` of ``z1`` in ``s = λ z1 + z2`` (``n = 2`` only; the paper's ½).
    beta_hat0 : float
        Initial estimate ``β̂(0) >= 0``.

    Examples
    --------
    >>> from rabc.study import example1
    >>> law = RAC(alpha=6.0, h=2.0, h_z=2.0).synthesize(example1.system())
    >>> law.state_names, law.params.names
    (['beta_hat'], ['alpha', 'h', 'h_z', 'sigma_a3', 'sigma_a1', 'sigma_a2'])
    >>> round(law.evaluate(0.0, [0.1], [0.0])["v"], 6)  # β̂ = 0: v = -α z1
    -0.6
    """

    alpha: float
    h: float = 2.0
    h_z: float = 2.0
    sigma: Delta = field(default_factory=Delta)
    lam: float = 0.5
    beta_hat0: float = 0.0

    name = "rac"

    def with_(self, **changes) -> RAC:
        """A copy with some fields changed."""
        return replace(self, **changes)

    def synthesize(self, system: StrictFeedbackSystem) -> ControllerLaw:
        """Build the RAC law for ``system`` (order 1 or 2; only ``φ_n`` is used)."""
        if not isinstance(system, StrictFeedbackSystem):
            raise InputTypeError(
                "synthesize() takes the StrictFeedbackSystem (known structure), not a Plant"
            )
        n = system.n
        if n not in (1, 2):
            raise ParameterError("n", f"RAC is given by the paper for order n = 1 or 2 only, "
                                      f"got n = {n}")
        if not isinstance(self.sigma, Delta):
            raise InputTypeError("sigma must be a Delta, e.g. Delta(5000.0, 1.0, 1.0)")
        params = ParamLayout()
        params.add("alpha", V.positive("alpha", self.alpha), "positive")
        params.add("h", V.positive("h", self.h), "positive")
        params.add("h_z", V.nonnegative("h_z", self.h_z), "nonnegative")
        if n == 2:
            params.add("lam", V.positive("lam", self.lam), "positive")
        params.add("sigma_a3", self.sigma.a3, "positive")
        params.add("sigma_a1", self.sigma.a1, "positive")
        params.add("sigma_a2", self.sigma.a2, "positive")
        beta0 = V.nonnegative("beta_hat0", self.beta_hat0)

        t = ca.SX.sym("t")
        x = ca.SX.sym("x", n)
        xi = ca.SX.sym("xi", 1)
        r = ca.SX.sym("r", n + 1)
        P = ca.SX.sym("p", params.size)
        pr = {k: v[0] for k, v in params.split(P).items()}
        xs = [x[i] for i in range(n)]
        beta_hat = xi[0]
        sigma = Delta.symbolic(t, pr["sigma_a3"], pr["sigma_a1"], pr["sigma_a2"])
        phi_n = system.regressors(xs, t)[n - 1]
        phi_sq = sum((ca.SX(e) ** 2 for e in phi_n), ca.SX(0))
        z1 = xs[0] - r[0]
        if n == 1:
            z = [z1]
            s = z1  # (60)
            f = phi_sq + pr["h_z"] * z1**2 + pr["h"]  # (62)
        else:
            z2 = xs[1] - r[1]  # (68)
            z = [z1, z2]
            s = pr["lam"] * z1 + z2  # (67)
            f = phi_sq + pr["h_z"] * z1**2 + z2**2 + pr["h"]  # (68)
        robust = beta_hat**2 * s * f**2 / (beta_hat * f * s * ca.tanh(s / sigma) + sigma)
        v = -pr["alpha"] * s - robust  # (60), (67)
        beta_dot = ca.fabs(s) * f  # (61), (67)

        signals = Layout([Block.numbered("z", n), Block.scalar("s"), Block.scalar("f"),
                          Block.scalar("beta_hat"), Block.scalar("sigma")])
        sig = ca.vertcat(*z, s, f, beta_hat, sigma)
        fn = ca.Function("rac", [t, x, xi, r, P], [v, beta_dot, sig],
                         ["t", "x", "xi", "r", "p"], ["v", "xi_dot", "signals"])
        return ControllerLaw(
            name=self.name,
            system=system,
            function=fn,
            states=Layout([Block.scalar("beta_hat", estimate="beta_hat")]),
            signals=signals,
            xi0=np.array([beta0]),
            params=params,
            certificate_reason=_NO_CERTIFICATE,
            spec=self,
        )
