"""What holds for one run: the integration, the couplings' signs along it (a check shown only
when one crosses zero, :mod:`rabc.analysis.couplings`), the gain condition (53), the
certificate, and the health warnings (:mod:`rabc.analysis.health`; they never fail a run).

The command line prints a run's verdict as one line and sets its exit status from it; a report
or a campaign summary can list the same checks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..design.law import ControllerLaw, design_label
from ..simulation.metrics import metric_values
from ..simulation.options import SampledOptions
from ..simulation.result import Result
from .couplings import CouplingCrossing, coupling_crossing
from .health import HealthWarning, health_warnings, motion_warnings
from .outcome import Outcome

__all__ = ["FAILS", "HOLDS", "NOT_APPLICABLE", "NOT_CHECKED", "WARNS", "RunCheck", "Verdict",
           "verdict"]

HOLDS, FAILS, NOT_APPLICABLE, NOT_CHECKED = "holds", "FAILS", "does not apply", "not checked"
#: The outcome of the health check when it has warnings (a run with warnings is still ok).
WARNS = "warns"


@dataclass(frozen=True)
class RunCheck:
    """One check of a run: its name, its outcome (:data:`HOLDS`, :data:`FAILS`,
    :data:`NOT_APPLICABLE`, :data:`NOT_CHECKED` or :data:`WARNS`) and the numbers behind it."""

    name: str
    outcome: str
    detail: str = ""
    word: str = ""
    """How the outcome reads after the name (default: the outcome itself)."""

    def __str__(self) -> str:
        return (f"{self.name} {self.word or self.outcome}"
                + (f" ({self.detail})" if self.detail else ""))


@dataclass(frozen=True)
class Verdict:
    """The checks of one run, in order: integration, gain condition (53), certificate, and
    the health warnings when there are any (:attr:`warnings`)."""

    checks: tuple[RunCheck, ...]
    warnings: tuple[HealthWarning, ...] = ()

    @property
    def ok(self) -> bool:
        """No check failed (checks that do not apply, or were not made, do not count)."""
        return all(c.outcome != FAILS for c in self.checks)

    @property
    def failed(self) -> list[str]:
        return [c.name for c in self.checks if c.outcome == FAILS]

    def line(self) -> str:
        """The checks as one line, ``; ``-separated."""
        return "; ".join(map(str, self.checks))


def _integration(result: Result, crossing: CouplingCrossing | None = None) -> RunCheck:
    st = result.stats
    if st.samples:
        count = f"{st.samples} samples of Ts = {result.options.Ts:g} s"
        if st.nsteps:
            count += f", {st.nsteps} plant steps"
    else:
        count = f"{st.nsteps} steps"
    if result.success:
        return RunCheck("integration", HOLDS, count, word="ok")
    why = result.message if crossing is None else (
        f"at t = {result.time[-1]:.4g} s, where the coupling g{crossing.index + 1} crosses zero")
    return RunCheck("integration", FAILS, f"{why}; {count}", word="STOPPED EARLY")


def _couplings(crossing: CouplingCrossing) -> RunCheck:
    return RunCheck("couplings", FAILS, str(crossing))


def _gains(result: Result, law: ControllerLaw) -> RunCheck:
    name = "gain condition (53)"
    gc = law.gain_condition(result.params)
    if gc is None:
        return RunCheck(name, NOT_APPLICABLE, f"not part of {design_label(law.name)}'s design")
    if gc.ok:
        return RunCheck(name, HOLDS, f"λ_min(Λ) = {gc.lambda_min:.4g}")
    return RunCheck(name, FAILS, gc.message().split(": ", 1)[1])


def _certificate(outcome: Outcome, law: ControllerLaw,
                 crossing: CouplingCrossing | None = None) -> RunCheck:
    spec = law.certificate
    name = f"certificate ({spec.theorem if spec is not None else 'Theorem 1'})"
    result, cert = outcome.result, outcome.certificate
    est = (result.extra or {}).get("estimation")
    if est:
        kind = "an EKF" if est["kind"] == "ekf" else "a high-gain observer"
        return RunCheck(name, NOT_APPLICABLE, f"Theorem 1 assumes the controller reads the "
                        f"exact state; this law reads {kind}'s estimate from "
                        f"{', '.join(est['outputs'])}, and the certificate does not cover such a "
                        f"loop (see the estimation error and the mean NIS instead)")
    if isinstance(result.options, SampledOptions) and cert is None:
        return RunCheck(name, NOT_APPLICABLE, "Theorem 1 is about the continuous-time loop; this "
                                           "is a sampled-data run")
    if not law.certificate_applies:
        return RunCheck(name, NOT_APPLICABLE, law.certificate_reason or
                     f"Theorem 1 does not cover {design_label(law.name)}")
    if cert is None:
        return RunCheck(name, NOT_CHECKED, "call rabc.certify(loop, result)" if result.success
                     else "the run did not finish")
    where = (f"worst margin of (57) {cert.worst_margin:.3g} at t = {cert.worst_time:.4g} s"
             if np.isfinite(cert.worst_margin) else "")
    if cert.ok:
        return RunCheck(name, HOLDS, f"{where}; growth used of (58) {cert.peak_growth_58:.3g}")
    why = list(cert.bound_failures)
    if not result.success:
        why.append("the run did not finish")
    if crossing is not None:  # every bound divides by the couplings
        why.append(f"assumption violated: the coupling g{crossing.index + 1} crosses zero "
                   f"(t = {crossing.time:.4g} s)")
    elif cert.violations:  # the gain condition has a check of its own
        why.append("assumptions violated: " + "; ".join(
            "the gain condition (53)" if v.startswith("gain condition (53)") else v
            for v in cert.violations))
    return RunCheck(name, FAILS, "; ".join(why))


def _health(warnings: tuple[HealthWarning, ...]) -> RunCheck:
    return RunCheck("health", WARNS, "; ".join(map(str, warnings)), word="WARNING")


def verdict(outcome: Outcome, law: ControllerLaw) -> Verdict:
    """The verdict of ``outcome``: a run of a loop with controller ``law``, and its
    certificate (if it was checked).

    Examples
    --------
    >>> import rabc
    >>> from rabc.study import example2
    >>> loop = example2.loop("rabc")
    >>> res = rabc.simulate(loop, 2.0)
    >>> v = verdict(rabc.Outcome(res), loop.law)
    >>> [c.outcome for c in v.checks][:3]
    ['holds', 'holds', 'not checked']
    >>> [w.kind for w in v.warnings]  # in its first seconds θ̂ sits below its box [0, 10]
    ['pinned_estimate']
    >>> verdict(rabc.Outcome(res, rabc.certify(loop, res)), loop.law).ok
    True
    >>> sat = rabc.simulate_sampled(loop, 2.0, Ts=1e-2, saturation=1.0)
    >>> v = verdict(rabc.Outcome(sat), loop.law)
    >>> v.ok, [w.kind for w in v.warnings]  # |v| <= 1 inside the dead-zone [-3, 5]: no input
    (True, ['saturation', 'pinned_estimate', 'no_input'])
    """
    res = outcome.result
    crossing = coupling_crossing(res, law.system)
    checks = ((_integration(res, crossing),) + ((_couplings(crossing),) if crossing else ())
              + (_gains(res, law), _certificate(outcome, law, crossing)))
    warnings: tuple[HealthWarning, ...] = ()
    if res.time.size > 1:  # the signals' runaway and no-input warnings, with their onset
        motion = motion_warnings(res.signals, res.time)
        kinds = {w.kind for w in motion}
        warnings = tuple(w for w in health_warnings(metric_values(res))
                         if w.kind not in kinds) + motion
    return Verdict(checks + ((_health(warnings),) if warnings else ()), warnings)
