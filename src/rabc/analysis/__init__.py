"""The analysis layer: checks of a finished run (the Lyapunov certificate of Theorem 1)."""

from .certificate import INTEGRATOR_SAFETY, ROUNDING_TOLERANCE, Certificate, certify
from .outcome import Outcome, certified

__all__ = ["INTEGRATOR_SAFETY", "ROUNDING_TOLERANCE", "Certificate", "Outcome", "certified",
           "certify"]
