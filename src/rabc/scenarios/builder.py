"""From a checked scenario to the objects a Python user would build.

Each function takes a :class:`~rabc.scenarios.schema.Scenario` and returns a model, design or
simulation object; a refusal raised while building is turned into a
:class:`~rabc.scenarios.locations.ScenarioError` at the key it concerns.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..design.registry import CONTROLLER_TYPES, controller_spec
from ..errors import ParameterError
from ..model.deadzone import DeadZone, DeadZoneModel
from ..model.plant import Plant
from ..model.reference import Reference
from ..model.system import StrictFeedbackSystem
from ..simulation.closedloop import ClosedLoop
from . import adaptation as _adaptation
from . import expr as _expr
from . import reference as _reference
from .defaults import derived_fields
from .specs import spec_info

__all__ = [
    "controller",
    "deadzone_model",
    "law",
    "loop",
    "plant",
    "reference",
    "system",
    "truth",
]


def deadzone_model(sc) -> DeadZoneModel:
    """The controller's dead-zone model; its known entries come from the file's values."""
    dz, box = sc.deadzone, _adaptation.deadzone_box(sc)
    if dz["model"] == "symmetric":
        return DeadZoneModel.symmetric(dz["mr"], **box)
    if dz["model"] == "known_slopes":
        return DeadZoneModel.known_slopes(dz["mr"], dz["ml"], **box)
    return DeadZoneModel.all_unknown(dz["m_min"], dz["m_max"], dz["b_max"])


def system(sc) -> StrictFeedbackSystem:
    """The known structure of the scenario's plant."""
    states, thetas, consts = sc.states, sc.theta, dict(sc.constants)

    def phi(x, t):  # the constants as written: the controller's nominal model
        env = {s: x[i] for i, s in enumerate(states)}
        env["t"] = t
        env.update(consts)
        return [[th.phi[i](env) for th in thetas] for i in range(len(states))]

    try:
        return StrictFeedbackSystem(
            n=sc.order, phi=phi,
            theta_min=[t.min for t in thetas], theta_max=[t.max for t in thetas],
            deadzone=deadzone_model(sc), state_names=states, theta_names=sc.theta_names,
            f=_terms(sc, sc.known, nominal=True), g=_terms(sc, sc.coupling, nominal=True),
            region=_region(sc))
    except _expr.ExpressionError as exc:
        raise sc.error(("plant", "theta"), exc.reason) from None
    except ValueError as exc:
        raise sc.build_error(exc, _MODEL_KEYS.get(getattr(exc, "name", ""), ("plant",))) \
            from None


#: where a refusal of the nominal model is placed in the file
_MODEL_KEYS = {"f": ("plant", "known"), "g": ("plant", "coupling"), "phi": ("plant", "theta")}


def _terms(sc, exprs, *, nominal: bool):
    """``f`` or ``g`` from ``[plant] known`` / ``coupling``: for the controller (``nominal``),
    a callable of ``(x, t)`` with the constants as written; for the plant, a callable of
    ``(x, t, c)`` with the run's constants, or ``None`` when no entry uses a constant (the
    truth is then the nominal model)."""
    if exprs is None:
        return None
    states = sc.states
    if nominal:
        consts = dict(sc.constants)

        def nominal_terms(x, t):
            return [e({**dict(zip(states, x, strict=True)), "t": t, **consts}) for e in exprs]

        return nominal_terms
    if not any(e.names & set(sc.constants) for e in exprs):
        return None

    def true_terms(x, t, c):
        return [e({**dict(zip(states, x, strict=True)), "t": t, **c}) for e in exprs]

    return true_terms


def _true_phi(sc):
    """The plant's regressors ``phi(x, t, c)`` with the run's constants, or ``None`` when no
    ``phi`` uses a constant (the truth is then the nominal model)."""
    states, thetas = sc.states, sc.theta
    if not any(e.names & set(sc.constants) for th in thetas for e in th.phi):
        return None

    def phi(x, t, c):
        env = {**dict(zip(states, x, strict=True)), "t": t, **c}
        return [[th.phi[i](env) for th in thetas] for i in range(len(states))]

    return phi


def _region(sc):
    """The operating region from ``[simulation] state_bound`` (``None`` when the file sets
    none)."""
    if "state_bound" not in sc.data.get("simulation", {}):
        return None
    sb = sc.options.state_bound
    given = sb if isinstance(sb, Mapping) else {f"x{i + 1}": sb for i in range(sc.order)}
    return [(-given[f"x{i + 1}"], given[f"x{i + 1}"]) if f"x{i + 1}" in given else None
            for i in range(sc.order)]


def plant(sc, sys_: StrictFeedbackSystem | None = None) -> Plant:
    """The true plant (simulation only)."""
    states, dist = sc.states, sc.disturbance

    def disturbance(x, t, c):
        env = {s: x[i] for i, s in enumerate(states)}
        env["t"] = t
        env.update(c)
        return [e(env) for e in dist]

    dz = sc.deadzone
    try:
        return Plant(system=sys_ or system(sc), theta=[t.true for t in sc.theta],
                     deadzone=DeadZone(dz["mr"], dz["ml"], dz["br"], dz["bl"]), x0=sc.x0,
                     disturbance=disturbance, constants=dict(sc.constants),
                     f=_terms(sc, sc.known, nominal=False),
                     g=_terms(sc, sc.coupling, nominal=False), phi=_true_phi(sc))
    except _expr.ExpressionError as exc:
        raise sc.error(("plant", "disturbance"), exc.reason) from None
    except ValueError as exc:
        raise sc.build_error(exc, _MODEL_KEYS.get(getattr(exc, "name", ""),
                                                  ("plant", "deadzone"))) from None


def reference(sc) -> Reference:
    """The reference ``y_d(t)``."""
    return _reference.build(sc)


def controller(sc):
    """The controller specification, ``controller_spec(type, **fields)``."""
    hints, _, _ = spec_info(CONTROLLER_TYPES[sc.controller_type])
    fields = {k: v for k, (v, _) in derived_fields(sc, hints).items()}  # unset, sized
    fields.update(sc.controller_fields)
    if sc.adaptation is not None or "adaptation" in hints:
        adaptation = _adaptation.spec(sc)
        if adaptation is not None:
            fields["adaptation"] = adaptation
    try:
        return controller_spec(sc.controller_type, **fields)
    except TypeError as exc:  # e.g. a field the type fixes itself, or a value of a wrong type
        raise sc.error(("controller",), f"type {sc.controller_type!r}: {exc}") from None
    except ValueError as exc:
        raise sc.build_error(exc, ("controller",)) from None


def law(sc, sys_: StrictFeedbackSystem | None = None):
    """The synthesised controller for the scenario's system."""
    try:
        return controller(sc).synthesize(sys_ or system(sc))
    except ValueError as exc:
        raise sc.build_error(exc, ("controller",)) from None


def loop(sc) -> ClosedLoop:
    """The closed loop: plant, controller and reference."""
    sys_ = system(sc)
    lw = law(sc, sys_)
    try:
        return ClosedLoop(plant(sc, sys_), lw, reference(sc))
    except ParameterError as exc:
        if exc.name in sc.constants:  # a constant named like a controller parameter
            raise sc.error(("plant", "constants", exc.name), str(exc)) from None
        raise sc.build_error(exc, ("plant",)) from None


def truth(sc) -> dict[str, float]:
    """True values of the estimated signals, for plots (``theta_hat[j]``, ``eta_hat[j]``)."""
    out = {f"theta_hat[{j}]": t.true for j, t in enumerate(sc.theta)}
    dz = sc.deadzone
    try:
        eta = deadzone_model(sc).eta_of(DeadZone(dz["mr"], dz["ml"], dz["br"], dz["bl"]))
    except ValueError:
        return out
    out.update({f"eta[{j}]": float(v) for j, v in enumerate(eta)})
    out.update({f"eta_hat[{j}]": float(v) for j, v in enumerate(eta)})
    return out
