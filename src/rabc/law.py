"""A synthesised controller: one CasADi Function and the names of its parts."""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .params import ParamLayout
from .system import StrictFeedbackSystem

__all__ = ["ControllerLaw"]


@dataclass
class ControllerLaw:
    """The symbolic controller that every simulation, stepping object and C export shares.

    ``function(t, x, xi, r, p) -> (v, xi_dot, signals)`` where ``x`` is the measured state
    (``n``), ``xi`` the controller state, ``r = [y_d, y_d', …, y_d^(n)]`` and ``p`` the flat
    parameter vector of :attr:`params`.

    Attributes
    ----------
    name : str
        ``"rabc"``, ``"abc"``, ``"rabc1"``, ``"rac"``, ``"avsc"``, …
    system : StrictFeedbackSystem
        The known structure it was synthesised for.
    function : casadi.Function
    state_names : list of str
        Names of the entries of ``xi``.
    xi0 : ndarray
        Default initial controller state (the initial estimates).
    params : ParamLayout
        Names, sizes and defaults of ``p``.
    signal_names : list of str
        Names of the rows of ``signals``.
    certificate : bool
        Whether Theorem 1's Lyapunov certificate applies to this controller.
    info : dict
        Design facts worth reporting (e.g. the gain condition (53)).
    """

    name: str
    system: StrictFeedbackSystem
    function: ca.Function
    state_names: list[str]
    xi0: np.ndarray
    params: ParamLayout
    signal_names: list[str]
    certificate: bool = False
    info: dict = field(default_factory=dict)
    spec: object = None

    @property
    def n_states(self) -> int:
        return len(self.state_names)

    def evaluate(self, t: float, x, xi=None, r=None, params: dict | None = None) -> dict:
        """Evaluate the controller once, numerically: a name → value dict of every signal."""
        n = self.system.n
        xi = self.xi0 if xi is None else np.asarray(xi, dtype=float)
        r = np.zeros(n + 1) if r is None else np.asarray(r, dtype=float)
        v, xid, sig = self.function(t, np.asarray(x, dtype=float), xi, r, self.params.pack(params))
        out = {"v": float(v)}
        out.update(zip(self.signal_names, np.asarray(sig).ravel().tolist()))
        out["xi_dot"] = np.asarray(xid).ravel()
        return out

    def runtime(self, Ts: float, method: str = "euler", **kwargs):
        """A stepping controller for a fixed sample period ``Ts``.

        ``v = ctrl.step(t, x)`` returns the command and advances the adaptation states over
        one sample; see :class:`rabc.runtime.ControllerRuntime` for ``reference``,
        ``params``, ``xi0`` and ``guard``.

        Examples
        --------
        >>> from rabc.paper import example1
        >>> law = example1.rabc().synthesize(example1.system())
        >>> ctrl = law.runtime(Ts=1e-3, reference=example1.reference())
        >>> round(ctrl.step(0.0, [0.0]), 6)
        0.0
        """
        from .runtime import ControllerRuntime

        return ControllerRuntime(self, Ts, method, **kwargs)
