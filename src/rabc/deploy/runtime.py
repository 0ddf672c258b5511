"""A stepping controller: the synthesised law run at a fixed sample rate.

On a rig the controller is called once per sample with the measured state. It returns the
command ``v`` and advances its own state (the raw adaptation states ``ϑ``, ``κ``, ``η``) over
one period ``Ts``, with the measurement held over that period. The step is the one-sample
Function of :mod:`rabc.design.discrete`, the same one the sampled-data simulation evaluates
and :mod:`rabc.deploy.codegen` writes as C; it is called through a CasADi buffer, so that
:meth:`ControllerRuntime.step` costs a few microseconds from Python.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from .. import _validate as V
from ..design.discrete import Discretisation, guard_bounds, step_function
from ..design.law import ControllerLaw
from ..errors import InputTypeError, ParameterError
from ..model.reference import Reference
from ..model.values import ParamValues
from .observer import DeployedEstimator

__all__ = ["ControllerRuntime", "check_discretisation", "check_law_and_reference"]


def check_law_and_reference(law, reference) -> None:
    """The checks every wrapper of a :class:`ControllerLaw` makes of its arguments."""
    if not isinstance(law, ControllerLaw):
        raise InputTypeError("law must be a ControllerLaw (from a controller's synthesize())")
    if reference is not None and not isinstance(reference, Reference):
        raise InputTypeError("reference must be a Reference or None")


def check_discretisation(discretisation: Discretisation | None) -> Discretisation:
    """``discretisation``, or the default one when ``None``."""
    if discretisation is None:
        return Discretisation()
    if not isinstance(discretisation, Discretisation):
        raise InputTypeError(f"discretisation must be a Discretisation (Ts, method, guard), "
                             f"got {type(discretisation).__name__}")
    return discretisation


class ControllerRuntime:
    """A controller that runs sample by sample: ``v = ctrl.step(t, x)``.

    Build it from a law, or with :meth:`from_loop` from a closed loop (with its reference).

    Parameters
    ----------
    law : ControllerLaw
        The synthesised controller (the same object simulations use).
    discretisation : Discretisation, optional
        The sample period ``Ts``, the step's method (``x`` held over the sample) and whether
        the raw estimates are clipped to their projection sets ``[min − width, max + width]``
        (default: ``Discretisation()``).
    reference : Reference, optional
        Where ``y_d`` and its derivatives come from. Without one, every :meth:`step` needs
        ``yd_derivs``.
    params : mapping, optional
        Overrides of the controller's parameters by name (gains, rates, boxes, …).
    xi0 : array_like, optional
        Initial controller state (default: the law's initial estimates).
    estimator : DeployedEstimator, optional
        Run inside: :meth:`step` then takes the measured outputs ``y`` in place of the state,
        advances the estimator with them and with the command of the last sample, and runs
        the law on the estimate (see :mod:`rabc.deploy.observer`).

    Attributes
    ----------
    discretisation : Discretisation
        The one in use (``discretisation.Ts`` is the period each :meth:`step` advances).
    function : casadi.Function
        The step with the reference inside (or with ``r`` as an input when there is no
        reference): inputs ``t, x, xi, [r,] p, Ts``, outputs ``v, xi_next, signals``.
    p : ndarray
        The flat parameter vector in use.
    lower, upper : ndarray
        The guard bounds of each controller state (``±inf`` where none).
    t0 : float
        The time origin (0 unless :meth:`reset` set another): :meth:`step` evaluates the
        reference and ``δ(t)`` at ``t − t0``, the time since the controller started.

    Examples
    --------
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> from rabc import Discretisation
    >>> ctrl = ControllerRuntime(law, Discretisation(Ts=1e-3, method="rk4"),
    ...                          reference=example2.reference())
    >>> v = ctrl.step(0.0, [0.0, 0.0])
    >>> saved = ctrl.state
    >>> v2 = ctrl.step(1e-3, [1e-4, 0.1])
    >>> ctrl.state = saved                  # restore, then repeat: the same command
    >>> ctrl.step(1e-3, [1e-4, 0.1]) == v2
    True
    >>> ctrl.reset(); bool((ctrl.state == law.xi0).all())
    True
    >>> ctrl.reset(t0=100.0)                # restart at t = 100 s of the caller's clock ...
    >>> ctrl.step(100.0, [0.0, 0.0]) == v   # ... as at t = 0
    True
    """

    def __init__(self, law: ControllerLaw, discretisation: Discretisation | None = None, *,
                 reference: Reference | None = None, params: ParamValues | None = None,
                 xi0=None, estimator: DeployedEstimator | None = None) -> None:
        check_law_and_reference(law, reference)
        if estimator is not None and not isinstance(estimator, DeployedEstimator):
            raise InputTypeError("estimator must be a DeployedEstimator or None")
        self.estimator = estimator
        self.law = law
        self.discretisation = d = check_discretisation(discretisation)
        if estimator is not None:
            estimator.check_for(law, d.Ts)
        self.reference = reference
        self.t0 = 0.0
        self.p = law.params.pack(params)
        self.xi0 = (law.xi0.copy() if xi0 is None
                    else V.vector("xi0", xi0, law.n_states)).astype(float)
        n, nxi = law.system.n, law.n_states
        self._n = n
        # buffers shared by the compiled step(s): written in place, never reallocated
        self._t = np.zeros(1)
        self._x = np.zeros(n)
        self._xi = self.xi0.copy()
        self._r = np.zeros(n + 1)
        self._Ts = np.array([d.Ts])
        self._v = np.zeros(1)
        self._xi_next = np.zeros(nxi)
        self._sig = np.zeros(len(law.signal_names))
        self._eval: dict[bool, object] = {}
        self._keep: list = []
        self.function = step_function(law, d.method, reference, guard=d.guard)
        self._fn_r = self.function if reference is None else None
        lo = np.full(nxi, -np.inf)
        hi = np.full(nxi, np.inf)
        if d.guard:
            pr = law.params.unpack(self.p)
            for i, lo_nm, hi_nm, w_nm, j in guard_bounds(law):
                lo[i] = pr[lo_nm][j] - pr[w_nm][j]
                hi[i] = pr[hi_nm][j] + pr[w_nm][j]
        self.lower, self.upper = lo, hi
        if estimator is not None:  # (t, s, y, u, xi, p, Ts) -> (s_next, x_hat), on buffers
            self._s = np.array(estimator.s0, dtype=float)
            self._y, self._u = np.zeros(estimator.ny), np.zeros(1)
            self._s_next, self._x_hat = np.zeros(estimator.ns), np.zeros(n)
            buf, self._est = estimator.function.buffer()
            for k, a in enumerate((self._t, self._s, self._y, self._u, self._xi, self.p,
                                   self._Ts)):
                buf.set_arg(k, memoryview(a))
            for k, a in enumerate((self._s_next, self._x_hat)):
                buf.set_res(k, memoryview(a))
            self._keep.append(buf)

    @classmethod
    def from_loop(cls, loop, discretisation: Discretisation | None = None,
                  **kwargs) -> ControllerRuntime:
        """The stepping controller of a :class:`~rabc.ClosedLoop`, with its reference."""
        kwargs.setdefault("reference", loop.reference)
        return cls(loop.law, discretisation, **kwargs)

    # -- compiled evaluation ----------------------------------------------------------
    def _evaluator(self, with_r: bool):
        if with_r not in self._eval:
            if with_r and self._fn_r is None:
                d = self.discretisation
                self._fn_r = step_function(self.law, d.method, None, guard=d.guard)
            fn = self._fn_r if with_r else self.function
            buf, ev = fn.buffer()
            args = [self._t, self._x, self._xi] + ([self._r] if with_r else []) + [self.p,
                                                                                  self._Ts]
            for k, a in enumerate(args):
                buf.set_arg(k, memoryview(a))
            for k, a in enumerate((self._v, self._xi_next, self._sig)):
                buf.set_res(k, memoryview(a))
            self._keep.append(buf)
            self._eval[with_r] = ev
        return self._eval[with_r]

    def _load(self, t: float, x, yd_derivs) -> object:
        if self.estimator is not None:  # x holds the measured outputs: estimate first
            return self._load_estimate(t, x, yd_derivs)
        return self._load_state(t, x, yd_derivs)

    def _load_state(self, t: float, x, yd_derivs) -> object:
        self._t[0] = t - self.t0  # the time since the start (t when t0 = 0, to the bit)
        if self._n > 1 and len(x) != self._n:
            raise ParameterError("x", f"x must have length n = {self._n}, got {len(x)}")
        try:
            self._x[:] = x
        except (ValueError, TypeError):
            raise InputTypeError(f"x must be {self._n} real number(s), got {x!r}") from None
        if yd_derivs is None:
            if self.reference is None:
                raise ParameterError("yd_derivs", "yd_derivs is required: this controller has "
                                                  "no reference (give [y_d, y_d', …, "
                                                  f"y_d^({self._n})])")
            return self._evaluator(False)
        if len(yd_derivs) != self._n + 1:
            raise ParameterError("yd_derivs", f"yd_derivs must have n + 1 = {self._n + 1} "
                                              f"entries [y_d, …, y_d^({self._n})], got "
                                              f"{len(yd_derivs)}")
        self._r[:] = yd_derivs
        return self._evaluator(True)

    def _load_estimate(self, t: float, y, yd_derivs) -> object:
        m = self._y.size
        if hasattr(y, "__len__") and len(y) != m:
            raise ParameterError("y", f"y must have the estimator's {m} measured output(s) "
                                      f"{list(self.estimator.output_names)}, got {len(y)}")
        try:
            self._y[:] = y
        except (ValueError, TypeError):
            raise InputTypeError(f"y must be {m} real number(s), got {y!r}") from None
        self._t[0] = t - self.t0
        self._est()
        return self._load_state(t, self._x_hat, yd_derivs)  # the law sees the estimate

    def _advance(self) -> None:
        self._xi[:] = self._xi_next
        if self.estimator is not None:
            self._s[:] = self._s_next
            self._u[0] = self._v[0]

    # -- public API -------------------------------------------------------------------
    def step(self, t: float, x: Sequence[float] | np.ndarray,
             yd_derivs: Sequence[float] | np.ndarray | None = None) -> float:
        """The command ``v`` at sample time ``t``; then advance the state over ``Ts``.

        Parameters
        ----------
        t : float
            The sample time; the reference and ``δ(t)`` are evaluated at ``t − t0``, the time
            since the controller started (``t0`` = 0 unless :meth:`reset` set another).
        x : array_like, shape (n,)
            The measured state; with an estimator, the measured outputs ``y``
            (:attr:`DeployedEstimator.output_names`).
        yd_derivs : array_like, shape (n + 1,), optional
            ``[y_d, y_d', …, y_d^(n)]`` at ``t``; held over the sample. Default: from the
            reference.

        Returns
        -------
        float
            The command ``v`` computed from the state before the update.
        """
        ev = self._load(t, x, yd_derivs)
        ev()
        self._advance()
        return float(self._v[0])

    def output(self, t: float, x, yd_derivs=None) -> float:
        """The command ``v`` at ``(t, x)`` without advancing the state."""
        ev = self._load(t, x, yd_derivs)
        ev()
        return float(self._v[0])

    def signals(self) -> Mapping[str, float]:
        """The law's signals (``z1``, ``u_d``, ``theta_hat[0]``, …) of the last evaluation."""
        return dict(zip(self.law.signal_names, self._sig.tolist(), strict=True))

    @property
    def state(self) -> np.ndarray:
        """A copy of the controller state ``ξ`` (names in :attr:`state_names`); assignable."""
        return self._xi.copy()

    @state.setter
    def state(self, value) -> None:
        self._xi[:] = V.vector("state", value, self.law.n_states)

    @property
    def state_names(self) -> list[str]:
        return list(self.law.state_names)

    @property
    def estimator_state(self) -> np.ndarray | None:
        """A copy of the estimator's state ``s`` (``None`` without an estimator); assignable."""
        return None if self.estimator is None else self._s.copy()

    @estimator_state.setter
    def estimator_state(self, value) -> None:
        if self.estimator is None:
            raise ParameterError("estimator_state", "this controller has no estimator")
        self._s[:] = V.vector("estimator_state", value, self._s.size)

    @property
    def estimate(self) -> np.ndarray | None:
        """The state estimate the law saw at the last evaluation (``None`` without an
        estimator)."""
        return None if self.estimator is None else self._x_hat.copy()

    def reset(self, xi0=None, *, t0: float = 0.0) -> None:
        """Restart: the initial state (or ``xi0``), and the time origin ``t0``.

        Later steps at ``t`` evaluate the reference and ``δ(t)`` at ``t − t0``: a controller
        restarted at ``t0`` of the caller's clock runs as one started at 0.
        """
        t0 = V.real("t0", t0)
        self._xi[:] = self.xi0 if xi0 is None else V.vector("xi0", xi0, self.law.n_states)
        self.t0 = t0
        if self.estimator is not None:  # the estimator's initial state, no command yet
            self._s[:] = self.estimator.s0
            self._u[0] = 0.0

    def __repr__(self) -> str:
        src = "reference" if self.reference is not None else "yd_derivs"
        d = self.discretisation
        return (f"ControllerRuntime({self.law.name}, Ts={d.Ts:g}, method={d.method!r}, "
                f"guard={d.guard}, r from {src}"
                + (f", {self.estimator.kind} on {', '.join(self.estimator.output_names)}"
                   if self.estimator is not None else "") + ")")
