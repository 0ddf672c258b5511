"""Adaptation gains a tune leaves alone: those of parameters the plant does not excite.

The adaptation rate of an unknown parameter (``Γ`` of ``θ``, ``M`` of the dead-zone's ``η``)
only matters through what the run carries of that parameter. When the nominal run (the file's
own values, continuous time) gives it an excitation below
:data:`~rabc.simulation.metrics.EXCITATION_MIN` (:mod:`rabc.simulation.metrics`), moving its
rate changes the objective by chance only; the tune keeps it at the file's value and says so.
"""

from __future__ import annotations

from collections.abc import Mapping

from ..scenarios import ScenarioRunner
from ..simulation.metrics import EXCITATION_MIN, metric_values
from .definition import TuneDef

__all__ = ["rate_parameters", "unexcited_gains"]


def rate_parameters(law, theta_names) -> Mapping[str, list[str]]:
    """The controller fields that are adaptation rates of unknown parameters, each with the
    parameters it drives: ``controller.<rate>`` (every entry) and ``controller.<rate>[j]``.

    Examples
    --------
    >>> from rabc.study import example2
    >>> law = example2.loop("rabc").law
    >>> rate_parameters(law, law.system.theta_names)["controller.M"]
    ['eta[0]', 'eta[1]']
    """
    out: dict[str, list[str]] = {}
    for b in law.states:
        if b.rate is None or b.estimate not in ("theta_hat", "eta_hat"):
            continue
        names = [theta_names[j] if b.estimate == "theta_hat" else f"eta[{j}]"
                 for j in range(b.size)]
        out[f"controller.{b.rate}"] = names
        for j, nm in enumerate(names):
            out[f"controller.{b.rate}[{j}]"] = [nm]
    return out


def unexcited_gains(td: TuneDef, runner: ScenarioRunner,
                    values: Mapping[str, float]) -> Mapping[str, str]:
    """The tuned fields of ``td`` whose every parameter the nominal run with ``values`` (the
    baseline) does not excite, each with the reason in the user's terms.

    ``runner`` runs the nominal plant (``sampled=None``); nothing is run when no tuned field is
    an adaptation rate of an unknown parameter.
    """
    law = runner.loop.law
    rates = rate_parameters(law, law.system.theta_names)
    tuned = {p.path: rates[p.path] for p in td.parameters if p.path in rates}
    if not tuned:
        return {}
    res = runner.run(values).result
    if not res.success:
        return {}
    vals = metric_values(res)
    out = {}
    for path, names in tuned.items():
        x = {nm: vals.get(f"excitation[{nm}]", float("nan")) for nm in names}
        if all(v < EXCITATION_MIN for v in x.values()):
            out[path] = ("not tuned: " + ", ".join(f"{nm} has excitation {v:.2g}"
                                                    for nm, v in x.items())
                         + f" on the nominal plant (below {EXCITATION_MIN:g}), too little to "
                           "identify, so its adaptation rate stays at the file's value")
    return out
