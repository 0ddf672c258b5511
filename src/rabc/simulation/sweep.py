"""Tracking of one loop against the controller's sample period (:func:`ts_sweep`): the
sampled run at each ``Ts`` beside the continuous one."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .. import _validate as V
from ..errors import ParameterError
from .options import T_FINAL
from .result import Result
from .sampled import simulate_sampled

__all__ = ["SWEEP_TS", "TsRow", "TsSweep", "ts_sweep"]

#: The default sweep of sample periods (each divides the paper's 80 s horizon, ``T_FINAL``).
SWEEP_TS = (1e-4, 2e-4, 5e-4, 1e-3, 2e-3, 2.5e-3, 4e-3, 5e-3, 1e-2)


@dataclass(frozen=True)
class TsSweep:
    """Tracking of one loop against the sample period.

    Attributes
    ----------
    Ts : ndarray
        The sample periods.
    max_abs_error, rms_error : ndarray
        ``max |e|`` over :attr:`window` and the RMS error over the run, per ``Ts`` (NaN where
        the run failed).
    max_abs_v : ndarray
        ``max |v|`` over :attr:`window` (NaN where the run failed).
    max_abs_deviation : ndarray
        ``max |e_sampled(t) − e_continuous(t)|`` over :attr:`window`, at the times the two
        grids share (NaN where the run failed or no time is shared).
    success : list of bool
    messages : list of str
    continuous : float
        ``max |e|`` over the window of the continuous-time run.
    window : tuple of float
    results : list of Result
        The runs (kept when ``keep_results``).
    """

    Ts: np.ndarray
    max_abs_error: np.ndarray
    rms_error: np.ndarray
    max_abs_v: np.ndarray
    max_abs_deviation: np.ndarray
    success: list[bool]
    messages: list[str]
    continuous: float
    window: tuple[float, float]
    label: str = ""
    results: list[Result] = field(default_factory=list)

    def rows(self) -> list[TsRow]:
        """One row per ``Ts`` (for tables and CSV: ``dataclasses.asdict(row)``)."""
        return [TsRow(float(T), float(e), float(r), float(vm), float(dv),
                      float(e / self.continuous), bool(ok))
                for T, e, r, vm, dv, ok in zip(self.Ts, self.max_abs_error, self.rms_error,
                                               self.max_abs_v, self.max_abs_deviation,
                                               self.success, strict=True)]


@dataclass(frozen=True)
class TsRow:
    """One sample period of a :class:`TsSweep` (NaN where the run failed)."""

    Ts: float
    max_abs_error: float
    rms_error: float
    max_abs_v: float
    max_abs_deviation: float
    ratio_to_continuous: float
    success: bool


def ts_sweep(loop, Ts: Sequence[float] = SWEEP_TS, t_final: float = T_FINAL, *,
             window: tuple[float, float] = (50.0, T_FINAL), continuous: Result | None = None,
             keep_results: bool = False, progress=None, label: str = "",
             **kwargs) -> TsSweep:
    """Run :func:`simulate_sampled` for each sample period and measure the tracking.

    ``kwargs`` go to every sampled run (``method``, ``noise``, ``delay``, …). ``continuous``
    is the continuous-time run to compare with (simulated when not given). ``progress`` is
    called with a short message after each run.

    Examples
    --------
    >>> from rabc.study import example2
    >>> sw = ts_sweep(example2.loop("rabc"), [1e-2, 5e-3], t_final=1.0, window=(0.5, 1.0))
    >>> sw.Ts.tolist(), all(sw.success)
    ([0.01, 0.005], True)
    """
    Ts = [V.positive("Ts", T) for T in Ts]
    if not Ts:
        raise ParameterError("Ts", "Ts must hold at least one sample period")
    cont = continuous if continuous is not None else loop.simulate(t_final)
    e_c = cont.max_abs_error(*window)
    errs, rms, vmax, dev, oks, msgs, kept = [], [], [], [], [], [], []
    for T in Ts:
        r = simulate_sampled(loop, t_final, Ts=T, **kwargs)
        errs.append(r.max_abs_error(*window) if r.success else np.nan)
        rms.append(r.rms_error() if r.success else np.nan)
        vmax.append(float(np.max(np.abs(r["v"][r.window(*window)]))) if r.success else np.nan)
        dev.append(_deviation(r, cont, window) if r.success else np.nan)
        oks.append(r.success)
        msgs.append(r.message)
        if keep_results:
            kept.append(r)
        if progress:
            progress(f"Ts = {T:g}: max|e|{list(window)} = {errs[-1]:.4g} "
                     f"({r.stats.wall_s:.1f} s{'' if r.success else ', ' + r.message})")
    return TsSweep(np.asarray(Ts), np.asarray(errs), np.asarray(rms), np.asarray(vmax),
                   np.asarray(dev), oks, msgs, e_c,
                   tuple(window), label or loop.law.name, kept)


def _deviation(sampled: Result, continuous: Result, window: tuple[float, float]) -> float:
    """``max |e_s − e_c|`` over ``window`` at the times both grids hold (no interpolation)."""
    tc = continuous.time
    j = np.clip(np.searchsorted(sampled.time, tc), 0, sampled.time.size - 1)
    same = (np.abs(sampled.time[j] - tc) <= 1e-9 * max(1.0, tc[-1])) & continuous.window(*window)
    if not same.any():
        return float("nan")
    return float(np.max(np.abs(sampled.error[j[same]] - continuous.error[same])))
