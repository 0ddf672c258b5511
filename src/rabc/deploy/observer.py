"""The estimator as the deployed controller runs it: measured outputs in, state estimate out.

With an estimator the controller a board runs reads the measured outputs ``y`` rather than the
state. Each sample it first advances its estimator, then runs the law on the estimate::

    (s_next, x_hat) = estimate(t, s, y, u, xi, p, Ts)     the estimator's sample
    (v, xi_next)    = step(t, x_hat, xi, p, Ts)           the law's step, as without one

``s`` is the estimator's whole state (the estimate and its covariance, packed as the
estimator lays them out), ``u`` the command sent at the previous sample and ``xi`` the law's
state at this sample (its estimates ``θ̂``, which the estimator's model uses). The stepping
controller (:class:`~rabc.ControllerRuntime`), the C export and the FMU evaluate this one
Function, :attr:`DeployedEstimator.function`, so that they agree to the bit.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..errors import InputError, InputTypeError

__all__ = ["ESTIMATE_INPUTS", "ESTIMATE_OUTPUTS", "DeployedEstimator"]

#: The inputs of :attr:`DeployedEstimator.function`, in order.
ESTIMATE_INPUTS = ("t", "s", "y", "u", "xi", "p", "Ts")
#: Its outputs, in order.
ESTIMATE_OUTPUTS = ("s_next", "x_hat")


@dataclass(frozen=True)
class DeployedEstimator:
    """An estimator in the form the deployed controller calls it (see the module docstring).

    Attributes
    ----------
    function : casadi.Function
        ``(t, s, y, u, xi, p, Ts) -> (s_next, x_hat)``, SX.
    s0 : tuple of float
        The estimator's state at the start (the initial estimate and covariance).
    output_names : tuple of str
        What each entry of ``y`` measures, in the plant's own names.
    state_names : tuple of str
        A name per entry of ``s`` (``x_hat[0]``, ``P[0,0]``, …), for headers and READMEs.
    kind : str
        The estimator's type in words (``"ekf"``, ``"high-gain"``).
    """

    function: ca.Function
    s0: tuple[float, ...]
    output_names: tuple[str, ...]
    state_names: tuple[str, ...]
    kind: str = "estimator"

    def __post_init__(self) -> None:
        fn = self.function
        if not isinstance(fn, ca.Function):
            raise InputTypeError("an estimator's function must be a casadi.Function")
        if (tuple(fn.name_in()) != ESTIMATE_INPUTS
                or tuple(fn.name_out()) != ESTIMATE_OUTPUTS):
            raise InputError(f"an estimator's function must map {ESTIMATE_INPUTS} to "
                             f"{ESTIMATE_OUTPUTS}, got {tuple(fn.name_in())} -> "
                             f"{tuple(fn.name_out())}")
        object.__setattr__(self, "s0", tuple(float(v) for v in self.s0))
        object.__setattr__(self, "output_names", tuple(self.output_names))
        object.__setattr__(self, "state_names", tuple(self.state_names))
        ns, ny = fn.numel_in(1), fn.numel_in(2)
        if fn.numel_out(0) != ns or len(self.s0) != ns or len(self.state_names) != ns:
            raise InputError(f"an estimator's state has {ns} entries: s_next, s0 and the "
                             "state names must have as many")
        if len(self.output_names) != ny:
            raise InputError(f"an estimator measures {ny} output(s): give as many names")
        if not np.isfinite(self.s0).all():
            raise InputError("an estimator's initial state must be finite")

    @property
    def ns(self) -> int:
        """Entries of the estimator's state ``s``."""
        return self.function.numel_in(1)

    @property
    def ny(self) -> int:
        """Measured outputs: entries of ``y``."""
        return self.function.numel_in(2)

    def check_for(self, law) -> None:
        """The sizes of ``x_hat``, ``xi`` and ``p`` are those of ``law``'s step."""
        fn = self.function
        want = {"x_hat": (fn.numel_out(1), law.system.n), "xi": (fn.numel_in(4), law.n_states),
                "p": (fn.numel_in(5), law.params.size)}
        for nm, (got, n) in want.items():
            if got != n:
                raise InputError(f"the estimator's {nm} has {got} entries, the law's {n}: "
                                 "the estimator was built for another controller")
