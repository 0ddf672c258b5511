"""The deploy layer: the controller as engineers run it on a board or in another tool.

The stepping controller (:class:`ControllerRuntime`), the C99 export (:func:`export_c`, its
templates as package data) and the python-control adapter (:func:`to_nlsys`).
"""

from .codegen import CFLAGS, export_c
from .pycontrol import to_nlsys
from .runtime import ControllerRuntime

__all__ = ["CFLAGS", "ControllerRuntime", "export_c", "to_nlsys"]
