"""What the controller board measures: which states, or functions of them, with what noise and
resolution.

A sensor reads ``y_k = h(x(t_k)) + w_k`` at every sample, ``w_k`` Gaussian with standard
deviation ``σ_j`` per output, then rounded to the sensor's resolution ``q_j`` (0: none). An
output is a state (``h_j(x) = x_i``, by its name) or an expression of the states (a Python
function of the state vector; in a scenario file, an expression such as ``"q + 0.1*w"``). The
filter treats the rounding as a uniform error, so its measurement covariance is
``R = diag(σ_j² + q_j²/12)``, and linearises ``h`` by CasADi's AD: ``H = ∂h/∂x``.

:class:`Measurement` holds the outputs, their noise and resolution;
:class:`EstimatorOptions` says which estimator turns the outputs into the state the law reads
(``"none"``: the law reads the measured states themselves, every state must be measured).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputTypeError, ParameterError
from ..model.system import StrictFeedbackSystem

__all__ = ["ESTIMATORS", "EstimatorOptions", "Measurement", "check_observable"]

#: The estimators a sampled run can use between the sensors and the law.
ESTIMATORS = ("none", "ekf", "high-gain")


def _per_output(name: str, value, m: int, check) -> tuple[float, ...]:
    if value is None:
        return (0.0,) * m
    arr = np.atleast_1d(np.asarray(value, dtype=object))
    if arr.size == 1 and m != 1:
        arr = np.repeat(arr, m)
    if arr.size != m:
        raise ParameterError(name, f"{name} must have one entry per output ({m}), got "
                                   f"{arr.size}")
    return tuple(check(f"{name}[{j}]", v) for j, v in enumerate(arr.tolist()))


def _sigma(name: str, v) -> float:
    f = V.real(name, v)
    if not f > 0:
        raise ParameterError(name, f"{name} (a measurement-noise standard deviation) must be "
                                   f"> 0, got {f:g}")
    return f


def _step(name: str, v) -> float:
    f = V.real(name, v)
    if f < 0:
        raise ParameterError(name, f"{name} (a sensor resolution) must be >= 0 (0: none), got "
                                   f"{f:g}")
    return f


@dataclass(frozen=True)
class Measurement:
    """The sensors of a sampled run: the outputs, their noise and their resolution.

    Parameters
    ----------
    outputs : sequence of str
        The outputs: the measured states by the plant's state names (e.g. ``("x1",)``), and
        the names of the ``expressions`` (outputs that are functions of the states).
    noise : float or sequence of float
        Standard deviation of the Gaussian noise of each output, > 0 and finite (one number:
        the same for every output).
    quantisation : float or sequence of float, optional
        The sensor's resolution per output, >= 0 (0 or ``None``: none); the reading is
        rounded to the nearest multiple after the noise.
    expressions : mapping of str to callable, optional
        For each output that is not a state, its function ``h_j(x)`` of the state vector
        ``x`` (a list of CasADi symbols, as the system's ``f`` and ``g`` receive it), built
        from CasADi operations and returning one value. The estimator linearises it by AD.

    Examples
    --------
    >>> m = Measurement(("x1",), 1e-4, 1e-3)
    >>> m.R().round(12).tolist()
    [[9.3333e-08]]
    >>> Measurement(("x1",), 0.0)
    Traceback (most recent call last):
    ...
    rabc.errors.ParameterError: noise[0] (a measurement-noise standard deviation) must be > 0, got 0

    An output that mixes the states: its ``H`` row is its gradient.

    >>> lead = Measurement(("lead",), 1e-4, expressions={"lead": lambda x: x[0] + 0.1 * x[1]})
    >>> lead.H(["x1", "x2"]).tolist()
    [[1.0, 0.1]]
    """

    outputs: tuple[str, ...]
    noise: float | tuple[float, ...]
    quantisation: float | tuple[float, ...] | None = None
    expressions: Mapping[str, Callable] | tuple[tuple[str, Callable], ...] | None = None

    def __post_init__(self) -> None:
        outs = (self.outputs,) if isinstance(self.outputs, str) else self.outputs
        try:
            outs = tuple(outs)
        except TypeError:
            raise InputTypeError(f"outputs must be a list of state names, got "
                                 f"{self.outputs!r}") from None
        if not outs or not all(isinstance(o, str) for o in outs):
            raise ParameterError("outputs", f"outputs must be a non-empty list of state names, "
                                            f"got {self.outputs!r}")
        if len(set(outs)) != len(outs):
            raise ParameterError("outputs", f"outputs lists a state twice: {list(outs)}")
        m = len(outs)
        object.__setattr__(self, "outputs", outs)
        object.__setattr__(self, "noise", _per_output("noise", self.noise, m, _sigma))
        object.__setattr__(self, "quantisation",
                           _per_output("quantisation", self.quantisation, m, _step))
        object.__setattr__(self, "expressions", _expressions(self.expressions, outs))

    @property
    def m(self) -> int:
        """The number of outputs."""
        return len(self.outputs)

    def _functions(self) -> dict[str, Callable]:
        return dict(self.expressions or ())

    def state_indices(self, state_names: Sequence[str]) -> list[int | None]:
        """The position among ``state_names`` of each output that is a state (``None`` for an
        expression); an output that is neither is refused, the states listed."""
        names, fns = list(state_names), self._functions()
        out: list[int | None] = []
        for o in self.outputs:
            if o in fns:
                if o in names:
                    raise ParameterError("expressions", f"output {o!r} is a state: it cannot "
                                                        f"also be an expression")
                out.append(None)
            elif o in names:
                out.append(names.index(o))
            else:
                raise ParameterError("outputs", f"output {o!r} names no state; the states are "
                                                f"{', '.join(names)} (an expression of them "
                                                f"goes in expressions)")
        return out

    def indices(self, state_names: Sequence[str]) -> list[int]:
        """The position of each output among ``state_names``: every output must be a state
        (an unknown name or an expression is refused, the states listed)."""
        idx = self.state_indices(state_names)
        for o, i in zip(self.outputs, idx, strict=True):
            if i is None:
                raise ParameterError("outputs", f"output {o!r} is an expression of the "
                                                f"states; this needs each output to be a state "
                                                f"({', '.join(state_names)})")
        return idx  # type: ignore[return-value]

    def function(self, state_names: Sequence[str]) -> ca.Function:
        """``h``: the outputs as a CasADi Function of the state, ``y = h(x)`` (no noise).

        An expression that does not return one value, or that depends on no state, is
        refused, naming the output."""
        names = list(state_names)
        idx, fns = self.state_indices(names), self._functions()
        x = ca.SX.sym("x", len(names))
        xs = [x[i] for i in range(len(names))]
        rows = []
        for o, i in zip(self.outputs, idx, strict=True):
            if i is not None:
                rows.append(x[i])
                continue
            try:
                val = fns[o](xs)
                val = (ca.vertcat(*map(ca.SX, val)) if isinstance(val, (list, tuple))
                       else ca.SX(val))
            except Exception as exc:  # the user's function: say which output failed
                first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
                raise ParameterError("expressions", f"output {o!r}: its expression could not "
                                                    f"be evaluated on the states "
                                                    f"({type(exc).__name__}: {first})") from None
            if val.numel() != 1:
                raise ParameterError("expressions", f"output {o!r}: its expression must return "
                                                    f"one value, got {val.numel()}")
            if not ca.depends_on(val, x):
                raise ParameterError("expressions", f"output {o!r} depends on no state; the "
                                                    f"states are {', '.join(names)}")
            rows.append(val)
        return ca.Function("h", [x], [ca.vertcat(*rows)], ["x"], ["y"])

    def H(self, state_names: Sequence[str], x: Sequence[float] | None = None) -> np.ndarray:
        """The output matrix ``H = ∂h/∂x`` (m × n, by CasADi's AD) at the state ``x`` (default
        the origin); ``y = H x`` when every output is a state or a linear expression."""
        h = self.function(state_names)
        xs = ca.SX.sym("x", len(state_names))
        J = ca.Function("H", [xs], [ca.jacobian(h(xs), xs)])
        pt = np.zeros(len(state_names)) if x is None else np.asarray(x, dtype=float)
        return np.array(J(pt), dtype=float)

    def R(self) -> np.ndarray:
        """The measurement covariance ``diag(σ_j² + q_j²/12)`` (uniform rounding error)."""
        s, q = np.asarray(self.noise), np.asarray(self.quantisation)
        return np.diag(s ** 2 + q ** 2 / 12.0)

    def every_state(self, state_names: Sequence[str]) -> bool:
        """Whether every state is measured (as a state, not through an expression)."""
        idx = self.state_indices(state_names)
        return sorted(i for i in idx if i is not None) == list(range(len(state_names)))


def _expressions(value, outputs: tuple[str, ...]) -> tuple[tuple[str, Callable], ...] | None:
    """``Measurement.expressions`` as ``(name, h)`` pairs in the outputs' order (hashable)."""
    if value is None:
        return None
    try:
        pairs = dict(value)
    except (TypeError, ValueError):
        raise InputTypeError(f"expressions must map output names to functions of the state, "
                             f"got {value!r}") from None
    for nm, fn in pairs.items():
        if nm not in outputs:
            raise ParameterError("expressions", f"expression {nm!r} is not one of the outputs "
                                                f"{', '.join(outputs)}")
        if not callable(fn):
            raise ParameterError("expressions", f"expression {nm!r} must be a function of the "
                                                f"state vector, got {type(fn).__name__}")
    return tuple((o, pairs[o]) for o in outputs if o in pairs) or None


@dataclass(frozen=True)
class EstimatorOptions:
    """Which estimator supplies the law's state from the measurement, and its settings.

    Parameters
    ----------
    type : {"none", "ekf", "high-gain"}
        ``"none"`` (the default): the law reads the measurement itself (every state must be
        measured). ``"ekf"``: an extended Kalman filter on the nominal model
        (:func:`~rabc.estimation.build_estimator`). ``"high-gain"``: a high-gain observer of
        the chain from ``x1``.
    q : sequence of float, optional
        EKF: the process-noise standard deviation per state over one sample; ``Q =
        diag(q²)`` replaces the default built from ``disturbance`` and the parameter box.
    disturbance : sequence of float, optional
        EKF: a bound ``d̄_i`` on each state's disturbance (default 0), in the default ``Q``.
    P0 : sequence of float, optional
        EKF: the initial standard deviation of each state's estimate (default: the process
        noise over 100 samples, at least ``10·σ`` of the outputs).
    epsilon : float, optional
        High-gain observer: ``ε`` (default ``20 Ts``).
    bound : sequence of float, optional
        High-gain observer: ``|x̂_i|`` is saturated at ``bound[i]`` against peaking (default:
        the system's operating region where it bounds the state, else none).
    substeps : int
        Fixed RK4 steps of the estimator's model over one sample (default 1).
    lumped : bool, optional
        EKF: add the lumped input state ``d̂`` to the filter (``ẋ_n = … + d̂``, ``d̂`` a random
        walk): what the nominal model gets wrong on the last state (the dead-zone estimate's
        error, the parameters', the disturbance) is estimated rather than trusted. Default
        (``None``): on when not every state is measured.
    lumped_rate : float, optional
        EKF with the lumped state: a bound ``ḋ̄`` on the rate of the disturbance, per second;
        the walk's variance over one sample is ``(ḋ̄ Ts)²`` plus the parameter box's share
        (:mod:`~rabc.estimation.ekf`; with ``q`` given, ``(ḋ̄ Ts)²`` alone). Default 0; a
        scenario file takes it from its declared disturbance.

    Examples
    --------
    >>> EstimatorOptions("ekf").type
    'ekf'
    >>> EstimatorOptions("kalman")
    Traceback (most recent call last):
    ...
    rabc.errors.ParameterError: estimator type must be one of none, ekf, high-gain, got 'kalman'
    """

    type: str = "none"
    q: tuple[float, ...] | None = None
    disturbance: tuple[float, ...] | None = None
    P0: tuple[float, ...] | None = None
    epsilon: float | None = None
    bound: tuple[float, ...] | None = None
    substeps: int = 1
    lumped: bool | None = None
    lumped_rate: float | None = None

    def __post_init__(self) -> None:
        if self.type not in ESTIMATORS:
            raise ParameterError("type", f"estimator type must be one of "
                                         f"{', '.join(ESTIMATORS)}, got {self.type!r}")
        for nm, check in (("q", V.nonnegative), ("disturbance", V.nonnegative),
                          ("P0", V.positive), ("bound", V.positive)):
            val = getattr(self, nm)
            if val is not None:
                vals = np.atleast_1d(np.asarray(val, dtype=object)).tolist()
                object.__setattr__(self, nm, tuple(check(f"{nm}[{j}]", v)
                                                   for j, v in enumerate(vals)))
        if self.epsilon is not None:
            object.__setattr__(self, "epsilon", V.positive("epsilon", self.epsilon))
        object.__setattr__(self, "substeps", V.integer("substeps", self.substeps))
        if self.lumped is not None and not isinstance(self.lumped, bool):
            raise ParameterError("lumped", f"lumped must be true or false, got "
                                           f"{self.lumped!r}")
        if self.lumped_rate is not None:
            object.__setattr__(self, "lumped_rate",
                               V.nonnegative("lumped_rate", self.lumped_rate))

    def lumped_state(self, every_state: bool) -> bool:
        """Whether the EKF carries the lumped input state (``lumped``; by default when not
        ``every_state`` is measured)."""
        if self.type != "ekf":
            return False
        return (not every_state) if self.lumped is None else self.lumped

    @property
    def active(self) -> bool:
        """Whether an estimator runs (``type != "none"``)."""
        return self.type != "none"

    def per_state(self, name: str, n: int) -> np.ndarray | None:
        """The setting ``name`` as one value per state (``None`` when not given)."""
        val = getattr(self, name)
        if val is None:
            return None
        arr = np.asarray(val, dtype=float)
        if arr.size == 1:
            arr = np.full(n, float(arr[0]))
        if arr.size != n:
            raise ParameterError(name, f"estimator {name} must have one entry per state ({n}), "
                                       f"got {arr.size}")
        return arr


def check_observable(system: StrictFeedbackSystem, measurement: Measurement,
                     points: np.ndarray | None = None) -> None:
    """Refuse outputs from which the states are not observable.

    The rank test on the nominal linearisation ``A = ∂(f + g x_next + θᵀφ)/∂x`` (θ at the
    middle of its box, the input held) and ``H = ∂h/∂x`` (both by CasADi's AD) with
    ``O = [H; HA; …; HA^{n−1}]``, at the operating region's sample points: a state whose
    direction is outside ``O``'s row space at every point is named.

    Examples
    --------
    >>> from rabc.study import example2
    >>> check_observable(example2.system(), Measurement(("x1",), 1e-4))
    """
    n = system.n
    names = list(system.state_names)
    x, t = ca.SX.sym("x", n), ca.SX.sym("t")
    Hf = ca.Function("H", [x], [ca.jacobian(measurement.function(names)(x), x)])
    xs = [x[i] for i in range(n)]
    theta = (np.asarray(system.theta_min) + np.asarray(system.theta_max)) / 2
    f = system.known(xs, t) or [0.0] * n
    g = system.couplings(xs, t)
    phi = system.regressors(xs, t)
    rhs = [f[i] + (g[i] * xs[i + 1] if i < n - 1 else 0.0)
           + sum(float(theta[j]) * phi[i][j] for j in range(system.p)) for i in range(n)]
    A = ca.Function("A", [x, t], [ca.jacobian(ca.vertcat(*map(ca.SX, rhs)), x)])
    pts = system.sample_points() if points is None else np.atleast_2d(points)
    best, best_O = -1, None
    for p in pts:
        Ak = np.asarray(A(p, 0.0))
        rows, M = [], np.array(Hf(p), dtype=float)
        for _ in range(n):
            rows.append(M)
            M = M @ Ak
        obs = np.vstack(rows)
        r = np.linalg.matrix_rank(obs)
        if r > best:
            best, best_O = r, obs
        if r == n:
            return
    for i in range(n):
        e = np.zeros((1, n))
        e[0, i] = 1.0
        if np.linalg.matrix_rank(np.vstack([best_O, e])) > best:
            raise ParameterError(
                "outputs", f"the states are not observable from the outputs "
                f"{', '.join(measurement.outputs)}: {names[i]} cannot be reconstructed (rank "
                f"test on the nominal linearisation: rank {best} of {n}); measure "
                f"{names[i]} or a state that it drives")
    raise AssertionError("unreachable")  # pragma: no cover

