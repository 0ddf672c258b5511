"""The scenario format: a checked :class:`Scenario` from merged TOML data.

A scenario holds a plant, a reference, a controller of any registered type, the simulation
settings and optional metric windows, acceptance criteria, sensors and a campaign. Every key
is checked when the scenario is made; a refusal is one ``ScenarioError`` line naming
``file:line:column``. The Python objects come from :mod:`rabc.scenarios.builder`.

The format (see ``docs/tutorial-scenario.md``)::

    name = "example2"
    [plant]
    order = 2
    states = ["x1", "x2"]          # optional, default x1 ... xn
    x0 = [0.0, 0.0]                # optional, default zeros
    disturbance = ["0", "d_amp * sin(t)"]      # d_i: states, t and constants
    constants = { d_amp = 0.5 }    # inputs of the built loop: campaigns vary them
    known = ["0", "0"]             # optional f_i: the known part of each ẋ_i (default "0")
    coupling = ["1", "1"]          # optional g_i: coefficient of x_{i+1}, last: of u (default "1")
    [plant.theta.sigma]            # one table per unknown parameter, in order
    true = 3.0
    min = 0.0
    max = 10.0
    phi = ["0", "-x2"]             # its regressor entry in step 1 ... n
    [plant.deadzone]
    mr = 1.0
    ml = 1.0
    br = 5.0
    bl = -3.0
    model = "known_slopes"         # symmetric | known_slopes | all_unknown
    [reference]
    expression = "atan(sin(t)) * (1 - exp(-0.01*t^3))"
    # or a set-point: steps = [[0, 0.0], [10, 0.52]], rate = 0.02, accel = 0.005, wrap = "pi"
    [controller]
    type = "rabc"                  # any registered controller type
    k = [200.0, 20.0]              # ... the fields of its specification
    delta = { a3 = 5000.0, a1 = 1.0, a2 = 1.0 }
    [simulation]
    t_final = 80.0                 # optional: dt, rtol, atol, max_steps, state_bound, timeout
    [metrics]
    windows = [[50.0, 80.0]]       # max |e| over these time windows, in metrics.csv
    [acceptance]                   # optional: the user's limits on the metrics of a run
    max_abs_error = { max = 2e-4, window = [50, 80] }
"""

from __future__ import annotations

import copy
import difflib
import hashlib
import json
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..analysis.acceptance import parse_acceptance
from ..design.cost import order_problem
from ..design.registry import CONTROLLER_TYPES, controller_type
from ..errors import InputTypeError, ParameterError
from ..model.delta import Delta
from ..simulation.metrics import check_windows
from ..simulation.options import PLANT_INTEGRATORS, SampledOptions, SimOptions
from . import adaptation as _adaptation
from . import builder
from . import expr as _expr
from . import measurement as _measurement
from . import reference as _reference
from .boxes import check_boxes
from .deadzone import parse_deadzone
from .initial import check_initial_values
from .locations import (
    Checker,
    Locator,
    ScenarioError,
    Source,
    format_path,
    get,
    isnum,
    kind,
    one_line,
    parse_path,
    show,
)
from .positions import Positions
from .runner import ScenarioRunner
from .sizes import check_run_size
from .specs import accepts, expect, spec_info
from .strict import model_terms, stepwise

__all__ = ["SIMULATION_KEYS", "TOP_KEYS", "Scenario"]

TOP_KEYS = ("name", "description", "base", "plant", "reference", "controller", "simulation",
            "metrics", "acceptance", "campaign", "tune", "measurement", "estimator")
PLANT_KEYS = ("order", "states", "x0", "disturbance", "constants", "known", "coupling",
              "theta", "deadzone")
THETA_KEYS = ("true", "min", "max", "phi")
#: Keys of ``[simulation]`` besides ``t_final``: the fields of :class:`SimOptions` a file sets
SIMULATION_KEYS = ("t_final", "dt", "rtol", "atol", "max_steps", "state_bound",
                   "timeout")
#: ``[simulation]`` keys of a sampled-data run (a digital controller on the continuous plant)
SAMPLED_KEYS = ("sample_time", "method", "noise", "quantisation", "saturation", "rate_limit",
                "inverse_width", "delay", "noise_seed", "plant_integrator")
#: plant inputs of a built loop that a constant may not be named after
_RESERVED = {"t", "theta", "mr", "ml", "br", "bl"}
_FILE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]{0,99}\Z")


def _safe_name(file: str) -> str:
    stem = re.sub(r"[^A-Za-z0-9_.-]", "_", Path(file).stem).lstrip(".")
    return stem[:100] or "scenario"


@dataclass(frozen=True)
class _Theta:
    name: str
    true: float
    min: float
    max: float
    phi: tuple[_expr.Expression, ...]


class Scenario:
    """A checked scenario: build its system, plant, reference, controller and loop.

    Use :func:`load` (a file or a shipped name) or :func:`loads` (TOML text). A scenario is
    immutable; :meth:`with_values` returns a copy with some numeric fields changed (checked
    again), which is how campaigns draw their runs.

    Attributes
    ----------
    name : str
    order : int
        ``n``.
    states : tuple of str
    theta_names : tuple of str
    controller_type : str
    t_final : float
    options : SimOptions
        The settings of ``[simulation]`` (the defaults of :class:`SimOptions` where the file
        sets none).
    windows : tuple of (float, float)
        The time windows of ``[metrics]``: ``max |e|`` over each is a column of the metrics.
    acceptance : Acceptance
        The criteria of ``[acceptance]`` (:mod:`rabc.analysis.acceptance`; empty, and false,
        when the file has none).
    data : dict
        The merged TOML data (read only).
    """

    def __init__(self, data: dict, where: Locator, *, nominal: bool = True) -> None:
        self.data = data
        self._where = where
        self._check = Checker(where)
        self._nominal = nominal
        self._parse()

    def __reduce__(self):  # pickled as its data and source texts (for worker processes)
        texts = [(s.name, s.text) for s in self._where.sources]
        return (_rebuild, (self.data, texts, self._nominal))

    # -- parsing ---------------------------------------------------------------------------
    def _parse(self) -> None:
        C, d = self._check, self.data
        C.keys(d, (), TOP_KEYS)
        self.name = C.string(d.get("name", _safe_name(self._where.sources[0].name)), ("name",))
        if not _FILE_NAME.match(self.name):
            raise C.err(("name",), f"must be 1 to 100 letters, digits, '-', '_' or '.', not "
                                   f"starting with '.' (it names the output folder), got "
                                   f"{show(self.name)}")
        self.description = C.string(d.get("description", ""), ("description",))
        self._parse_plant()
        self.reference_spec = _reference.parse(C, d)
        self.reference_expr = self.reference_spec["expression"]  # None for a set-point
        check_initial_values(self)
        self._parse_controller()
        self._parse_simulation()
        _measurement.parse(C, d, self)  # .measurement, .estimator
        check_boxes(self)
        met = C.table(d, ("metrics",), ("windows",))
        self.windows = self._windows(met.get("windows", []), ("metrics", "windows"))
        self.acceptance = parse_acceptance(C, d.get("acceptance"), self.t_final)
        camp = d.get("campaign")
        if camp is not None and not isinstance(camp, dict):
            raise C.err(("campaign",), f"must be a table, got {kind(camp)}")
        self.campaign = camp
        tune = d.get("tune")
        if tune is not None and not isinstance(tune, dict):
            raise C.err(("tune",), f"must be a table, got {kind(tune)}")
        self.tune = tune

    def _parse_simulation(self) -> None:
        C = self._check
        sim = C.table(self.data, ("simulation",), SIMULATION_KEYS + SAMPLED_KEYS,
                      ("t_final",))
        self.t_final = C.number(sim["t_final"], ("simulation", "t_final"), lo=0, lo_open=True)
        values = {}
        for k in ("dt", "rtol", "atol", "timeout"):
            if k in sim:
                values[k] = C.number(sim[k], ("simulation", k), lo=0, lo_open=True)
        if "state_bound" in sim:
            values["state_bound"] = self._state_bound(sim["state_bound"])
        if "max_steps" in sim:
            values["max_steps"] = int(C.number(sim["max_steps"], ("simulation", "max_steps"),
                                               lo=1, integer=True))
        self.options = SimOptions(**values)
        self.sampled = self._sampled(sim)
        check_run_size(self)  # the grid, its memory, x0 within state_bound

    def _sampled(self, sim: dict) -> SampledOptions | None:
        """The sampled-data settings of ``[simulation]`` (``None`` for a continuous run)."""
        C, path = self._check, ("simulation",)
        given = [k for k in SAMPLED_KEYS if k in sim]
        if "sample_time" not in sim:
            if given:
                raise C.err(path + (given[0],), "needs sample_time (a sampled-data run)")
            return None
        n = self.order
        Ts = C.number(sim["sample_time"], path + ("sample_time",), lo=0, lo_open=True)
        v: dict = {"Ts": Ts}
        if "method" in sim:
            v["method"] = C.string(sim["method"], path + ("method",), ("euler", "rk4"))
        if "plant_integrator" in sim:
            v["plant_integrator"] = C.string(sim["plant_integrator"],
                                             path + ("plant_integrator",), PLANT_INTEGRATORS)
        for k, lo, open_ in (("noise", 0, False), ("quantisation", 0, True)):
            if k in sim:
                vals = C.numbers(sim[k], path + (k,), n, lo=lo, lo_open=open_)
                v[k] = vals[0] if len(set(vals)) == 1 else tuple(vals)
        for k in ("saturation", "rate_limit", "inverse_width"):
            if k in sim:
                v[k] = C.number(sim[k], path + (k,), lo=0, lo_open=k != "inverse_width")
        if "delay" in sim:
            v["delay"] = C.boolean(sim["delay"], path + ("delay",))
        if "noise_seed" in sim:
            v["seed"] = int(C.number(sim["noise_seed"], path + ("noise_seed",), lo=0,
                                     integer=True))
        ratio = self.t_final / Ts
        if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
            raise C.err(path + ("sample_time",), f"must divide t_final = {self.t_final:g}, "
                                                 f"got {Ts:g}")
        return SampledOptions(**v, compiled=self.options.compiled, timeout=self.options.timeout)

    def _state_bound(self, raw) -> float | dict[str, float]:
        """A number for every state, or a table naming plant states (``{ q = 3.2 }``)."""
        C, path = self._check, ("simulation", "state_bound")
        if not isinstance(raw, dict):
            return C.number(raw, path, lo=0, lo_open=True)
        out = {}
        for k, v in raw.items():
            if k not in self.states:
                raise C.err(path + (k,), f"is not a state of the plant (the states are "
                                         f"{', '.join(self.states)})")
            out[f"x{self.states.index(k) + 1}"] = C.number(v, path + (k,), lo=0, lo_open=True)
        return out

    def _windows(self, raw, path: tuple) -> tuple[tuple[float, float], ...]:
        C = self._check
        if not isinstance(raw, list):
            raise C.err(path, f"must be an array of [t0, t1] pairs, got {kind(raw)}")
        pairs = [C.numbers(w, path + (i,), 2, scalar_ok=False) for i, w in enumerate(raw)]
        try:
            return check_windows(pairs)
        except ParameterError as exc:
            raise C.err(path, str(exc)) from None

    def _parse_plant(self) -> None:
        C, d = self._check, self.data
        pl = C.table(d, ("plant",), PLANT_KEYS, ("order", "theta", "deadzone"))
        n = int(C.number(pl["order"], ("plant", "order"), lo=1, integer=True))
        if (why := order_problem(n)) is not None:
            raise C.err(("plant", "order"), why)
        self.order = n
        if "states" in pl:
            st = pl["states"]
            if not isinstance(st, list):
                raise C.err(("plant", "states"), f"must be an array of names, got {kind(st)}")
            if len(st) != n:
                raise C.err(("plant", "states"), f"must have order = {n} names, got {len(st)}")
            states = [C.name(s, ("plant", "states", i), "state name") for i, s in enumerate(st)]
            dup = sorted({s for s in states if states.count(s) > 1})
            if dup:
                raise C.err(("plant", "states"), f"state name {dup[0]!r} appears twice")
        else:
            states = [f"x{i + 1}" for i in range(n)]
        self.states = tuple(states)
        self.x0 = (C.numbers(pl["x0"], ("plant", "x0"), n, scalar_ok=False) if "x0" in pl
                   else [0.0] * n)

        consts = pl.get("constants", {})
        if not isinstance(consts, dict):
            raise C.err(("plant", "constants"), f"must be a table of name = number, got "
                                                f"{kind(consts)}")
        self.constants = {}
        for k, v in consts.items():
            path = ("plant", "constants", k)
            C.name(k, path, "constant")
            if k in self.states or k in _RESERVED:
                raise C.err(path, f"constant {k!r} clashes with a state or a plant input "
                                  f"({', '.join(sorted(_RESERVED))})")
            self.constants[k] = C.number(v, path)

        th = pl["theta"]
        if not isinstance(th, dict) or not th:
            raise C.err(("plant", "theta"), "must hold one table per unknown parameter, e.g. "
                                            "[plant.theta.a] with true, min, max and phi")
        thetas = []
        for nm, t in th.items():
            path = ("plant", "theta", nm)
            C.name(nm, path, "parameter name")
            if not isinstance(t, dict):
                raise C.err(path, f"must be a table with true, min, max and phi, got {kind(t)}")
            C.keys(t, path, THETA_KEYS)
            for k in THETA_KEYS:
                if k not in t:
                    raise C.err(path, f"missing key {k!r} in [{format_path(path)}]")
            lo = C.number(t["min"], path + ("min",))
            hi = C.number(t["max"], path + ("max",))
            if lo > hi:
                raise C.err(path + ("min",), f"min = {lo:g} exceeds max = {hi:g}")
            true = C.number(t["true"], path + ("true",))
            phi = t["phi"]
            if isnum(phi) or isinstance(phi, str):
                phi = [phi] if n == 1 else phi
            if not isinstance(phi, list) or len(phi) != n:
                got = f"{len(phi)} entries" if isinstance(phi, list) else kind(phi)
                raise C.err(path + ("phi",), f"must be an array of order = {n} expressions "
                                             f"(its regressor entry in each step), got {got}")
            rows = [stepwise(C, e, path + ("phi", i), i, states, ("t", *self.constants),
                             f"regressor φ_{i + 1}", last_sees_all=False)
                    for i, e in enumerate(phi)]
            thetas.append(_Theta(nm, true, lo, hi, tuple(rows)))
        self.theta = tuple(thetas)
        self.theta_names = tuple(t.name for t in thetas)

        dist = pl.get("disturbance", ["0"] * n)
        if not isinstance(dist, list) or len(dist) != n:
            got = f"{len(dist)} entries" if isinstance(dist, list) else kind(dist)
            raise C.err(("plant", "disturbance"), f"must be an array of order = {n} "
                                                  f"expressions d_1 ... d_{n}, got {got}")
        names = (*states, "t", *self.constants)
        self.disturbance = tuple(C.expression(e, ("plant", "disturbance", i), names,
                                              f"disturbance d_{i + 1}")
                                 for i, e in enumerate(dist))
        self.known = model_terms(C, pl, "known", "f", "known dynamics", states, self.constants)
        self.coupling = model_terms(C, pl, "coupling", "g", "coupling", states, self.constants)
        self._parse_deadzone()

    def _parse_deadzone(self) -> None:
        self.deadzone = parse_deadzone(self._check, self.data, self._nominal)

    def _parse_controller(self) -> None:
        C, d = self._check, self.data
        path = ("controller",)
        ctl = d.get("controller")
        if ctl is None:
            raise C.err((), "missing table [controller]")
        if not isinstance(ctl, dict):
            raise C.err(path, f"must be a table, got {kind(ctl)}")
        if "type" not in ctl:
            raise C.err(path, f"missing key 'type' in [controller] (one of "
                              f"{', '.join(CONTROLLER_TYPES)})")
        ctype = controller_type(C.string(ctl["type"], path + ("type",)))  # any spelling
        if ctype is None:
            C.string(ctl["type"], path + ("type",), tuple(CONTROLLER_TYPES))  # the refusal
        hints, valid, required = spec_info(CONTROLLER_TYPES[ctype])
        fields = {}
        if valid is not None:
            C.keys(ctl, path, ["type", *valid])
            for k in required:
                if k not in ctl:
                    raise C.err(path, f"missing key {k!r} in [controller] (required by "
                                      f"type {ctype!r})")
        self.adaptation = _adaptation.parse(C, ctl, self.order, self.deadzone)
        for k, v in ctl.items():
            if k in ("type", "adaptation"):
                continue
            fields[k] = self._field(v, path + (k,), accepts(hints[k]) if k in hints else {"any"})
        self.controller_type = ctype
        self.controller_fields = fields

    def _field(self, v, path, acc: set[str]):
        C = self._check
        anyok = "any" in acc
        if isinstance(v, bool):
            if "bool" in acc or anyok:
                return v
            raise C.err(path, f"must be {expect(acc)}, got a boolean")
        if isnum(v):
            if acc & {"number", "vector"} or anyok:
                return C.number(v, path)
            raise C.err(path, f"must be {expect(acc)}, got {kind(v)}")
        if isinstance(v, str):
            if "str" in acc or anyok:
                return v
            raise C.err(path, f"must be {expect(acc)}, got a string {show(v)}")
        if isinstance(v, dict):
            if acc & {"delta", "deltas"} or anyok:
                return self._delta(v, path)
            raise C.err(path, f"must be {expect(acc)}, got a table")
        if isinstance(v, list):
            if v and all(isinstance(x, dict) for x in v) and ("deltas" in acc or anyok):
                return [self._delta(x, path + (i,)) for i, x in enumerate(v)]
            if "vector" in acc or anyok:
                return C.numbers(v, path, scalar_ok=False)
            raise C.err(path, f"must be {expect(acc)}, got an array")
        raise C.err(path, f"must be {expect(acc)}, got {kind(v)}")

    def _delta(self, v: dict, path):
        C = self._check
        C.keys(v, path, ("a3", "a1", "a2"))
        vals = {k: C.number(v[k], path + (k,), lo=0, lo_open=True) for k in ("a3", "a1", "a2")
                if k in v}
        if "a3" not in vals:
            raise C.err(path, "missing key 'a3' of δ(t) = a3 / (a1 t² + a2)")
        return Delta(**vals)

    # -- building (see rabc.scenarios.builder) ----------------------------------------------
    def build_error(self, exc: Exception, default: tuple) -> ScenarioError:
        """A refusal raised while building, placed at the key of the parameter it names."""
        msg = one_line(str(exc))
        name = getattr(exc, "name", "")
        base = re.match(r"[A-Za-z_][A-Za-z0-9_]*", name or "")
        word = base.group(0) if base else ""
        if word in self.controller_fields:
            return self._where.error(("controller", word), msg)
        if word.startswith("delta") and "delta" in self.controller_fields:
            return self._where.error(("controller", "delta"), msg)
        if word in ("theta", "theta_min", "theta_max"):
            return self._where.error(("plant", "theta"), msg)
        if word == "reference":
            return self._where.error(("reference", "expression"), msg)
        return self._where.error(default, msg)

    def deadzone_model(self):
        """The controller's :class:`~rabc.model.deadzone.DeadZoneModel` (known entries from
        the file)."""
        return builder.deadzone_model(self)

    def system(self):
        """The known structure: a :class:`~rabc.model.system.StrictFeedbackSystem`."""
        return builder.system(self)

    def plant(self, system=None):
        """The true plant: a :class:`~rabc.model.plant.Plant` (simulation only)."""
        return builder.plant(self, system)

    def reference(self):
        """The reference: a :class:`~rabc.model.reference.Reference`."""
        return builder.reference(self)

    def controller(self):
        """The controller specification (``controller_spec(type, **fields)``)."""
        return builder.controller(self)

    def law(self, system=None):
        """The synthesised :class:`~rabc.design.law.ControllerLaw` for this scenario's system."""
        return builder.law(self, system)

    def loop(self):
        """One :class:`~rabc.simulation.closedloop.ClosedLoop`: plant, controller, reference."""
        return builder.loop(self)

    def simulate(self, loop=None, *, certificate: bool = True, continuous: bool = False,
                 **overrides):
        """Build the loop (unless given), run ``[simulation]`` and check Theorem 1 on it: an
        :class:`~rabc.analysis.outcome.Outcome` (the Result and its certificate).

        A sampled-data scenario (``sample_time`` in ``[simulation]``) runs sampled, and no
        certificate applies; ``continuous=True`` runs its continuous-time loop instead.
        ``overrides`` change settings of the run's options (``dt=0.05``, …);
        ``certificate=False`` skips :func:`rabc.certify`. The same as
        :meth:`ScenarioRunner.run <rabc.scenarios.runner.ScenarioRunner.run>` with no values.
        """
        sampled = None if continuous else "scenario"
        return ScenarioRunner(self, loop=loop, certificate=certificate,
                              sampled=sampled).run(**overrides)

    def truth(self) -> dict[str, float]:
        """True values of the estimated signals, for plots (``theta_hat[j]``, ``eta_hat[j]``)."""
        return builder.truth(self)

    # -- numeric fields --------------------------------------------------------------------
    def numeric_fields(self) -> dict[str, float]:
        """Every numeric field a campaign may draw, by dotted path, with its value here.

        Fields of ``[simulation]`` and ``plant.order`` are not in it: they change the
        integrator or the structure.
        """
        out: dict[str, float] = {}

        def walk(v, path):
            if isnum(v):
                out[format_path(path)] = float(v)
            elif isinstance(v, list):
                for i, x in enumerate(v):
                    walk(x, path + (i,))
            elif isinstance(v, dict):
                for k, x in v.items():
                    walk(x, path + (k,))

        for sec in ("plant", "controller"):
            walk(self.data.get(sec, {}), (sec,))
        out.pop("plant.order", None)
        return out

    def with_values(self, values: Mapping[str, float]) -> Scenario:
        """A copy with numeric fields set by dotted path (``"plant.deadzone.br"``), checked.

        Dead-zone entries the controller treats as known keep the values of this scenario in
        the controller's model: a drawn slope changes the plant only.
        """
        data = copy.deepcopy(self.data)
        fields = self.numeric_fields()
        for key, val in values.items():
            if key not in fields:
                raise ParameterError(key, self.unknown_field(key, fields))
            path = parse_path(key)
            if isinstance(val, bool) or not isinstance(val, (int, float, np.number)):
                raise InputTypeError(f"{key} must be set to a number, got {val!r}")
            get(data, path[:-1])[path[-1]] = float(val)
        return Scenario(data, self._where, nominal=False)

    @property
    def checker(self) -> Checker:
        """The value checks bound to this scenario's file locations (for extensions such as
        ``[campaign]`` and ``[tune]``)."""
        return self._check

    @property
    def sources(self) -> list[str]:
        """The names of the files this scenario was read from (the file first, then bases)."""
        return [src.name for src in self._where.sources]

    @property
    def text(self) -> str:
        """The text of the file this scenario was read from (without its bases)."""
        return self._where.sources[0].text

    def unknown_field(self, key: str, fields: Mapping[str, float] | None = None) -> str:
        """Why ``key`` is not a numeric field that can be set (for error messages)."""
        fields = self.numeric_fields() if fields is None else fields
        try:
            path = parse_path(key)
        except ValueError as exc:
            return str(exc)
        if path[:1] == ("simulation",) or key == "plant.order":
            return (f"{key} cannot be drawn: it changes the integrator or the structure of "
                    "the loop; run separate campaigns instead")
        value = get(self.data, path[:-1] + (path[-1],)) if not isinstance(path[-1], int) \
            else None
        if isinstance(path[-1], int) and isnum(get(self.data, path[:-1])):
            return (f"{format_path(path[:-1])} is a single number, not an array; draw it as "
                    f"{format_path(path[:-1])}")
        if isinstance(value, list):
            return f"{key} is an array; draw one entry, e.g. {key}[0]"
        best = difflib.get_close_matches(key, list(fields), n=1, cutoff=0.6)
        hint = f"; did you mean {best[0]!r}?" if best else ""
        return (f"{key} is not a numeric field set in the scenario (only fields the file sets "
                f"can be drawn){hint}")

    def with_timeout(self, timeout: float | None) -> Scenario:
        """A copy whose runs stop after ``timeout`` s of wall time (``None``: this one)."""
        data = copy.deepcopy(self.data)
        data["simulation"]["timeout"] = timeout
        return self if timeout is None else Scenario(data, self._where, nominal=self._nominal)

    def with_t_final(self, t_final: float | None) -> Scenario:
        """A copy that runs to ``t_final`` instead of ``[simulation] t_final`` (``None``: this
        one), checked again: a sample time must still divide it."""
        if t_final is None:
            return self
        data = copy.deepcopy(self.data)
        data["simulation"]["t_final"] = t_final
        return Scenario(data, self._where, nominal=self._nominal)

    def fingerprint(self) -> str:
        """SHA-256 of the merged data (without ``name``, ``description``, ``[tune]`` and the
        ``timeout``, which change no result): what makes results differ."""
        d = {k: v for k, v in self.data.items() if k not in ("name", "description", "tune")}
        d["simulation"] = {k: v for k, v in d.get("simulation", {}).items() if k != "timeout"}
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()

    def where(self, path: Sequence) -> str:
        """``file:line:col`` of a key path."""
        return self._where.at(path)

    def error(self, path: Sequence, reason: str) -> ScenarioError:
        """A :class:`ScenarioError` located at ``path``."""
        return self._where.error(path, reason)

    def __repr__(self) -> str:
        return (f"Scenario({self.name!r}: order {self.order}, θ = {list(self.theta_names)}, "
                f"controller {self.controller_type})")


def _rebuild(data: dict, texts: list, nominal: bool) -> Scenario:
    where = Locator([Source(name, text, Positions(text)) for name, text in texts])
    return Scenario(data, where, nominal=nominal)
