"""The analysis layer: checks of a finished run (the Lyapunov certificate of Theorem 1)."""

from .certificate import INTEGRATOR_SAFETY, ROUNDING_TOLERANCE, Certificate, certify

__all__ = ["INTEGRATOR_SAFETY", "ROUNDING_TOLERANCE", "Certificate", "certify"]
