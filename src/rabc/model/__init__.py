"""The model layer: the plant's structure and truth, and the pieces the design is built from.

Dead-zone (model, smooth inverse, Lemma 1 bound), smooth projection, ``δ(t)``, the reference,
the known structure :class:`StrictFeedbackSystem` and the true :class:`Plant` with its ODE.
Nothing here knows about controllers, simulation or files.
"""

from .deadzone import DeadZone, DeadZoneModel, lemma1_bound, omega_hat, phi_l, phi_r, smooth_inverse
from .delta import Delta
from .params import ParamLayout
from .plant import Plant, PlantDynamics
from .projection import project, projection_integral, smoothness_order
from .reference import Reference
from .system import StrictFeedbackSystem

__all__ = [
    "DeadZone",
    "DeadZoneModel",
    "Delta",
    "ParamLayout",
    "Plant",
    "PlantDynamics",
    "Reference",
    "StrictFeedbackSystem",
    "lemma1_bound",
    "omega_hat",
    "phi_l",
    "phi_r",
    "project",
    "projection_integral",
    "smooth_inverse",
    "smoothness_order",
]
