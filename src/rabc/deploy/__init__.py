"""The deploy layer: the controller as engineers run it on a board or in another tool.

The stepping controller (:class:`ControllerRuntime`), the C99 export (:func:`export_c`, its
templates as package data), the FMI 2.0 co-simulation FMU (:func:`export_fmu`) and the
python-control adapter (:func:`to_nlsys`).
"""

from .checks import ExportCheckWarning
from .codegen import CFLAGS, export_c
from .fmu import export_fmu
from .pycontrol import to_nlsys
from .runtime import ControllerRuntime

__all__ = ["CFLAGS", "ControllerRuntime", "ExportCheckWarning", "export_c", "export_fmu",
           "to_nlsys"]
