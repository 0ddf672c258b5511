"""The annotations shared by the numeric and symbolic code: an expression, and numeric values
by name."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TypeAlias

import casadi as ca
import numpy as np

__all__ = ["Expr", "ParamValues"]

#: A value the model's functions take and return alike: a CasADi expression (``SX``, ``MX``),
#: a CasADi or NumPy array, or a number.
Expr: TypeAlias = ca.SX | ca.MX | ca.DM | np.ndarray | float

#: Numeric values by name (a parameter's value is a number or one number per element):
#: ``{"theta": [3.0], "br": 5.0}``. A mapping of values, not a record.
ParamValues: TypeAlias = Mapping[str, float | Sequence[float] | np.ndarray]
