"""Simulation results: the time grid, named signals, a status, statistics and export.

A :class:`Result` speaks python-control's vocabulary (``time``, ``states``, ``outputs``,
``inputs``, ``to_pandas()``, ``plot()``) and SciPy's (``success``, ``status``, ``message``,
integrator counts), and keeps every logged signal by its stable name.
"""

from __future__ import annotations

import csv
import dataclasses
import enum
import io
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from .. import plots
from .._io import atomic_write_text
from ..design.law import design_label
from .metrics import HealthInputs, Metrics, integral
from .metrics import metrics as _metrics
from .options import SampledOptions, SimOptions

if TYPE_CHECKING:  # (pandas and Matplotlib are imported when they are used)
    import pandas as pd
    from matplotlib.figure import Figure

__all__ = ["IntegratorStats", "Result", "Status"]


class Status(enum.IntEnum):
    """How a run ended (as SciPy's ``status`` and diffrax's ``RESULTS``).

    Campaigns group failed runs by it; :attr:`Result.message` says the details.
    """

    SUCCESS = 0
    """The run reached ``t_final``."""
    NONFINITE = 1
    """A state or a signal became NaN or Inf."""
    STATE_BOUND = 2
    """A state left its bound (``state_bound``)."""
    STEP_BUDGET = 3
    """The integrator used up its step budget (``max_steps``)."""
    INTEGRATOR_FAILURE = 4
    """The integrator failed (error-test or convergence failures, a stalled step)."""
    TIMEOUT = 5
    """The run used up its wall time (``timeout``)."""

    @property
    def label(self) -> str:
        """A short lower-case name (``"state_bound"``)."""
        return self.name.lower()


@dataclass(frozen=True)
class IntegratorStats:
    """What the integrator did, in SciPy's spirit.

    Attributes
    ----------
    nsteps : int
        Integration steps taken.
    nfev : int
        Right-hand-side evaluations.
    njev : int
        Jacobian evaluations (one at every linear-solver setup).
    nlu : int
        Linear-solver setups (factorisations of the Newton matrix).
    n_error_test_failures, n_convergence_failures : int
        Steps rejected by the local error test, and by a failed Newton iteration.
    n_newton_iterations : int
    samples : int
        Controller samples of a sampled-data run (0 for a continuous run). There ``nsteps``
        counts the plant integrator's steps where they are known (the fixed-step ``rk4``
        plant integrator) and is 0 otherwise.
    wall_s : float
        Wall time of the integration (and, for sampled data, of the controller steps).
    """

    nsteps: int = 0
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    n_error_test_failures: int = 0
    n_convergence_failures: int = 0
    n_newton_iterations: int = 0
    samples: int = 0
    wall_s: float = 0.0

    @classmethod
    def from_cvodes(cls, st: Mapping[str, float], wall_s: float = 0.0) -> IntegratorStats:
        """From the statistics of a CVODES session (CasADi's ``Function.stats()`` names; the
        native driver's also count the Jacobian evaluations, ``njevals``)."""
        nlu = int(st.get("nlinsetups", 0))
        return cls(nsteps=int(st.get("nsteps", 0)), nfev=int(st.get("nfevals", 0)),
                   njev=int(st.get("njevals", nlu)),
                   nlu=nlu, n_error_test_failures=int(st.get("netfails", 0)),
                   n_convergence_failures=int(st.get("nncfails", 0)),
                   n_newton_iterations=int(st.get("nniters", 0)), wall_s=float(wall_s))

    def __add__(self, other: IntegratorStats) -> IntegratorStats:
        return IntegratorStats(*(a + b for a, b in zip(asdict(self).values(),
                                                        asdict(other).values(), strict=True)))

    def replace(self, **changes: float) -> IntegratorStats:
        """A copy with ``changes`` (``stats.replace(wall_s=1.0)``)."""
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class Result:
    """The outcome of one simulation.

    Attributes
    ----------
    time : ndarray, shape (N,)
    signals : dict of str to ndarray
        Every logged signal by its stable name: ``x1``, ``yd``, ``z1``, ``alpha1``, ``u_d``,
        ``v``, ``u``, ``d1``, ``theta_hat[0]``, ``Theta_hat[0]``, ``eta_hat[0]``,
        ``theta_d_hat[0]``, the controller states ``vartheta[0]``, ``kappa[0]``, ….
    status : Status
        How the run ended; :attr:`success` is ``status == Status.SUCCESS``.
    message : str
        When and why a run stopped early (``"ok"`` otherwise).
    stats : IntegratorStats
    params : dict
        The numeric values the run used, by name.
    controller : str
        The controller's name.
    state_labels : tuple of str
        The names of :attr:`states`, in order.
    options : SimOptions or SampledOptions
        The settings of the run.
    extra : dict
        Anything else a run records (e.g. the sample sequence of a sampled-data run).
    health : HealthInputs, optional
        What the actuator-health and identifiability metrics read beside the signals: the
        estimates' gates and boxes, the unknown parameters' terms
        (:mod:`rabc.simulation.metrics`); ``None`` for a result built without a loop.

    A Result is frozen: what is computed from it afterwards (its certificate,
    :func:`rabc.certify`) is kept beside it, in an :class:`~rabc.analysis.outcome.Outcome`.
    """

    time: np.ndarray
    signals: Mapping[str, np.ndarray]
    status: Status = Status.SUCCESS
    message: str = "ok"
    stats: IntegratorStats = field(default_factory=IntegratorStats)
    params: Mapping[str, Sequence[float]] = field(default_factory=dict)
    controller: str = ""
    state_labels: tuple[str, ...] = ()
    options: SimOptions | SampledOptions = field(default_factory=SimOptions)
    extra: Mapping[str, Mapping[str, np.ndarray]] = field(default_factory=dict)
    health: HealthInputs | None = None

    @property
    def controller_label(self) -> str:
        """:attr:`controller` as messages, reports and figures show it (``"CF-RABC"``)."""
        return design_label(self.controller)

    @property
    def success(self) -> bool:
        """The run reached ``t_final``."""
        return self.status == Status.SUCCESS

    def __getitem__(self, name: str) -> np.ndarray:
        try:
            return self.signals[name]
        except KeyError:
            raise KeyError(
                f"no signal {name!r}; available: {', '.join(self.signals)}"
            ) from None

    # -- python-control's vocabulary -----------------------------------------------------
    @property
    def states(self) -> np.ndarray:
        """The closed-loop state ``[x; ξ]`` on the grid, shape ``(n_states, N)``."""
        return np.vstack([self.signals[nm] for nm in self.state_labels])

    output_labels = ("y",)
    input_labels = ("v",)

    @property
    def outputs(self) -> np.ndarray:
        """The plant output ``y = x1``, shape ``(1, N)``."""
        return self.signals["x1"][None, :]

    @property
    def inputs(self) -> np.ndarray:
        """The command ``v`` sent to the actuator (before the dead-zone), shape ``(1, N)``."""
        return self.signals["v"][None, :]

    def to_pandas(self) -> pd.DataFrame:
        """The signals as a ``pandas.DataFrame`` indexed by time (needs pandas)."""
        import pandas as pd

        return pd.DataFrame(self.signals, index=pd.Index(self.time, name="time"))

    def plot(self, **kwargs: object) -> Figure:
        """Output against the reference, tracking error and command (a Matplotlib Figure)."""
        return plots.fig_result(self, **kwargs)

    # -- tracking --------------------------------------------------------------------------
    @property
    def error(self) -> np.ndarray:
        """The tracking error ``e = y - y_d = z_1``."""
        return self.signals["z1"]

    def window(self, t0: float | None = None, t1: float | None = None) -> np.ndarray:
        """Boolean mask of the grid points with ``t0 <= t <= t1``."""
        lo = -np.inf if t0 is None else t0
        hi = np.inf if t1 is None else t1
        return (self.time >= lo - 1e-12) & (self.time <= hi + 1e-12)

    def max_abs_error(self, t0: float | None = None, t1: float | None = None) -> float:
        """``max |z_1|`` over ``[t0, t1]`` (NaN when the window holds no point)."""
        m = self.window(t0, t1)
        return float(np.max(np.abs(self.error[m]))) if m.any() else float("nan")

    def rms_error(self) -> float:
        return float(np.sqrt(integral(self.error**2, self.time) / _span(self.time)))

    def iae(self) -> float:
        """Integral of ``|e|``."""
        return float(integral(np.abs(self.error), self.time))

    def ise(self) -> float:
        """Integral of ``e²``."""
        return float(integral(self.error**2, self.time))

    def metrics(self, windows: Sequence[tuple[float, float]] = ()) -> Metrics:
        """The metrics of this run (see :func:`rabc.simulation.metrics.metrics`; with the
        certificate's columns: :meth:`rabc.Outcome.metrics`)."""
        return _metrics(self, windows)

    # -- export ----------------------------------------------------------------------------
    def to_csv(self, path, names: Sequence[str] | None = None,
               headers: Mapping[str, str] | None = None, every: int = 1) -> None:
        """Write ``time`` and the signals (all, or ``names``) as CSV, atomically; ``headers``
        renames columns (e.g. :meth:`plant_headers`); ``every``: one output point in so many
        (the first and every ``every``-th after it)."""
        names = list(names or self.signals)
        headers = headers or {}
        buf = io.StringIO()
        w = csv.writer(buf)
        w.writerow(["time", *(headers.get(nm, nm) for nm in names)])
        cols = np.column_stack([self.time[::every],
                                *[self.signals[nm][::every] for nm in names]])
        for row in cols:
            w.writerow([repr(float(x)) for x in row])
        atomic_write_text(path, buf.getvalue())

    def plant_headers(self, state_names: Sequence[str]) -> Mapping[str, str]:
        """Column names with the plant's own state names: ``x1 … xn`` (and ``x1_meas …`` of a
        sampled run) become ``state_names``' entries; a state whose name another signal
        already has keeps its positional columns.

        >>> z = np.zeros(1)
        >>> Result(z, {"x1": z, "x2": z, "x3": z, "u": z}).plant_headers(["psi", "u", "x3"])
        {'x1': 'psi'}
        """
        out: dict[str, str] = {}
        for i, nm in enumerate(state_names):
            old = f"x{i + 1}"
            pairs = [(old + sfx, nm + sfx) for sfx in ("", "_meas", "_hat", "_sd")
                     if old + sfx in self.signals]
            if nm != old and not any(new in self.signals or new in out.values()
                                     for _, new in pairs):
                out.update(pairs)
        return out

    def __repr__(self) -> str:
        status = "ok" if self.success else f"{self.status.label}: {self.message}"
        return (f"Result({self.controller}, {self.time.size} points, "
                f"t_final={self.time[-1] if self.time.size else 0:g}, {status})")


def _span(x) -> float:
    return float(x[-1] - x[0]) if x.size > 1 else 1.0
