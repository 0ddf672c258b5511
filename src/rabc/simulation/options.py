"""Simulation settings: validated, frozen objects with their defaults in one place.

:class:`SimOptions` holds what a continuous-time run needs besides the loop and its numbers:
the output grid, the CVODES tolerances, the step budget, the state bounds that stop a run, and
whether the closed loop is compiled to C. :class:`SampledOptions` does the same for a
sampled-data run. Scenario files, the command line, campaigns and the paper's study all take
their defaults from here.

The CVODES method itself is fixed: BDF with Newton iterations on the exact Jacobian (from
CasADi's algorithmic differentiation), solved by CasADi's sparse QR (:data:`CVODES_SETTINGS`).
That choice was measured against the alternatives on Examples 1, 2 and a third-order plant
(``benchmarks/speed/solver_settings.py``; the table is in ``BENCHMARKS.md``). The same method runs
either in CasADi's CVODES interface or in rabc's native driver of the system's SUNDIALS
(:mod:`rabc.simulation.native`); :attr:`SimOptions.integrator` chooses.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np

from .. import _validate as V
from ..design.discrete import Discretisation
from ..errors import InputTypeError, ParameterError

__all__ = [
    "CVODES_SETTINGS",
    "INTEGRATORS",
    "MIN_STEP_SIZE",
    "PLANT_INTEGRATORS",
    "T_FINAL",
    "SampledOptions",
    "SimOptions",
]

#: The paper's horizon (s): the default ``t_final`` of every run.
T_FINAL = 80.0

#: The CVODES method of every continuous run (see the module docstring).
CVODES_SETTINGS = MappingProxyType({
    "linear_multistep_method": "bdf",
    "nonlinear_solver_iteration": "newton",
    "newton_scheme": "direct",
    "linear_solver": "qr",
})

#: Below this step size CVODES no longer advances t (a stall): a run fails at once.
MIN_STEP_SIZE = 1e-13

#: Where a continuous run's CVODES runs (:attr:`SimOptions.integrator`).
INTEGRATORS = ("auto", "native", "casadi")

#: How the plant is integrated between samples of a sampled-data run.
PLANT_INTEGRATORS = ("cvodes", "rk4")


def _frozen_bound(name: str, value) -> float | Mapping[str, float]:
    if isinstance(value, Mapping):
        return MappingProxyType({str(k): V.positive(f"{name}[{k!r}]", v)
                                 for k, v in value.items()})
    return V.positive(name, value)


class _Options:
    """What both option objects share: ``replace`` and construction from keywords."""

    def replace(self, **changes):
        """A copy with some settings changed (validated again)."""
        try:
            return dataclasses.replace(self, **changes)
        except TypeError as exc:
            raise InputTypeError(f"{type(self).__name__}: {exc}") from None

    @classmethod
    def of(cls, options=None, **changes):
        """``options`` (or the defaults) with ``changes``; unknown names are a ``TypeError``."""
        if options is not None and not isinstance(options, cls):
            raise InputTypeError(f"options must be a {cls.__name__}, got {type(options).__name__}")
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(changes) - known)
        if unknown:
            raise InputTypeError(f"unknown simulation option(s): {', '.join(unknown)}; known: "
                            f"{', '.join(sorted(known))}")
        base = options if options is not None else cls()
        return base.replace(**changes) if changes else base

    def as_dict(self) -> dict:
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            out[f.name] = dict(v) if isinstance(v, Mapping) else v
        return out


@dataclass(frozen=True)
class SimOptions(_Options):
    """Settings of a continuous-time simulation.

    Parameters
    ----------
    dt : float
        Output grid step, > 0 (adjusted down so that it divides ``t_final``). The integrator's
        own steps do not depend on it.
    rtol, atol : float
        CVODES tolerances, > 0.
    max_steps : int
        Budget of integrator steps for the whole run (default 2 000 000), counted while
        integrating: the run stops with ``Status.STEP_BUDGET`` before it would exceed it.
    timeout : float or None
        Wall-clock limit of the run in seconds (> 0; ``None``: none). The run stops with
        ``Status.TIMEOUT`` and keeps what it reached.
    state_bound : float or mapping of str to float
        A run stops when a state exceeds its bound in magnitude. A number bounds every state;
        a mapping bounds the states it names (e.g. ``{"x1": 5.0}``), the others keep ``1e8``.
    compiled : bool or None
        Compile the closed loop to C (``True``), evaluate it with CasADi's interpreter
        (``False``), or compile where a C compiler is found (``None``, the default). Compiled
        and interpreted runs give the same numbers.
    integrator : {"auto", "native", "casadi"}
        Who drives CVODES: rabc's native driver of the system's SUNDIALS, compiled with the
        loop (``"native"``; see :mod:`rabc.simulation.native`), or CasADi's CVODES interface
        (``"casadi"``). ``"auto"`` (the default) is ``"native"`` where SUNDIALS and a C compiler
        are found. Where the native path is not available, a one-line notice says so and
        CasADi's runs instead. The two agree to the integration tolerance; the native path is
        several times faster.

    Examples
    --------
    >>> SimOptions(rtol=1e-9).replace(dt=0.05).dt
    0.05
    >>> SimOptions(dt=-1.0)
    Traceback (most recent call last):
    ...
    rabc.errors.ParameterError: dt must be > 0, got -1
    """

    dt: float = 0.01
    rtol: float = 1e-8
    atol: float = 1e-10
    max_steps: int = 2_000_000
    state_bound: float | Mapping[str, float] = 1e8
    compiled: bool | None = None
    integrator: str = "auto"
    timeout: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        if self.integrator not in INTEGRATORS:
            raise ParameterError("integrator", f"integrator must be one of "
                                               f"{', '.join(INTEGRATORS)}, got "
                                               f"{self.integrator!r}")
        if self.integrator == "native" and self.compiled is False:
            raise ParameterError("integrator", "integrator='native' runs compiled code; it "
                                               "cannot be combined with compiled=False")
        for nm in ("dt", "rtol", "atol"):
            set_(self, nm, V.positive(nm, getattr(self, nm)))
        set_(self, "max_steps", V.integer("max_steps", self.max_steps))
        _timeout(self)
        set_(self, "state_bound", _frozen_bound("state_bound", self.state_bound))
        if self.compiled not in (None, True, False):
            raise InputTypeError(f"compiled must be True, False or None, got {self.compiled!r}")

    def bounds(self, state_names: list[str]) -> np.ndarray:
        """One bound per state, in the order of ``state_names``."""
        b = self.state_bound
        if isinstance(b, Mapping):
            unknown = [k for k in b if k not in state_names]
            if unknown:
                raise ParameterError("state_bound",
                                     f"state_bound names unknown state(s) "
                                     f"{', '.join(map(repr, unknown))}; the states are "
                                     f"{', '.join(state_names)}")
            out = np.full(len(state_names), 1e8)
            for k, v in b.items():
                out[state_names.index(k)] = v
            return out
        return np.full(len(state_names), float(b))


@dataclass(frozen=True)
class SampledOptions(_Options):
    """Settings of a sampled-data simulation: a digital controller on a continuous plant.

    Parameters
    ----------
    Ts, method, guard
        The controller's :class:`~rabc.Discretisation` (sample period ``Ts > 0``, which must
        divide ``t_final`` unless ``truncate``; the step's method; the guards), also
        :attr:`discretisation`; the defaults are the discretisation's.
    noise : float or tuple of float, optional
        Standard deviation of Gaussian noise on each measured state (>= 0).
    quantisation : float or tuple of float, optional
        Quantisation step of each measured state (> 0), applied after the noise.
    saturation : float, optional
        Actuator limit ``v_max > 0``: the plant receives ``clip(v, −v_max, v_max)``.
    rate_limit : float, optional
        Actuator slew limit ``r > 0`` in units of ``v`` per second: the command the plant
        receives moves by at most ``r Ts`` from one sample to the next,
        ``|v_k − v_{k−1}| ≤ r Ts`` (``v_{−1} = 0``), applied before the saturation and, like
        it, at the plant's input only (the controller's states see the command it computed).
    inverse_width : float
        With noise or quantisation, the switching width of the dead-zone inverse, ``ε`` of
        ``Φ_r(u_d)`` in (9), is raised to this many standard deviations of the noise on
        ``u_d`` (from ``∂u_d/∂x`` by AD) where that exceeds the controller's ``ε``, so the
        command does not jump across the dead band with every sign change of the noise
        (>= 0; 0, the default: the paper's inverse). Without noise or quantisation the
        inverse is the paper's, exactly. The stepping controller and the C export run the
        paper's inverse: with a width set the simulation is no longer the deployed step.
    delay : bool
        One-sample computation delay.
    seed : int or None
        Seed of the noise draws; runs with one seed repeat.
    truncate : bool
        Allow a ``Ts`` that does not divide ``t_final``: the run ends at the last whole sample.
    substeps : int
        Points logged per period (>= 1).
    plant_integrator : {"cvodes", "rk4"}
        CVODES (BDF, any plant) or a fixed-step RK4 with ``rk_steps`` steps per logged interval.
    rtol, atol : float
        CVODES tolerances of the plant between samples. CVODES restarts every period, so the
        local error of each period accumulates: the defaults are tighter than
        :class:`SimOptions`'s.
    rk_steps : int
        RK4 steps per logged interval (``plant_integrator="rk4"``).
    max_steps : int
        CVODES step budget per period.
    timeout : float or None
        Wall-clock limit of the run in seconds (> 0; ``None``: none), checked between pieces
        of the horizon; the run stops with ``Status.TIMEOUT`` and keeps what it reached.
    state_bound : float
        A run stops when a state exceeds this in magnitude.
    compiled : bool or None
        With the ``rk4`` plant integrator, the whole period (measurement, controller step,
        hold, integration) is one SX Function, compiled to C where a compiler is found
        (``None``), always (``True``) or never (``False``); the numbers are the same.
    """

    Ts: float = Discretisation.Ts
    method: str = Discretisation.method
    noise: float | tuple[float, ...] | None = None
    quantisation: float | tuple[float, ...] | None = None
    saturation: float | None = None
    rate_limit: float | None = None
    inverse_width: float = 0.0
    delay: bool = False
    seed: int | None = 0
    truncate: bool = False
    substeps: int = 1
    plant_integrator: str = "cvodes"
    rtol: float = 1e-10
    atol: float = 1e-12
    rk_steps: int = 4
    max_steps: int = 100_000
    guard: bool = Discretisation.guard
    state_bound: float = 1e8
    compiled: bool | None = None
    timeout: float | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        d = Discretisation(self.Ts, self.method, self.guard)
        set_(self, "Ts", d.Ts)
        set_(self, "method", d.method)
        set_(self, "guard", d.guard)
        _timeout(self)
        if self.plant_integrator not in PLANT_INTEGRATORS:
            raise ParameterError("plant_integrator",
                                 f"plant_integrator must be one of "
                                 f"{', '.join(PLANT_INTEGRATORS)}, got {self.plant_integrator!r}")
        if self.noise is not None:
            arr = V.vector("noise", self.noise)
            bad = np.flatnonzero(arr < 0)
            if bad.size:
                raise ParameterError("noise", f"noise (the measurement-noise standard "
                                              f"deviation) must be >= 0, got {arr[bad[0]]:g}")
            set_(self, "noise", float(arr[0]) if arr.size == 1 else tuple(arr.tolist()))
        if self.quantisation is not None:
            arr = V.positive_vector("quantisation", self.quantisation)
            set_(self, "quantisation", float(arr[0]) if arr.size == 1 else tuple(arr.tolist()))
        if self.saturation is not None:
            set_(self, "saturation", V.positive("saturation", self.saturation))
        if self.rate_limit is not None:
            set_(self, "rate_limit", V.positive("rate_limit", self.rate_limit))
        set_(self, "inverse_width", V.nonnegative("inverse_width", self.inverse_width))
        if self.seed is not None:
            set_(self, "seed", V.integer("seed", self.seed, lo=0))
        for nm in ("substeps", "rk_steps", "max_steps"):
            set_(self, nm, V.integer(nm, getattr(self, nm)))
        for nm in ("rtol", "atol", "state_bound"):
            set_(self, nm, V.positive(nm, getattr(self, nm)))
        if self.compiled not in (None, True, False):
            raise InputTypeError(f"compiled must be true, false or None, got {self.compiled!r}")
        for nm in ("delay", "truncate"):
            if not isinstance(getattr(self, nm), (bool, np.bool_)):
                raise InputTypeError(f"{nm} must be true or false, got {getattr(self, nm)!r}")
            set_(self, nm, bool(getattr(self, nm)))

    @property
    def discretisation(self) -> Discretisation:
        """The controller's sampling: ``Discretisation(Ts, method, guard)``.

        >>> SampledOptions(Ts=2e-3, method="rk4").discretisation
        Discretisation(Ts=0.002, method='rk4', guard=True)
        """
        return Discretisation(self.Ts, self.method, self.guard)

    def describe(self) -> str:
        """The sample time, the method and the non-ideal effects applied, in words.

        >>> SampledOptions(Ts=1e-3, noise=1e-4, delay=True).describe()
        'Ts = 0.001 s, euler, noise σ = 0.0001, one-sample delay'
        >>> SampledOptions().describe()
        'Ts = 0.001 s, euler, no noise, quantisation, saturation or delay'
        """
        parts = [f"Ts = {self.Ts:g} s", self.method]
        if self.noise is not None:
            parts.append(f"noise σ = {_g(self.noise)}")
        if self.quantisation is not None:
            parts.append(f"quantisation {_g(self.quantisation)}")
        if self.saturation is not None:
            parts.append(f"|v| ≤ {self.saturation:g}")
        if self.rate_limit is not None:
            parts.append(f"|dv/dt| ≤ {self.rate_limit:g}/s")
        if self.delay:
            parts.append("one-sample delay")
        if len(parts) == 2:
            parts.append("no noise, quantisation, saturation or delay")
        return ", ".join(parts)


def _timeout(o) -> None:
    if o.timeout is not None:
        object.__setattr__(o, "timeout", V.positive("timeout", o.timeout))


def _g(v) -> str:
    return f"{v:g}" if isinstance(v, float) else "[" + ", ".join(f"{x:g}" for x in v) + "]"
