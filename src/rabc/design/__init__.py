"""The design layer: controller synthesis, its structured description and its discretisation.

:class:`RABC` and its :func:`ABC` / :func:`RABC1` variants, the baselines :class:`RAC` and
:class:`AVSC`, the command-filtered :class:`CFRABC`, the gain condition (53), the
:class:`CertificateSpec` of a certifiable design, the :class:`ControllerLaw` every later
layer reads, and the one-sample step of :mod:`rabc.design.discrete`.
"""

from .avsc import AVSC
from .cfrabc import CFRABC
from .contract import CertificateSpec
from .discrete import METHODS, Discretisation, guard_bounds, step_function
from .gains import GainCondition, GainConditionWarning, gain_condition
from .law import Block, ControllerLaw, Layout
from .rabc import ABC, RABC, RABC1
from .rac import RAC
from .registry import CONTROLLER_TYPES, controller_spec, controller_type

__all__ = [
    "ABC",
    "AVSC",
    "CFRABC",
    "CONTROLLER_TYPES",
    "METHODS",
    "RABC",
    "RABC1",
    "RAC",
    "Block",
    "CertificateSpec",
    "ControllerLaw",
    "Discretisation",
    "GainCondition",
    "GainConditionWarning",
    "Layout",
    "controller_spec",
    "controller_type",
    "gain_condition",
    "guard_bounds",
    "step_function",
]
