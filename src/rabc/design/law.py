"""A synthesised controller: one CasADi Function and a structured description of its parts.

Every simulation, stepping controller, certificate and C export reads a controller through
:class:`ControllerLaw`: its Function ``(t, x, xi, r, p) -> (v, xi_dot, signals)``, the
:class:`Layout` of its state ``xi`` and of its ``signals`` (named :class:`Block` s of
consecutive entries), and the :class:`~rabc.model.params.ParamLayout` of ``p``. A state block
says which estimate it drives, which parameter is its adaptation rate and which parameters bound
its projection set, so that tools never parse entry names.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from ..errors import InputError
from ..model.params import ParamLayout
from ..model.system import StrictFeedbackSystem
from ..model.values import ParamValues
from .contract import CertificateSpec
from .gains import GainCondition, gain_condition

__all__ = ["Block", "ControllerLaw", "Layout", "design_label"]


def design_label(name: str) -> str:
    """A law's name (an identifier, :attr:`ControllerLaw.name`) as users read it.

    >>> design_label("cf_rabc"), design_label("rabc1")
    ('CF-RABC', 'RABC1')
    """
    return name.upper().replace("_", "-")


@dataclass(frozen=True)
class Block:
    """A named block of consecutive entries of the controller state or of its signals.

    Attributes
    ----------
    name : str
        The block's name (``"z"``, ``"vartheta"``, ``"theta_hat"``, …).
    names : tuple of str
        The name of each entry, as results, CSV columns and plots show it.
    offset : int
        Index of the first entry (set by :class:`Layout`).
    estimate : str, optional
        For a raw adaptation state: the signal block holding its estimate (``"theta_hat"``
        for ``vartheta``; the estimate is the projection of the raw state).
    rate : str, optional
        For an adaptation state: the parameter holding its rate (``"Gamma"``, ``"gamma"``,
        ``"M"``).
    box : tuple of three str, optional
        For a projected adaptation state: the parameters ``(min, max, width)`` of its
        projection; the estimate stays in ``[min - width, max + width]``.
    """

    name: str
    names: tuple[str, ...]
    offset: int = 0
    estimate: str | None = None
    rate: str | None = None
    box: tuple[str, str, str] | None = None

    @classmethod
    def indexed(cls, name: str, size: int, **kw) -> Block:
        """Entries ``name[0] … name[size-1]``."""
        return cls(name, tuple(f"{name}[{j}]" for j in range(size)), **kw)

    @classmethod
    def numbered(cls, name: str, size: int, **kw) -> Block:
        """Entries ``name1 … name<size>`` (the paper's 1-based step numbers)."""
        return cls(name, tuple(f"{name}{i + 1}" for i in range(size)), **kw)

    @classmethod
    def scalar(cls, name: str, **kw) -> Block:
        """One entry named ``name``."""
        return cls(name, (name,), **kw)

    @property
    def size(self) -> int:
        return len(self.names)

    @property
    def slice(self) -> slice:
        return slice(self.offset, self.offset + self.size)

    @property
    def indices(self) -> range:
        return range(self.offset, self.offset + self.size)


class Layout(Sequence):
    """An ordered set of :class:`Block` s laid end to end in one vector.

    Examples
    --------
    >>> lay = Layout([Block.numbered("z", 2), Block.scalar("u_d")])
    >>> lay.names, lay["u_d"].offset, lay.index("z", 1)
    (['z1', 'z2', 'u_d'], 2, 1)
    """

    def __init__(self, blocks: Sequence[Block] = ()) -> None:
        out, off = [], 0
        for b in blocks:
            if any(b.name == o.name for o in out):
                raise InputError(f"block {b.name!r} appears twice")
            out.append(replace(b, offset=off))
            off += b.size
        self._blocks = tuple(out)
        self._by_name = {b.name: b for b in out}

    def __getitem__(self, key):  # a block by name, or by position
        if isinstance(key, str):
            try:
                return self._by_name[key]
            except KeyError:
                raise KeyError(f"no block {key!r}; blocks: {', '.join(self._by_name)}") from None
        return self._blocks[key]

    def __len__(self) -> int:
        return len(self._blocks)

    def __iter__(self) -> Iterator[Block]:
        return iter(self._blocks)

    def __contains__(self, name: object) -> bool:
        return name in self._by_name

    @property
    def names(self) -> list[str]:
        return [nm for b in self._blocks for nm in b.names]

    @property
    def size(self) -> int:
        return sum(b.size for b in self._blocks)

    def index(self, block: str, k: int = 0) -> int:
        """Position of entry ``k`` of ``block`` in the vector."""
        b = self[block]
        if not 0 <= k < b.size:
            raise IndexError(f"block {block!r} has {b.size} entries, no entry {k}")
        return b.offset + k

    def __repr__(self) -> str:
        return "Layout(" + ", ".join(f"{b.name}[{b.size}]" for b in self._blocks) + ")"


@dataclass
class ControllerLaw:
    """The symbolic controller that every simulation, stepping object and C export shares.

    ``function(t, x, xi, r, p) -> (v, xi_dot, signals)`` where ``x`` is the measured state
    (``n``), ``xi`` the controller state, ``r = [y_d, y_d', …, y_d^(n)]`` and ``p`` the flat
    parameter vector of :attr:`params`.

    Attributes
    ----------
    name : str
        ``"rabc"``, ``"abc"``, ``"rabc1"``, ``"rac"``, ``"avsc"``, …
    system : StrictFeedbackSystem
        The known structure it was synthesised for.
    function : casadi.Function
    states : Layout
        The blocks of ``xi`` (raw adaptation states and their rates, estimates and boxes).
    signals : Layout
        The blocks of ``signals`` (errors ``z``, virtual controls, estimates, regressors, …).
    xi0 : ndarray
        Default initial controller state (the initial estimates).
    params : ParamLayout
        Names, sizes and defaults of ``p``.
    certificate_applies : bool
        Whether the design's Lyapunov certificate covers this controller.
    certificate_reason : str
        Why it does not, when it does not.
    has_gain_condition : bool
        Whether the gain condition (53) on ``k`` and ``c`` is part of the design.
    spec : object
        The specification it was synthesised from.
    certificate : CertificateSpec, optional
        The pieces of the design's Lyapunov inequality, which :func:`rabc.certify` evaluates
        (``None`` for designs without one).
    init : casadi.Function, optional
        ``(t, x, xi, r, p) -> xi``: the controller state to start from at ``(t, x)``, from
        one that holds the initial estimates (CF-RABC: its command filters started on the
        law's virtual controls). ``None``: the state is taken as given.

    Examples
    --------
    >>> from rabc.study import example2
    >>> law = example2.rabc().synthesize(example2.system())
    >>> [(b.name, b.size, b.rate) for b in law.states]
    [('vartheta', 1, 'Gamma'), ('kappa', 2, 'gamma'), ('eta', 2, 'M')]
    >>> law.signals["z"].names
    ('z1', 'z2')
    """

    name: str
    system: StrictFeedbackSystem
    function: ca.Function
    states: Layout
    signals: Layout
    xi0: np.ndarray
    params: ParamLayout
    certificate_applies: bool = False
    certificate_reason: str = ""
    has_gain_condition: bool = False
    spec: object = field(default=None, repr=False)
    certificate: CertificateSpec | None = field(default=None, repr=False)
    init: ca.Function | None = field(default=None, repr=False)

    @property
    def state_names(self) -> list[str]:
        """Names of the entries of ``xi``."""
        return self.states.names

    @property
    def signal_names(self) -> list[str]:
        """Names of the rows of ``signals``."""
        return self.signals.names

    @property
    def n_states(self) -> int:
        return self.states.size

    def gain_condition(self, values: ParamValues | None = None) -> GainCondition | None:
        """The gain condition (53) with the default gains or ``values`` (``None`` when the
        design has none)."""
        if not self.has_gain_condition:
            return None
        prm = self.params.unpack(self.params.pack(
            {k: v for k, v in (values or {}).items() if k in ("k", "c")}))
        return gain_condition(prm["k"], prm["c"],
                              None if self.system.g is None else self.system.coupling_bound)

    def initial_state(self, t: float, x: Sequence[float], r: Sequence[float],
                      p: np.ndarray, xi: Sequence[float] | None = None) -> np.ndarray:
        """The controller state to start from at time ``t`` and state ``x``.

        ``r = [y_d, …, y_d^(n)]`` at ``t``, ``p`` the flat parameter vector, ``xi`` the state
        holding the initial estimates (default :attr:`xi0`); returned as given when the law
        has no :attr:`init`.

        Examples
        --------
        >>> from rabc import CFRABC
        >>> from rabc.study import example2
        >>> law = CFRABC(k=[4.0, 4.0]).synthesize(example2.system())
        >>> x0 = [0.5, 0.0]
        >>> xi = law.initial_state(0.0, x0, [0.0, 0.0, 0.0], law.params.pack())
        >>> bool(xi[law.states.index("xc")] == law.evaluate(0.0, x0, xi)["alpha1"])
        True
        """
        xi = self.xi0 if xi is None else np.asarray(xi, dtype=float)
        if self.init is None:
            return xi
        return np.asarray(self.init(t, np.asarray(x, dtype=float), xi,
                                    np.asarray(r, dtype=float), p)).ravel()

    def evaluate(self, t: float, x, xi=None, r=None, params: ParamValues | None = None
                 ) -> Mapping[str, float | np.ndarray]:
        """Evaluate the controller once, numerically: a name → value dict of every signal."""
        n = self.system.n
        xi = self.xi0 if xi is None else np.asarray(xi, dtype=float)
        r = np.zeros(n + 1) if r is None else np.asarray(r, dtype=float)
        v, xid, sig = self.function(t, np.asarray(x, dtype=float), xi, r, self.params.pack(params))
        out = {"v": float(v)}
        out.update(zip(self.signal_names, np.asarray(sig).ravel().tolist(), strict=True))
        out["xi_dot"] = np.asarray(xid).ravel()
        return out
