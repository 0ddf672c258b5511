"""rabc: robust adaptive backstepping control of strict-feedback systems with an unknown
input dead-zone (Deng, Yao and Ma, J. Franklin Inst., 2015).

One symbolic closed loop, many numeric runs::

    >>> from rabc.paper import example2
    >>> res = example2.loop("rabc").simulate(t_final=5.0)
    >>> res.success
    True
"""

from .certificate import Certificate, certify
from .closedloop import ClosedLoop
from .deadzone import DeadZone, DeadZoneModel, lemma1_bound, omega_hat, phi_l, phi_r, smooth_inverse
from .delta import Delta
from .design import ABC, RABC, RABC1, GainCondition, GainConditionWarning, gain_condition
from .law import ControllerLaw
from .projection import project
from .reference import Reference
from .result import Result, write_metrics_csv
from .simulate import simulate
from .system import Plant, StrictFeedbackSystem

__version__ = "0.1.0"

__all__ = [
    "ABC",
    "Certificate",
    "ClosedLoop",
    "ControllerLaw",
    "DeadZone",
    "DeadZoneModel",
    "Delta",
    "GainCondition",
    "GainConditionWarning",
    "Plant",
    "RABC",
    "RABC1",
    "Reference",
    "Result",
    "StrictFeedbackSystem",
    "certify",
    "gain_condition",
    "lemma1_bound",
    "omega_hat",
    "phi_l",
    "phi_r",
    "project",
    "simulate",
    "smooth_inverse",
    "write_metrics_csv",
]
