"""Named numeric inputs of a built loop: one flat vector, addressed by name."""

from __future__ import annotations

from collections.abc import Mapping, MutableMapping
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from .. import _validate as V
from ..errors import InputError, ParameterError
from .values import ParamValues

__all__ = ["ParamLayout"]


@dataclass
class ParamLayout:
    """An ordered set of named vector parameters and their default values.

    Each entry gets a slice of one flat vector, so that a built CasADi Function takes every
    numeric value as an input and can be re-run with other values without rebuilding.

    Examples
    --------
    >>> lay = ParamLayout()
    >>> lay.add("k", [200.0, 20.0])
    >>> lay.add("eps", 0.1)
    >>> lay.pack({"eps": 0.5}).tolist()
    [200.0, 20.0, 0.5]
    """

    names: list[str] = field(default_factory=list)
    sizes: MutableMapping[str, int] = field(default_factory=dict)
    defaults: MutableMapping[str, np.ndarray] = field(default_factory=dict)
    checks: MutableMapping[str, str] = field(default_factory=dict)

    def add(self, name: str, default, check: str = "real") -> None:
        """Declare ``name`` with a default value; ``check`` is ``real``, ``positive``,
        ``nonnegative`` or ``nonpositive``."""
        if name in self.sizes:
            raise InputError(f"parameter {name!r} declared twice")
        value = np.atleast_1d(np.asarray(default, dtype=float)).ravel()
        self.names.append(name)
        self.sizes[name] = value.size
        self.checks[name] = check
        self.defaults[name] = self._checked(name, value)

    @property
    def size(self) -> int:
        return sum(self.sizes.values())

    def offset(self, name: str) -> int:
        off = 0
        for nm in self.names:
            if nm == name:
                return off
            off += self.sizes[nm]
        raise KeyError(name)

    def _checked(self, name: str, value) -> np.ndarray:
        size = self.sizes[name]
        if size == 1 and np.size(value) == 1:
            scalar = {"real": V.real, "positive": V.positive, "nonnegative": V.nonnegative,
                      "nonpositive": V.nonpositive}[self.checks[name]]
            return np.array([scalar(name, np.asarray(value, dtype=float).ravel()[0])])
        check = {"real": V.vector, "positive": V.positive_vector,
                 "nonnegative": V.nonnegative_vector,
                 "nonpositive": V.nonpositive_vector}[self.checks[name]]
        return check(name, value, size)

    def pack(self, values: ParamValues | None = None) -> np.ndarray:
        """The flat vector: defaults, overridden by ``values`` (validated by name)."""
        values = dict(values or {})
        unknown = sorted(set(values) - set(self.sizes))
        if unknown:
            raise ParameterError(
                unknown[0],
                f"unknown parameter(s) {', '.join(unknown)}; known: {', '.join(self.names)}")
        parts = [self._checked(nm, values[nm]) if nm in values else self.defaults[nm]
                 for nm in self.names]
        return np.concatenate(parts) if parts else np.zeros(0)

    def unpack(self, flat: np.ndarray) -> Mapping[str, np.ndarray]:
        """Split a flat vector into a name → array dict."""
        flat = np.asarray(flat, dtype=float).ravel()
        out, off = {}, 0
        for nm in self.names:
            out[nm] = flat[off:off + self.sizes[nm]].copy()
            off += self.sizes[nm]
        return out

    def slice(self, name: str) -> slice:
        """Where ``name`` lies in the flat vector."""
        off = self.offset(name)
        return slice(off, off + self.sizes[name])

    @classmethod
    def concat(cls, *layouts: ParamLayout) -> ParamLayout:
        """One layout holding the entries of several, in order (names must not repeat).

        >>> a, b = ParamLayout(), ParamLayout()
        >>> a.add("theta", [3.0]); b.add("k", [200.0, 20.0])
        >>> ParamLayout.concat(a, b).pack({"k": [1.0, 2.0]}).tolist()
        [3.0, 1.0, 2.0]
        """
        out = cls()
        for lay in layouts:
            for nm in lay.names:
                if nm in out.sizes:
                    raise InputError(f"parameter {nm!r} appears in two layouts")
                out.names.append(nm)
                out.sizes[nm] = lay.sizes[nm]
                out.checks[nm] = lay.checks[nm]
                out.defaults[nm] = lay.defaults[nm]
        return out

    def split(self, sym: ca.MX | ca.SX) -> Mapping[str, list[ca.MX | ca.SX]]:
        """Split a symbolic flat vector into name → list of scalar entries."""
        out, off = {}, 0
        for nm in self.names:
            out[nm] = [sym[off + k] for k in range(self.sizes[nm])]
            off += self.sizes[nm]
        return out
