"""The analysis layer: checks of a finished run (the Lyapunov certificate of Theorem 1, the
user's acceptance criteria)."""

from .acceptance import Acceptance, AcceptanceResult, Criterion, wilson_interval
from .certificate import INTEGRATOR_SAFETY, ROUNDING_TOLERANCE, Certificate, certify
from .outcome import Outcome, certified

__all__ = ["INTEGRATOR_SAFETY", "ROUNDING_TOLERANCE", "Acceptance", "AcceptanceResult",
           "Certificate", "Criterion", "Outcome", "certified", "certify", "wilson_interval"]
