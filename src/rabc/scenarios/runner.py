"""One scenario's loop, built once, run with other numeric values (campaigns, tuning)."""

from __future__ import annotations

import re
from collections.abc import Mapping

import numpy as np

from ..analysis.certificate import prepare
from ..analysis.outcome import Outcome, certified
from ..errors import InputTypeError, ParameterError
from ..simulation.metrics import METRIC_NAMES, metric_values
from ..simulation.sampled import prepare_sampled, simulate_sampled
from . import measurement as _measurement
from .locations import parse_path

__all__ = ["ScenarioRunner", "check_acceptance_metrics", "is_truth_field"]

_TRUTH = re.compile(r"plant\.(x0\[\d+\]|theta\.[A-Za-z_][A-Za-z0-9_]*\.true|"
                    r"deadzone\.(mr|ml|br|bl)|constants\.[A-Za-z_][A-Za-z0-9_]*)\Z")


def is_truth_field(path: str) -> bool:
    """Whether a dotted path is a true plant value (the controller never sees it).

    >>> is_truth_field("plant.deadzone.br"), is_truth_field("controller.k[0]")
    (True, False)
    """
    return bool(_TRUTH.match(path))


class ScenarioRunner:
    """A scenario's closed loop, built once, run with other numeric values.

    Runs that change only true plant values (``plant.theta.*.true``, ``plant.deadzone.mr …``,
    ``plant.constants.*``, ``plant.x0``) are pure inputs of the built loop. Runs that change what
    the controller knows (its gains, rates, boxes, initial estimates, δ(t), the θ box) re-derive
    the controller's numeric inputs from its specification; the symbolic loop is never rebuilt.

    Parameters
    ----------
    scenario : Scenario
    loop : ClosedLoop, optional
        The scenario's loop, if it is built already (default: built here).
    options : SimOptions, optional
        Settings of every continuous-time run (default: the scenario's ``[simulation]``).
    certificate : bool
        Check Theorem 1 on every continuous-time run (:func:`rabc.certify`; on by default).
    sampled : SampledOptions or None or "scenario"
        Run sampled-data with these settings; ``None`` runs the continuous-time loop; the
        default is the scenario's own (its ``sample_time``, noise, … in ``[simulation]``).

    Examples
    --------
    >>> from rabc.scenarios import load
    >>> run = ScenarioRunner(load("example2"))
    >>> r = run.run({"plant.deadzone.br": 4.0}, t_final=2.0)
    >>> r.success, r.result.params["br"], r.certificate.ok
    (True, [4.0], True)
    """

    def __init__(self, scenario, *, loop=None, options=None, certificate: bool = True,
                 sampled="scenario") -> None:
        self.scenario = scenario
        self.loop = scenario.loop() if loop is None else loop
        self.options = scenario.options if options is None else options
        self.certificate = bool(certificate)
        self.sampled = scenario.sampled if isinstance(sampled, str) else sampled
        if self.sampled is not None and options is not None:
            self.sampled = self.sampled.replace(compiled=self.options.compiled)
        self._sensors = ({} if self.sampled is None else
                         dict(zip(("measurement", "estimator"),
                                  _measurement.run_settings(scenario), strict=True)))
        law = self.loop.law
        self._layout = (list(law.params.names), dict(law.params.sizes), law.n_states)

    def prepare(self) -> ScenarioRunner:
        """Compile (or load) the loop's and the certificate's code now, before the first run."""
        if self.sampled is not None:
            prepare_sampled(self.loop, self.sampled, **self._sensors)
            return self
        self.loop.library(self.options.compiled)
        if self.certificate:
            prepare(self.loop, self.options.compiled)
        return self

    def inputs(self, values: Mapping[str, float] | None = None) -> dict:
        """``params``, ``x0`` and ``xi0`` of :meth:`ClosedLoop.simulate` for ``values``.

        True plant values go straight to the loop's inputs (which check their ranges); any
        other field makes a checked copy of the scenario and re-derives the controller's
        inputs from its specification.
        """
        if values and all(is_truth_field(k) for k in values):
            return self._truth_inputs(values)
        sc = self.scenario.with_values(values) if values else self.scenario
        dz = sc.deadzone
        params: dict[str, object] = {"theta": [t.true for t in sc.theta], "mr": dz["mr"],
                                     "ml": dz["ml"], "br": dz["br"], "bl": dz["bl"],
                                     **sc.constants}
        xi0 = None
        if values and not all(is_truth_field(k) for k in values):
            law = sc.law()
            layout = (list(law.params.names), dict(law.params.sizes), law.n_states)
            if layout != self._layout:
                raise ParameterError(next(iter(values)),
                                     "these values change the controller's structure (its "
                                     "parameters or states); they cannot share one built loop")
            params.update({k: v.tolist() for k, v in law.params.defaults.items()})
            xi0 = law.xi0
        return {"params": params, "x0": sc.x0, "xi0": xi0}

    def _truth_inputs(self, values: Mapping[str, float]) -> dict:
        sc = self.scenario
        dz = sc.deadzone
        theta = [t.true for t in sc.theta]
        params: dict[str, object] = {"mr": dz["mr"], "ml": dz["ml"], "br": dz["br"],
                                     "bl": dz["bl"], **sc.constants}
        x0 = list(sc.x0)
        keys = {}  # input name -> the dotted key that set it
        for key, val in values.items():
            if isinstance(val, bool) or not isinstance(val, (int, float, np.number)):
                raise InputTypeError(f"{key} must be set to a number, got {val!r}")
            path = parse_path(key)
            if path[1] == "theta":
                theta[sc.theta_names.index(path[2])] = float(val)
                keys["theta"] = key
            elif path[1] == "x0":
                x0[path[2]] = float(val)
            else:  # plant.deadzone.<mr|ml|br|bl>, plant.constants.<name>
                params[path[2]] = float(val)
                keys[path[2]] = key
        params["theta"] = theta
        try:  # the loop's inputs check every range (mr > 0, br >= 0, bl <= 0, finite values)
            self.loop.pack(params)
        except ParameterError as exc:
            base = exc.name.split("[")[0]
            key = keys.get(base, exc.name)
            reason = str(exc)[len(exc.name):].strip() if str(exc).startswith(exc.name) \
                else str(exc)
            raise ParameterError(key, f"{key}: {reason}") from None
        return {"params": params, "x0": x0, "xi0": None}

    def run(self, values: Mapping[str, float] | None = None, *, t_final: float | None = None,
            seed: int | None = None, **overrides) -> Outcome:
        """Simulate with ``values`` (dotted path -> number), certified unless turned off.

        A sampled-data runner uses ``seed`` for the measurement noise (default: its
        options'); ``overrides`` change settings of the run's options. A sampled-data run
        has no certificate.
        """
        inp = self.inputs(values) if values else {}
        t_final = self.scenario.t_final if t_final is None else t_final
        if self.sampled is not None:
            o = self.sampled.replace(**overrides, **({} if seed is None else {"seed": seed}))
            return Outcome(simulate_sampled(self.loop, t_final, options=o, **self._sensors,
                                            **inp))
        res = self.loop.simulate(t_final, options=self.options.replace(**overrides), **inp)
        return certified(self.loop, res, self.certificate)


def check_acceptance_metrics(scenario, loop=None) -> None:
    """Refuse an ``[acceptance]`` criterion on an estimate or a parameter the scenario's
    controller does not have (``at_bound_share[theta_hat[3]]`` of a law with one estimate), at
    its key, naming the metrics there are. Which estimates a law has shows in a run: where a
    criterion names one, a run of two output steps of ``loop`` (built here when not given)
    tells (nothing is written)."""
    acc = scenario.acceptance
    if not acc or all(c.metric in METRIC_NAMES for c in acc.criteria):
        return
    dt = scenario.options.dt
    res = ScenarioRunner(scenario, loop=loop, certificate=False, sampled=None).run(
        t_final=min(scenario.t_final, 2 * dt))
    names = list(metric_values(res.result))
    bad = acc.unknown(names)
    if bad:
        raise scenario.error(("acceptance", bad[0].metric),
                             f"{bad[0].metric!r} is not a metric of this controller's runs; "
                             f"they have {', '.join(names)}")
