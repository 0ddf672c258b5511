"""Figures of a gain tuning: how the optimiser converged, and the nominal run before and after."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ._base import figure, scaled_yaxis, time_axis

__all__ = ["fig_before_after", "fig_sobol_indices", "fig_tune_convergence"]


def fig_tune_convergence(objectives: list[list[float]], feasible: list[list[bool]],
                         baseline: float, what: str = "objective") -> Figure:
    """Every candidate's objective by generation (filled: meets every constraint; open:
    misses one), the best feasible one so far, and the baseline's.

    Examples
    --------
    >>> fig = fig_tune_convergence([[3.0, 2.0], [1.5, 4.0]], [[True, False], [True, True]], 2.5)
    >>> fig.axes[0].get_xlabel()
    'generation'
    """
    fig, axes = figure(1, 1, height=3.4)
    ax = axes[0, 0]
    best, run_best = [], np.inf
    for g, (objs, feas) in enumerate(zip(objectives, feasible, strict=True)):
        o, f = np.asarray(objs, dtype=float), np.asarray(feas, dtype=bool)
        ok = np.isfinite(o)
        ax.plot(np.full((f & ok).sum(), g + 1), o[f & ok], "o", color="C0", ms=3, alpha=0.6,
                label="candidate meeting every constraint" if g == 0 else None)
        ax.plot(np.full((~f & ok).sum(), g + 1), o[~f & ok], "o", mfc="none", color="C7",
                ms=3, alpha=0.6, label="candidate missing a constraint" if g == 0 else None)
        if (f & ok).any():
            run_best = min(run_best, float(o[f & ok].min()))
        best.append(run_best)
    gens = np.arange(1, len(objectives) + 1)
    b = np.asarray(best)
    ax.step(gens, np.where(np.isfinite(b), b, np.nan), where="post", color="C3", lw=1.5,
            label="best feasible so far")
    ax.axhline(baseline, color="k", ls="--", lw=1.0, label="baseline (the file's values)")
    ax.set_yscale("log")
    ax.set_xlabel("generation")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))  # generations are whole numbers
    ax.set_ylabel(what)
    ax.set_title("Convergence of the tuning (CMA-ES)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    return fig


def fig_before_after(before, after, title: str = "Nominal plant: baseline and tuned gains"
                     ) -> Figure:
    """The tracking error of two runs of the nominal plant overlaid, and each one's command in
    a panel of its own (overlaid, a chattering command would hide the other), labelled with
    its total variation."""
    fig, axes = figure(3, 1, height=2.3, sharex=True)
    ax0 = axes[0, 0]
    for r, ax, color, label in ((before, axes[1, 0], "C7", "baseline"),
                                (after, axes[2, 0], "C0", "tuned")):
        ax0.plot(r.time, r.error, color=color, lw=0.8, label=label)
        tv = float(np.sum(np.abs(np.diff(r["v"]))))
        ax.plot(r.time, r["v"], color=color, lw=0.5, label=f"{label}: TV(v) = {tv:.3g}")
        ax.set_ylabel("command v")
        ax.legend(loc="upper right", fontsize="small")
    scaled_yaxis(ax0, np.concatenate([before.error, after.error]), r"$e = x_1 - y_d$")
    ax0.set_title(title)
    ax0.legend(loc="upper right", fontsize="small")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    time_axis(axes[2, 0], after.time)
    fig.tight_layout()
    return fig


def fig_sobol_indices(indices: Mapping[str, Mapping[str, Mapping[str, float]]],
                      parameters: list[str]) -> Figure:
    """Sobol first-order and total indices of each metric (one panel each), with their
    confidence intervals; ``indices[metric][parameter] = {S1, S1_conf, ST, ST_conf}``.

    Examples
    --------
    >>> s = {"iae": {"a": {"S1": 0.9, "S1_conf": 0.05, "ST": 0.95, "ST_conf": 0.05},
    ...              "b": {"S1": 0.0, "S1_conf": 0.01, "ST": 0.02, "ST_conf": 0.01}}}
    >>> fig = fig_sobol_indices(s, ["a", "b"])
    >>> fig.axes[0].get_title()
    'iae'
    """
    metrics = list(indices)
    fig, axes = figure(1, len(metrics), height=0.5 * len(parameters) + 1.8,
                       width=4.2 * len(metrics))
    y = np.arange(len(parameters))
    for ax, m in zip(axes[0], metrics, strict=True):
        s1 = [indices[m][p]["S1"] for p in parameters]
        st = [indices[m][p]["ST"] for p in parameters]
        ax.barh(y - 0.2, s1, height=0.4, xerr=[indices[m][p]["S1_conf"] for p in parameters],
                color="C0", label="first order", capsize=2)
        ax.barh(y + 0.2, st, height=0.4, xerr=[indices[m][p]["ST_conf"] for p in parameters],
                color="C1", label="total", capsize=2)
        ax.set_yticks(y, parameters if ax is axes[0, 0] else [""] * len(parameters),
                      fontsize="small")
        ax.invert_yaxis()
        ax.axvline(0, color="k", lw=0.8)
        ax.set_xlabel("Sobol index (share of the variance)")
        ax.set_title(m)
        ax.grid(alpha=0.3, axis="x")
    axes[0, -1].legend(loc="lower right", fontsize="small")
    fig.suptitle("Which uncertainty drives each metric", fontsize="medium")
    fig.tight_layout()
    return fig
