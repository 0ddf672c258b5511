"""The simulation layer: the closed loop, its settings, the compiled-code path, continuous and
sampled-data simulation, and the Result."""

from .closedloop import ClosedLoop, LoopSymbols
from .compiled import CompiledCodeWarning
from .continuous import simulate
from .metrics import Metrics, write_metrics_csv
from .native import NativeIntegratorWarning
from .options import SampledOptions, SimOptions
from .result import IntegratorStats, Result, Status

__all__ = ["ClosedLoop", "CompiledCodeWarning", "IntegratorStats", "LoopSymbols", "Metrics",
           "NativeIntegratorWarning", "Result", "SampledOptions", "SimOptions", "Status",
           "simulate", "write_metrics_csv"]
