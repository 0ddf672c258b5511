"""Gain tuning over uncertain plants (CMA-ES), and which uncertainty drives a metric (Sobol).

The plant draws are a scenario's ``[campaign.parameters]``; the runs go through the campaign
backends (a local pool, or a Dask cluster) into a resumable store. Needs the ``tune`` extra
(``pip install "rabc[tune]"``: cma, SALib, tomlkit).
"""

from .definition import Constraint, Parameter, TuneDef, aggregate, tune_def
from .optimizer import Candidate, TuneResult, run_tune
from .report import at_bounds, tuned_scenario_text, write_tune_report

__all__ = ["Candidate", "Constraint", "Parameter", "TuneDef", "TuneResult", "aggregate",
           "at_bounds", "run_tune", "tune_def", "tuned_scenario_text", "write_tune_report"]
