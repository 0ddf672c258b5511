"""The ``[measurement]`` and ``[estimator]`` tables: the sensors and the state estimator.

::

    [measurement]
    outputs = ["x1"]          # the measured states by name, or expressions of the states
    noise = [1e-4]            # standard deviation per output (> 0)
    quantisation = [0.0]      # optional: the sensor's resolution per output (0: none)

    [estimator]
    type = "ekf"              # "none" (the default), "ekf", "high-gain"
    q = [1e-6, 1e-4]          # EKF: process noise per state over one sample (optional)
    disturbance = [0, 0.5]    # EKF: bound on each state's disturbance (optional)
    P0 = [1e-3, 1.0]          # EKF: initial standard deviation per state (optional)
    lumped = true             # EKF: the lumped input state (default: a state unmeasured)
    lumped_rate = 0.5         # EKF: the rate of its random walk (optional)
    epsilon = 0.02            # high-gain: ε (optional, default 20 sample times)
    bound = [2.0, 10.0]       # high-gain: |x̂_i| saturation against peaking (optional)

Both need a sampled run (``sample_time`` in ``[simulation]``). Without ``[measurement]``, an
estimator reads every state with ``[simulation] noise``. Without ``disturbance`` the EKF's
default ``Q`` takes the largest ``|d_i|`` of the scenario's ``[plant] disturbance`` at the
initial state over the run (on 2001 points of ``[0, t_final]``); without ``lumped_rate``,
the largest ``|∂d_n/∂t|`` of it alike (by AD).
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np

from ..estimation import (
    ESTIMATORS,
    EstimatorOptions,
    Measurement,
    build_estimator,
    check_observable,
    nominal_theta_d,
)
from .locations import NAME

__all__ = [
    "ESTIMATOR_KEYS",
    "MEASUREMENT_KEYS",
    "check",
    "deadband_noise",
    "disturbance_bound",
    "disturbance_rate",
    "parse",
    "run_settings",
    "stationary_sd",
]

MEASUREMENT_KEYS = ("outputs", "noise", "quantisation")
ESTIMATOR_KEYS = ("type", "q", "disturbance", "P0", "epsilon", "bound", "substeps", "lumped",
                  "lumped_rate")


def parse(C, data: dict, sc) -> None:
    """Check the tables and set ``sc.measurement`` (or ``None``) and ``sc.estimator``."""
    sc.measurement, sc.estimator = _parse(C, data, sc.states, sc.order, sc.sampled)
    check(sc)


def _parse(C, data: dict, states, n: int, sampled
           ) -> tuple[Measurement | None, EstimatorOptions]:
    mpath, epath = ("measurement",), ("estimator",)
    meas = C.table(data, mpath, MEASUREMENT_KEYS, ())
    est = C.table(data, epath, ESTIMATOR_KEYS, ())
    measurement = None
    if meas:
        for k in ("outputs", "noise"):
            if k not in meas:
                raise C.err(mpath, f"missing key {k!r} in [measurement]")
        raw = meas["outputs"]
        if not isinstance(raw, list) or not raw or not all(isinstance(o, str) for o in raw):
            raise C.err(mpath + ("outputs",), "must be a non-empty array of state names or "
                                              f"expressions of the states, e.g. "
                                              f"[{states[0]!r}]")
        exprs = {o: _output(C, o, mpath + ("outputs", j), states)
                 for j, o in enumerate(raw) if o not in states}
        if len(set(raw)) != len(raw):
            raise C.err(mpath + ("outputs",), "lists an output twice")
        m = len(raw)
        noise = C.numbers(meas["noise"], mpath + ("noise",), m, lo=0, lo_open=True)
        quant = (C.numbers(meas["quantisation"], mpath + ("quantisation",), m, lo=0)
                 if "quantisation" in meas else None)
        measurement = Measurement(tuple(raw), tuple(noise), None if quant is None
                                  else tuple(quant), exprs or None)
    kw: dict = {}
    if "type" in est:
        kw["type"] = C.string(est["type"], epath + ("type",), ESTIMATORS)
    for k, lo, open_ in (("q", 0, False), ("disturbance", 0, False), ("P0", 0, True),
                         ("bound", 0, True)):
        if k in est:
            kw[k] = tuple(C.numbers(est[k], epath + (k,), n, lo=lo, lo_open=open_))
    if "lumped" in est:
        kw["lumped"] = C.boolean(est["lumped"], epath + ("lumped",))
    if "lumped_rate" in est:
        kw["lumped_rate"] = C.number(est["lumped_rate"], epath + ("lumped_rate",), lo=0)
    if "epsilon" in est:
        kw["epsilon"] = C.number(est["epsilon"], epath + ("epsilon",), lo=0, lo_open=True)
    if "substeps" in est:
        kw["substeps"] = int(C.number(est["substeps"], epath + ("substeps",), lo=1,
                                      integer=True))
    options = EstimatorOptions(**kw)
    if (measurement is not None or options.active) and sampled is None:
        where = epath + ("type",) if options.active else mpath
        raise C.err(where, "an estimator and sensors run on the sampled controller: give "
                           "[simulation] sample_time")
    if est and not options.active and set(est) - {"type"}:
        raise C.err(epath, "settings of an estimator need type = \"ekf\" or \"high-gain\"")
    if options.active and measurement is None and sampled.noise is None:
        raise C.err(epath + ("type",), "an estimator needs the sensors' noise: give "
                                       "[measurement] (outputs, noise) or [simulation] noise")
    if measurement is not None and (np.any(np.asarray(sampled.noise or 0.0) > 0)
                                    or sampled.quantisation is not None):
        raise C.err(mpath, "[measurement] and [simulation] noise/quantisation both describe "
                           "the sensors: keep one (noise = 0 in [simulation] turns off a base "
                           "file's)")
    if measurement is not None and not options.active and measurement.expressions:
        j = measurement.outputs.index(measurement.expressions[0][0])
        raise C.err(mpath + ("outputs", j), "without an estimator the law reads the states "
                                            "themselves: an output that is an expression of "
                                            "them needs [estimator] type = \"ekf\"")
    if measurement is not None and not options.active and len(measurement.outputs) != n:
        missing = [s for s in states if s not in measurement.outputs]
        raise C.err(mpath + ("outputs",), f"without an estimator the law reads every state, "
                                          f"but {', '.join(missing)} is not measured; add it "
                                          f"or set [estimator] type = \"ekf\"")
    return measurement, options


def _output(C, text: str, path: tuple, states):
    """An output that is not a state name: an expression of the states (numbers, ``pi`` and
    the functions of expressions allowed), as a function of the state vector."""
    if NAME.match(text.strip()):
        raise C.err(path, f"{text!r} names no state; the states are {', '.join(states)} (or "
                          f"an expression of them, e.g. {states[0] + ' + ' + states[-1]!r})")
    expr = C.expression(text, path, tuple(states), "output")
    if not expr.names:
        raise C.err(path, f"{text!r} names no state and is no expression of the states; the "
                          f"states are {', '.join(states)}")

    def h(x, expr=expr):
        return expr(dict(zip(states, x, strict=True)))

    return h


def check(sc) -> None:
    """Refuse outputs from which the scenario's states are not observable (and a high-gain
    observer on other outputs than the first state), naming the field."""
    if not sc.estimator.active:
        return
    system = sc.system()
    meas = sc.measurement or _every_state(sc)
    try:
        check_observable(system, meas)
        if sc.estimator.type == "high-gain":
            build_estimator(system, meas, sc.sampled.Ts, sc.estimator)
    except ValueError as exc:
        path = ("measurement", "outputs") if sc.measurement else ("estimator", "type")
        raise sc.error(path, str(exc)) from None


def _every_state(sc) -> Measurement:
    std = np.broadcast_to(np.asarray(sc.sampled.noise, dtype=float), (sc.order,))
    q = (np.zeros(sc.order) if sc.sampled.quantisation is None
         else np.broadcast_to(np.asarray(sc.sampled.quantisation, dtype=float), (sc.order,)))
    return Measurement(tuple(sc.states), tuple(std.tolist()), tuple(q.tolist()))


def disturbance_bound(plant, t_final: float, points: int = 2001) -> np.ndarray:
    """The largest ``|d_i|`` of ``plant``'s disturbance at its initial state on ``points``
    times of ``[0, t_final]`` (what the scenario declares; the EKF's default ``Q``)."""
    F = plant.function()
    n = plant.system.n
    t = np.linspace(0.0, t_final, points)
    x0 = np.asarray(plant.x0, dtype=float)
    d = np.asarray(F.map(points)(t, np.repeat(x0[:, None], points, axis=1), 0.0,
                                 plant.params.pack())[2])
    return np.max(np.abs(d.reshape(n, points)), axis=1)


def stationary_sd(estimator, system, samples: int = 4000) -> np.ndarray:
    """The estimate's standard deviation per state once the EKF's covariance has settled:
    ``samples`` steps at the origin, the command 0, ``θ`` at the middle of its box, the
    readings at their prediction (the covariance does not depend on them)."""
    n, na = estimator.n, estimator.na
    theta = (np.asarray(system.theta_min) + np.asarray(system.theta_max)) / 2
    F = estimator.step
    x, P = np.zeros(na), estimator.P0.ravel(order="F")
    y = np.zeros(estimator.m)
    thd = nominal_theta_d(system)
    for k in range(samples):
        x, P, _, _ = F(x, P, y, k * estimator.Ts, 0.0, theta, thd)
    return np.sqrt(np.maximum(np.diag(np.asarray(P).reshape(na, na, order="F"))[:n], 0.0))


def disturbance_rate(plant, t_final: float, points: int = 2001) -> np.ndarray:
    """The largest ``|∂d_i/∂t|`` of ``plant``'s disturbance at its initial state on
    ``points`` times of ``[0, t_final]`` (CasADi AD; the default rate of the EKF's lumped
    input)."""
    F = plant.function()
    n = plant.system.n
    t, x, pp = ca.SX.sym("t"), ca.SX.sym("x", n), ca.SX.sym("pp", plant.params.size)
    rate = ca.Function("d_rate", [t, x, pp], [ca.jacobian(F(t, x, 0.0, pp)[2], t)])
    tt = np.linspace(0.0, t_final, points)
    x0 = np.asarray(plant.x0, dtype=float)
    r = np.asarray(rate.map(points)(tt, np.repeat(x0[:, None], points, axis=1),
                                    plant.params.pack()))
    return np.max(np.abs(r.reshape(n, points)), axis=1)


def run_settings(sc) -> tuple[Measurement | None, EstimatorOptions]:
    """The sensors and the estimator of a scenario's run: the EKF's ``disturbance`` filled
    from the plant's declared disturbance when the file does not give it."""
    est = sc.estimator
    if est.type == "ekf" and est.disturbance is None and est.q is None:
        est = dataclasses.replace(est, disturbance=tuple(
            disturbance_bound(sc.plant(), sc.t_final).tolist()))
    if est.type == "ekf" and est.lumped_rate is None:
        est = dataclasses.replace(est, lumped_rate=float(
            disturbance_rate(sc.plant(), sc.t_final)[-1]))
    return sc.measurement, est


def deadband_noise(sc):
    """The noise the automatic adaptation dead-band is sized for: with an EKF, the standard
    deviation of its estimate once settled (:func:`stationary_sd`); with a high-gain
    observer, the sensor's noise on the first state (none on the others); else the declared
    sensor noise (``None``: none)."""
    if not sc.estimator.active:
        return sc.sampled.noise if sc.sampled is not None else 0.0
    meas, est = run_settings(sc)
    meas = meas or _every_state(sc)
    if est.type == "high-gain":
        out = np.zeros(sc.order)
        out[0] = meas.noise[0]
        return tuple(out.tolist())
    system = sc.system()
    return tuple(stationary_sd(build_estimator(system, meas, sc.sampled.Ts, est),
                               system).tolist())
