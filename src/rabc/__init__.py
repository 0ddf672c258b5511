"""rabc: robust adaptive backstepping control of strict-feedback systems with an unknown
input dead-zone (Deng, Yao and Ma, J. Franklin Inst., 2015).

One symbolic closed loop, many numeric runs::

    >>> import rabc
    >>> from rabc.study import example2
    >>> loop = example2.loop("rabc")
    >>> res = rabc.simulate(loop, 5.0)
    >>> res.success, rabc.certify(loop, res).ok
    (True, True)

The package is layered; each layer uses only the ones before it: ``plots`` (figures),
``model`` (dead-zone, projection, δ(t), reference, system, plant), ``design`` (controllers and
their laws), ``simulation`` (closed loop, options, compiled code, runs, Result), ``analysis``
(the certificate), ``scenarios`` (TOML files), ``campaign`` (Monte-Carlo), ``deploy``
(stepping controller, C export, python-control), ``study`` (the paper's examples and report).
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("rabc")
except PackageNotFoundError:  # a source tree that is not installed
    __version__ = "0+unknown"

from .analysis import Acceptance, Certificate, Criterion, Outcome, certify, wilson_interval
from .campaign import run_campaign
from .deploy import ControllerRuntime, export_c, export_fmu, to_nlsys
from .design import (
    ABC,
    AVSC,
    CFRABC,
    RABC,
    RABC1,
    RAC,
    ControllerLaw,
    Discretisation,
    GainCondition,
    GainConditionWarning,
    gain_condition,
    step_function,
)
from .errors import InputError, InputTypeError, ParameterError, RabcError
from .estimation import Estimator, EstimatorOptions, Measurement, build_estimator
from .model import (
    DeadZone,
    DeadZoneModel,
    Delta,
    Plant,
    Reference,
    StrictFeedbackSystem,
    lemma1_bound,
    omega_hat,
    phi_l,
    phi_r,
    project,
    smooth_inverse,
)
from .scenarios import Scenario, ScenarioError
from .scenarios import load as load_scenario
from .simulation import (
    ClosedLoop,
    CompiledCodeWarning,
    IntegratorStats,
    Metrics,
    NativeIntegratorWarning,
    Result,
    SampledOptions,
    SimOptions,
    Status,
    simulate,
    write_metrics_csv,
)
from .simulation.sampled import simulate_sampled
from .simulation.sweep import ts_sweep

__all__ = [
    "ABC",
    "AVSC",
    "CFRABC",
    "RABC",
    "RABC1",
    "RAC",
    "Acceptance",
    "Certificate",
    "ClosedLoop",
    "CompiledCodeWarning",
    "ControllerLaw",
    "ControllerRuntime",
    "Criterion",
    "DeadZone",
    "DeadZoneModel",
    "Delta",
    "Discretisation",
    "Estimator",
    "EstimatorOptions",
    "GainCondition",
    "GainConditionWarning",
    "InputError",
    "InputTypeError",
    "IntegratorStats",
    "Measurement",
    "Metrics",
    "NativeIntegratorWarning",
    "Outcome",
    "ParameterError",
    "Plant",
    "RabcError",
    "Reference",
    "Result",
    "SampledOptions",
    "Scenario",
    "ScenarioError",
    "SimOptions",
    "Status",
    "StrictFeedbackSystem",
    "build_estimator",
    "certify",
    "export_c",
    "export_fmu",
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
    "step_function",
    "to_nlsys",
    "ts_sweep",
    "wilson_interval",
    "write_metrics_csv",
]
