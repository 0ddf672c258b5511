"""Scenario files: a plant, a reference, a controller and a simulation, in TOML, no Python.

A scenario is read by :mod:`tomllib`, checked key by key (:mod:`~rabc.scenarios.schema`), and
turned into the same objects a Python user would build (:mod:`~rabc.scenarios.builder`).
Expressions (regressors, disturbances, reference) go through the safe parser
:mod:`~rabc.scenarios.expr`. Every error is one line naming ``file:line:column``, the key and
what is allowed. The paper's examples and the shipped campaigns are package data here.

Examples
--------
>>> sc = load("example2")
>>> sc.name, sc.order, sc.theta_names
('example2', 2, ('sigma',))
>>> res = sc.simulate()                 # [simulation] of the file, then the certificate
>>> res.success, res.certificate.ok
(True, True)
"""

from .files import load, loads, packaged, packaged_names
from .locations import ScenarioError, format_path, parse_path
from .runner import ScenarioRunner, is_truth_field
from .schema import Scenario

__all__ = ["Scenario", "ScenarioError", "ScenarioRunner", "format_path", "is_truth_field",
           "load", "loads", "packaged", "packaged_names", "parse_path"]
