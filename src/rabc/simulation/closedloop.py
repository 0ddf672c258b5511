"""Plant and controller assembled into one symbolic closed loop ``ṡ = f(t, s, p)``."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _validate as V
from ..design.law import Block, ControllerLaw, Layout
from ..errors import InputTypeError, ParameterError
from ..model.params import ParamLayout
from ..model.plant import Plant
from ..model.reference import Reference
from ..model.values import ParamValues
from . import compiled as _compiled
from . import native as _native
from .buffers import Evaluator, GridFunction, block
from .continuous import simulate
from .options import CVODES_SETTINGS, MIN_STEP_SIZE, T_FINAL
from .result import Result

__all__ = ["PLANT_SIGNALS", "ClosedLoop", "LoopSymbols"]

#: The plant's signal blocks, first in every loop's signals: the state, ``y_d`` and its ``n``
#: derivatives, the command, the actuator output, the disturbances.
PLANT_SIGNALS = ("x", "yd", "v", "u", "d")

#: CasADi options of every CVODES integrator, besides the tolerances and the step budget.
_INTEGRATOR_OPTIONS = {
    **CVODES_SETTINGS,
    "print_stats": False,
    # failures are reported in the Result's message instead
    "disable_internal_warnings": True,
    "show_eval_warnings": False,
    "min_step_size": MIN_STEP_SIZE,
}


@dataclass(frozen=True)
class LoopSymbols:
    """The symbolic closed loop: what analyses such as the certificate are built on.

    Attributes
    ----------
    t : casadi.SX
        Time.
    s : casadi.SX
        The state ``[x; ξ]``, laid out by :attr:`states`.
    p : casadi.SX
        Every numeric input (true plant values, then the controller's), laid out by
        :attr:`params`.
    ode : casadi.SX
        ``ṡ``.
    signals : casadi.SX
        Every logged signal, laid out by :attr:`signal_layout`.
    """

    t: ca.SX
    s: ca.SX
    p: ca.SX
    ode: ca.SX
    signals: ca.SX
    states: Layout
    signal_layout: Layout
    params: ParamLayout

    def signal(self, block: str) -> list:
        """The entries of a signal block as SX scalars."""
        return [self.signals[i] for i in self.signal_layout[block].indices]

    def state(self, block: str) -> list[int]:
        """The indices of a state block in ``s`` (and ``ode``)."""
        return list(self.states[block].indices)

    def param(self, name: str) -> list:
        """The entries of a named parameter as SX scalars."""
        sl = self.params.slice(name)
        return [self.p[i] for i in range(sl.start, sl.stop)]


class ClosedLoop:
    """One symbolic closed loop, many numeric runs.

    The state is ``s = [x (n); ξ (controller states)]``. Every numeric value is an input: the
    true plant values (``theta``, ``mr``, ``ml``, ``br``, ``bl``, the disturbance constants)
    and the controller's gains, rates and boxes. :meth:`simulate` takes overrides by name, so
    one built loop serves any number of runs.

    Parameters
    ----------
    plant : Plant
        The true plant (the only place its values are read).
    law : ControllerLaw
        A controller synthesised from ``plant.system``.
    reference : Reference

    Attributes
    ----------
    states : Layout
        Blocks of ``s``: ``x`` (``x1 … xn``), then the controller's state blocks.
    signals : Layout
        Blocks of the logged signals: ``x``, ``yd`` (``y_d`` and its ``n`` derivatives), ``v``,
        ``u``, ``d``, then the controller's signal blocks.
    params : ParamLayout
        The plant's true values, then the controller's parameters.
    symbols : LoopSymbols

    Examples
    --------
    >>> from rabc.study import example1
    >>> loop = example1.loop("rabc")
    >>> res = loop.simulate(t_final=2.0)
    >>> res.success, res["v"].shape
    (True, (201,))
    """

    def __init__(self, plant: Plant, law: ControllerLaw, reference: Reference) -> None:
        if not isinstance(plant, Plant):
            raise InputTypeError("plant must be a Plant (structure and true values)")
        if not isinstance(law, ControllerLaw):
            raise InputTypeError("law must be a ControllerLaw (from a controller's synthesize())")
        if not isinstance(reference, Reference):
            raise InputTypeError("reference must be a Reference")
        sysk = plant.system
        if law.system is not sysk and (law.system.n, law.system.p) != (sysk.n, sysk.p):
            raise ParameterError("law", "the controller was synthesised for a different system")
        self.plant, self.law, self.reference = plant, law, reference
        n = sysk.n
        plant_params = plant.params
        clash = sorted(set(plant_params.names) & set(law.params.names))
        if clash:
            raise ParameterError(clash[0], f"plant constants clash with controller parameters: "
                                           f"{clash}")
        self.params = ParamLayout.concat(plant_params, law.params)
        npp = plant_params.size

        t = ca.SX.sym("t")
        s = ca.SX.sym("s", n + law.n_states)
        P = ca.SX.sym("p", self.params.size)
        x = [s[i] for i in range(n)]
        r = reference.expressions(n, t)
        v, xi_dot, csig = law.function.expand()(t, ca.vertcat(*x), s[n:], ca.vertcat(*r),
                                                P[npp:])
        dyn = plant.dynamics(t, x, v, plant_params.split(P[:npp]))
        ode = ca.vertcat(*dyn.xdot, xi_dot)
        plant = self.plant_signal_values(x, r, v, dyn.u, dyn.d)
        signals = ca.vertcat(*[e for b in PLANT_SIGNALS for e in plant[b]], csig)

        xb = Block.numbered("x", n)
        self.states = Layout([xb, *law.states])
        blocks = {"x": xb, "yd": Block("yd", ("yd", *[f"yd_d{k}" for k in range(1, n + 1)])),
                  "v": Block.scalar("v"), "u": Block.scalar("u"), "d": Block.numbered("d", n)}
        self.signals = Layout([*(blocks[b] for b in PLANT_SIGNALS), *law.signals])
        self.symbols = LoopSymbols(t, s, P, ode, signals, self.states, self.signals, self.params)
        self.rhs = ca.Function("rhs", [t, s, P], [ode], ["t", "s", "p"], ["sdot"])
        self.signals_fn = ca.Function("signals", [t, s, P], [signals], ["t", "s", "p"],
                                      ["signals"])
        self._dae = {"x": s, "t": t, "p": P, "ode": ode}
        self._library: _compiled.Library | None = None
        self._tried_compiling = False
        self._integrators: dict[tuple, Evaluator] = {}
        self._grid_signals: dict[bool, GridFunction] = {}

    @staticmethod
    def plant_signal_values(x, r, v, u, d) -> Mapping[str, list]:
        """The entries of each plant signal block (:data:`PLANT_SIGNALS`), by block name."""
        return {"x": list(x), "yd": list(r), "v": [v], "u": [u], "d": [ca.SX(di) for di in d]}

    # -- names ---------------------------------------------------------------------------
    @property
    def state_names(self) -> list[str]:
        """``x1 … xn`` and the controller's state names."""
        return self.states.names

    @property
    def signal_names(self) -> list[str]:
        return self.signals.names

    @property
    def n_states(self) -> int:
        return self.states.size

    # -- numeric inputs --------------------------------------------------------------------
    def pack(self, params: ParamValues | None = None) -> np.ndarray:
        """The flat parameter vector: defaults overridden by ``params`` (plant or controller)."""
        return self.params.pack(params)

    def values(self, P: np.ndarray) -> Mapping[str, list[float]]:
        """The named values of a flat parameter vector (lists, for results and reports)."""
        return {k: v.tolist() for k, v in self.params.unpack(P).items()}

    def initial_state(self, x0=None, xi0=None, P=None) -> np.ndarray:
        """``[x(0); ξ(0)]``: the plant's and controller's defaults unless given.

        A law with an ``init`` Function (CF-RABC) starts its own states from ``x(0)``, the
        reference at 0 and the parameters ``P`` (default :meth:`pack`), see
        :meth:`~rabc.design.law.ControllerLaw.initial_state`.
        """
        n = self.plant.system.n
        x0 = self.plant.x0 if x0 is None else V.vector("x0", x0, n)
        xi0 = self.law.xi0 if xi0 is None else V.vector("xi0", xi0, self.law.n_states)
        if self.law.init is not None:
            P = self.pack() if P is None else np.asarray(P, dtype=float)
            r0 = np.asarray(self.reference.derivatives(n)(0.0)).ravel()
            xi0 = self.law.initial_state(0.0, x0, r0, P[self.plant.params.size:], xi0)
        return np.concatenate([x0, xi0])

    # -- compiled code ---------------------------------------------------------------------
    def library(self, compiled: bool | None = None) -> _compiled.Library | None:
        """The compiled library of this loop (built on first use), or ``None``.

        ``compiled=False`` asks for none; ``None`` compiles where a compiler is found;
        ``True`` raises when the loop cannot be compiled.
        """
        if compiled is False:
            return None
        if self._library is None and (not self._tried_compiling or compiled):
            self._tried_compiling = True
            probe = ca.integrator("probe", "cvodes", self._dae, 0.0, [1.0],
                                  dict(_INTEGRATOR_OPTIONS))
            oracle = probe.oracle()
            fns = [oracle] + [probe.get_function(nm) for nm in probe.get_function()
                              if nm != oracle.name()] + [self.signals_fn,
                                                         block(self.signals_fn)]
            self._library = _native.build(fns, self.symbols, label=f"loop-{self.law.name}",
                                          required=bool(compiled))
            if self._library is not None:
                self._oracle = self._library.function(oracle.name())
        return self._library

    # -- integrators and evaluation ----------------------------------------------------------
    def native(self, integrator: str = "auto",
               compiled: bool | None = None) -> _native.NativeIntegrator | None:
        """The native CVODES driver of this loop (:mod:`rabc.simulation.native`), or ``None``
        when ``integrator`` is ``"casadi"``, ``compiled`` is ``False`` or it is not available
        (then with a one-line notice)."""
        if integrator == "casadi" or compiled is False:
            return None
        return _native.load(self.library(compiled), integrator)

    def integrator(self, t0: float, tout: np.ndarray, rtol: float, atol: float,
                   max_steps: int, compiled: bool | None = None) -> Evaluator:
        """A CVODES integrator from ``t0`` with outputs at the times ``tout`` (cached), as an
        :class:`~rabc.simulation.buffers.Evaluator` (its Function is ``.function``)."""
        lib = self.library(compiled)
        key = (float(t0), tout.size, float(tout[0]), float(tout[-1]), rtol, atol,
               int(max_steps), lib is not None)
        F = self._integrators.get(key)
        if F is None:
            if len(self._integrators) >= 16:
                self._integrators.pop(next(iter(self._integrators)))
            opts = {**_INTEGRATOR_OPTIONS, "abstol": atol, "reltol": rtol,
                    "max_num_steps": int(max_steps)}
            dae = self._oracle if lib is not None else self._dae
            F = self._integrators[key] = Evaluator(
                ca.integrator("closed_loop", "cvodes", dae, float(t0), tout, opts))
        return F

    def signals_on(self, time: np.ndarray, states: np.ndarray, P: np.ndarray,
                   compiled: bool | None = None) -> np.ndarray:
        """Every signal on a grid: ``(n_signals, N)`` from ``states`` ``(n_states, N)``.

        One mapped evaluation over the whole grid (compiled code looping over blocks of
        points where the loop is compiled), straight into a NumPy array.
        """
        lib = self.library(compiled)
        key = lib is not None
        g = self._grid_signals.get(key)
        if g is None:
            g = self._grid_signals[key] = (
                GridFunction(lib.function("signals"), lib.function("signals_block"))
                if lib is not None else GridFunction(self.signals_fn))
        return g(time, states, P)

    def simulate(self, t_final: float = T_FINAL, **kwargs) -> Result:
        """Simulate the closed loop; see :func:`rabc.simulate`."""
        return simulate(self, t_final, **kwargs)

    def __repr__(self) -> str:
        return (f"ClosedLoop({self.law.name}, order {self.plant.system.n}, "
                f"{self.n_states} states, {self.params.size} parameters)")
