"""rabc: robust adaptive backstepping control of strict-feedback systems with an unknown
input dead-zone (Deng, Yao and Ma, J. Franklin Inst., 2015).

One symbolic closed loop, many numeric runs::

    >>> from rabc.paper import example2
    >>> res = example2.loop("rabc").simulate(t_final=5.0)
    >>> res.success
    True
"""

from .campaign import run_campaign
from .certificate import Certificate, certify
from .closedloop import ClosedLoop
from .codegen import export_c
from .controllers.avsc import AVSC
from .controllers.rac import RAC
from .deadzone import DeadZone, DeadZoneModel, lemma1_bound, omega_hat, phi_l, phi_r, smooth_inverse
from .delta import Delta
from .design import ABC, RABC, RABC1, GainCondition, GainConditionWarning, gain_condition
from .law import ControllerLaw
from .projection import project
from .reference import Reference
from .pycontrol import to_nlsys
from .result import Result, write_metrics_csv
from .runtime import ControllerRuntime
from .sampled import simulate_sampled, ts_sweep
from .scenario import Scenario, ScenarioError
from .scenario import load as load_scenario
from .simulate import simulate
from .system import Plant, StrictFeedbackSystem

__version__ = "0.1.0"

__all__ = [
    "ABC",
    "AVSC",
    "Certificate",
    "ClosedLoop",
    "ControllerLaw",
    "ControllerRuntime",
    "DeadZone",
    "DeadZoneModel",
    "Delta",
    "GainCondition",
    "GainConditionWarning",
    "Plant",
    "RAC",
    "RABC",
    "RABC1",
    "Reference",
    "Result",
    "Scenario",
    "ScenarioError",
    "StrictFeedbackSystem",
    "certify",
    "export_c",
    "gain_condition",
    "lemma1_bound",
    "load_scenario",
    "omega_hat",
    "phi_l",
    "phi_r",
    "project",
    "run_campaign",
    "simulate",
    "simulate_sampled",
    "smooth_inverse",
    "to_nlsys",
    "ts_sweep",
    "write_metrics_csv",
]
