"""One scenario's loop, built once, run with other numeric values (campaigns, tuning)."""

from __future__ import annotations

import re
from collections.abc import Mapping

from ..analysis.certificate import certify
from ..errors import ParameterError
from ..simulation.result import Result

__all__ = ["ScenarioRunner", "is_truth_field"]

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
    options : SimOptions, optional
        Settings of every run (default: the scenario's ``[simulation]``).
    certificate : bool
        Check Theorem 1 on every run (:func:`rabc.certify`; on by default).

    Examples
    --------
    >>> from rabc.scenarios import load
    >>> run = ScenarioRunner(load("example2"))
    >>> r = run.run({"plant.deadzone.br": 4.0}, t_final=2.0)
    >>> r.success, r.params["br"], r.certificate.ok
    (True, [4.0], True)
    """

    def __init__(self, scenario, *, options=None, certificate: bool = True) -> None:
        self.scenario = scenario
        self.loop = scenario.loop()
        self.options = scenario.options if options is None else options
        self.certificate = bool(certificate)
        law = self.loop.law
        self._layout = (list(law.params.names), dict(law.params.sizes), law.n_states)

    def inputs(self, values: Mapping[str, float] | None = None) -> dict:
        """``params``, ``x0`` and ``xi0`` of :meth:`ClosedLoop.simulate` for ``values``."""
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

    def run(self, values: Mapping[str, float] | None = None, *, t_final: float | None = None,
            **overrides) -> Result:
        """Simulate with ``values`` (dotted path -> number), certified unless turned off.

        ``overrides`` change settings of :attr:`options` for this run.
        """
        inp = self.inputs(values)
        t_final = self.scenario.t_final if t_final is None else t_final
        res = self.loop.simulate(t_final, options=self.options.replace(**overrides), **inp)
        if self.certificate and res.time.size > 1:
            certify(self.loop, res)
        return res
