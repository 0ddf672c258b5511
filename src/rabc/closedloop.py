"""Plant and controller assembled into one CasADi Function ``f(t, state, params)``."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
import threading
import warnings
from collections.abc import Iterator, Mapping

import casadi as ca
import numpy as np

from . import deadzone as _dz
from .law import ControllerLaw
from .params import ParamLayout
from .reference import Reference
from .system import Plant

__all__ = ["ClosedLoop"]

_CWD_LOCK = threading.Lock()


@contextlib.contextmanager
def _scratch_cwd(active: bool) -> Iterator[None]:
    """Run CasADi's JIT in a private folder: it writes its C source to the working folder."""
    if not active:
        yield
        return
    with _CWD_LOCK, tempfile.TemporaryDirectory(prefix="rabc-jit-") as tmp:
        here = os.getcwd()
        os.chdir(tmp)
        try:
            yield
        finally:
            os.chdir(here)


class ClosedLoop:
    """One symbolic closed loop, many numeric runs.

    The state is ``[x (n); ξ (controller states)]``. Every numeric value is an input: the
    true plant values (``theta``, ``mr``, ``ml``, ``br``, ``bl``, the disturbance constants),
    the controller's gains, rates and boxes. :meth:`simulate` takes overrides by name, so one
    built loop serves any number of runs.

    Parameters
    ----------
    plant : Plant
        The true plant (the only place its values are read).
    law : ControllerLaw
        A controller synthesised from ``plant.system``.
    reference : Reference
    expand : bool
        Expand the MX graph to SX for fast evaluation (default ``True``).
    jit : bool
        Compile the integrators (right-hand side and Jacobian included) and the signals to C
        with CasADi's just-in-time compiler (default ``False``). The numbers are the same,
        bit for bit; runs of the paper's examples are about 15–30 % faster. It needs a C
        compiler (``cc``, ``gcc`` or ``clang``); each integrator is compiled when it is first
        built (a fraction of a second for the paper's examples, far longer at high orders,
        where the generated code is large). Without a working compiler the loop warns and
        stays uncompiled.

    Examples
    --------
    >>> from rabc.paper import example1
    >>> loop = example1.loop("rabc")
    >>> res = loop.simulate(t_final=2.0)
    >>> res.success, res.signals["v"].shape
    (True, (201,))
    """

    def __init__(self, plant: Plant, law: ControllerLaw, reference: Reference,
                 *, expand: bool = True, jit: bool = False) -> None:
        if not isinstance(plant, Plant):
            raise ValueError("plant must be a Plant (structure and true values)")
        if not isinstance(law, ControllerLaw):
            raise ValueError("law must be a ControllerLaw (from a controller's synthesize())")
        if not isinstance(reference, Reference):
            raise ValueError("reference must be a Reference")
        sysk = plant.system
        if law.system is not sysk and (law.system.n, law.system.p) != (sysk.n, sysk.p):
            raise ValueError("the controller was synthesised for a different system")
        self.plant, self.law, self.reference = plant, law, reference
        n, p = sysk.n, sysk.p

        plant_params = ParamLayout()
        plant_params.add("theta", plant.theta)
        dz = plant.deadzone
        plant_params.add("mr", dz.mr, "positive")
        plant_params.add("ml", dz.ml, "positive")
        plant_params.add("br", dz.br, "nonnegative")
        plant_params.add("bl", dz.bl)
        for nm, val in plant.constants.items():
            plant_params.add(nm, val)
        self.plant_params = plant_params
        self.ctrl_params = law.params
        clash = set(plant_params.names) & set(law.params.names)
        if clash:
            raise ValueError(f"plant constants clash with controller parameters: {sorted(clash)}")

        # symbols: τ is the time within a chunk, t = t0 + τ
        tau = ca.SX.sym("tau")
        t0 = ca.SX.sym("t0")
        t = t0 + tau
        ns = n + law.n_states
        s = ca.SX.sym("s", ns)
        Pp = ca.SX.sym("pp", plant_params.size)
        Pc = ca.SX.sym("pc", law.params.size)
        pp = plant_params.split(Pp)
        x = [s[i] for i in range(n)]
        xi = s[n:]
        r = ca.vertcat(*reference.expressions(n, t))
        ctrl = law.function.expand() if expand else law.function
        v, xi_dot, csig = ctrl(t, ca.vertcat(*x), xi, r, Pc)
        u = _dz.evaluate(v, pp["mr"][0], pp["ml"][0], pp["br"][0], pp["bl"][0])  # (2)
        phi = sysk.regressors(x, t)
        theta = pp["theta"]
        d = plant.disturbances(x, t, {nm: pp[nm][0] for nm in plant.constants})
        xdot = []
        for i in range(n):  # (1)
            drive = x[i + 1] if i < n - 1 else u
            xdot.append(drive + sum(theta[m] * phi[i][m] for m in range(p)) + d[i])
        ode = ca.vertcat(*xdot, xi_dot)
        P = ca.vertcat(t0, Pp, Pc)
        self.n_params = 1 + plant_params.size + law.params.size
        self.state_names = [f"x{i + 1}" for i in range(n)] + list(law.state_names)
        self.signal_names = (
            [f"x{i + 1}" for i in range(n)] + ["yd"] + [f"yd_d{k}" for k in range(1, n + 1)]
            + ["v", "u"] + [f"d{i + 1}" for i in range(n)] + list(law.signal_names)
        )
        signals = ca.vertcat(*x, r, v, u, *[ca.SX(di) for di in d], csig)
        self._tau, self._s, self._P, self._ode = tau, s, P, ode
        self.rhs = ca.Function("closed_loop", [tau, s, P], [ode], ["t", "s", "p"], ["sdot"])
        self.signals_fn = ca.Function("signals", [tau, s, P], [signals], ["t", "s", "p"],
                                      ["signals"])
        self._signals_on_maps: dict[int, ca.Function] = {}
        self._jit_options: dict = {}  # added to the options of every integrator
        self.jit = bool(jit) and self._compile()
        self._integrators: dict[tuple, ca.Function] = {}
        #: extra CasADi options of the integrators (e.g. ``{"jit": True, ...}``); they are
        #: part of the cache key: changing them builds new integrators
        self.integrator_options: dict = {}

    # -- numeric inputs -------------------------------------------------------------------
    def pack(self, params: Mapping[str, object] | None = None, t0: float = 0.0) -> np.ndarray:
        """The flat parameter vector: defaults overridden by ``params`` (plant or controller)."""
        params = dict(params or {})
        pp = {k: v for k, v in params.items() if k in self.plant_params.sizes}
        pc = {k: v for k, v in params.items() if k not in self.plant_params.sizes}
        try:
            return np.concatenate([[t0], self.plant_params.pack(pp), self.ctrl_params.pack(pc)])
        except ValueError as exc:
            if "unknown parameter" in str(exc):
                known = self.plant_params.names + self.ctrl_params.names
                bad = sorted(set(params) - set(known))
                raise ValueError(f"unknown parameter(s) {', '.join(bad)}; known: "
                                 f"{', '.join(known)}") from None
            raise

    def initial_state(self, x0=None, xi0=None) -> np.ndarray:
        """``[x(0); ξ(0)]``: the plant's and controller's defaults unless given."""
        from . import _validate as V

        n = self.plant.system.n
        x0 = self.plant.x0 if x0 is None else V.vector("x0", x0, n)
        xi0 = self.law.xi0 if xi0 is None else V.vector("xi0", xi0, self.law.n_states)
        return np.concatenate([x0, xi0])

    def integrator(self, grid: np.ndarray, rtol: float, atol: float,
                   max_steps: int) -> ca.Function:
        """A cached CVODES integrator over the relative time grid ``grid``."""
        key = (grid.size, float(grid[-1]), rtol, atol, max_steps,
               repr(sorted(self.integrator_options.items())))
        if key not in self._integrators:
            dae = {"x": self._s, "t": self._tau, "p": self._P, "ode": self._ode}
            opts = {"abstol": atol, "reltol": rtol, "max_num_steps": int(max_steps),
                    "print_stats": False,
                    # failures are reported in the Result's message instead
                    "disable_internal_warnings": True, "show_eval_warnings": False,
                    # below this the step no longer advances t (a stall): fail at once
                    "min_step_size": 1e-13, **self._jit_options, **self.integrator_options}
            with _scratch_cwd(bool(opts.get("jit"))):
                self._integrators[key] = ca.integrator("cl", "cvodes", dae, 0.0, grid[1:],
                                                       opts)
        return self._integrators[key]

    def simulate(self, t_final: float = 80.0, **kwargs):
        """Simulate the closed loop; see :func:`rabc.simulate.simulate`."""
        from .simulate import simulate

        return simulate(self, t_final, **kwargs)

    def signals_on(self, time: np.ndarray, states: np.ndarray, params: np.ndarray) -> np.ndarray:
        """Every signal at once on a grid: ``(n_signals, N)`` from ``states`` ``(n_states, N)``.

        ``time`` holds absolute times and ``params`` is a flat vector from :meth:`pack` whose
        chunk start ``t0`` is ignored. The mapped function is built once per grid size and
        evaluated straight into a NumPy array.
        """
        time = np.ascontiguousarray(time, dtype=float).ravel()
        N = time.size
        P = np.array(params, dtype=float).ravel()
        P[0] = 0.0
        f = self._signals_on_maps.get(N)
        if f is None:
            if len(self._signals_on_maps) >= 8:
                self._signals_on_maps.pop(next(iter(self._signals_on_maps)))
            f = self._signals_on_maps[N] = self.signals_fn.map(N, [False, False, True], [False])
        S = np.asfortranarray(states, dtype=float)
        out = np.empty((len(self.signal_names), N), order="F")
        buf, evaluate = f.buffer()
        buf.set_arg(0, memoryview(time))
        buf.set_arg(1, memoryview(S.ravel(order="F")))
        buf.set_arg(2, memoryview(P))
        buf.set_res(0, memoryview(out.ravel(order="F")))
        evaluate()
        return out

    def _compile(self) -> bool:
        """Set up JIT compilation: of :attr:`signals_fn` now, of every integrator when built.

        CasADi then generates C for each CVODES integrator (right-hand side and Jacobian
        included) and compiles it when the integrator is first needed. Returns ``False``, with
        a warning, when no C compiler works.
        """
        cc = shutil.which("cc") or shutil.which("gcc") or shutil.which("clang")
        opts = {"jit": True, "compiler": "shell",
                "jit_options": {"compiler": cc or "cc", "flags": ["-O1"], "verbose": False,
                                "directory": tempfile.gettempdir() + os.sep}}
        args = [self._tau, self._s, self._P]
        try:
            if cc is None:
                raise RuntimeError("no C compiler (cc, gcc or clang) on the PATH")
            with _scratch_cwd(True):
                sig = ca.Function("signals", args, [self.signals_fn(*args)], ["t", "s", "p"],
                                  ["signals"], opts)
        except RuntimeError as exc:
            warnings.warn("jit=True: compiling the closed loop failed, it is evaluated "
                          f"uncompiled ({str(exc).strip().splitlines()[-1][:200]})",
                          RuntimeWarning, stacklevel=3)
            return False
        self.signals_fn = sig
        self._jit_options = opts
        return True
