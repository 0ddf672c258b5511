"""Acceptance over a campaign: each criterion's values against its limit, and which draws pass."""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ._base import figure
from .campaign import _campaign_grid

__all__ = ["fig_acceptance_histograms", "fig_draws_pass_fail"]

_PASS, _FAIL = "C2", "C3"


def fig_acceptance_histograms(values: Mapping[str, np.ndarray],
                              limits: Mapping[str, tuple[float | None, float | None]],
                              bins: int = 30) -> Figure:
    """A histogram of each criterion's values over the runs, with its limits as red lines.

    ``values`` maps a criterion's label to its values (NaNs, from runs that did not finish or
    windows they do not cover, are counted in the title); ``limits`` maps it to ``(min,
    max)`` (``None`` where it has none). Values that span more than two decades are binned on
    a log axis. The title of each panel says how many runs meet the criterion.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> fig = fig_acceptance_histograms({"iae": rng.lognormal(size=50)}, {"iae": (None, 2.0)})
    >>> ax = fig.axes[0]
    >>> [ln.get_xdata()[0] for ln in ax.lines], ax.get_title().startswith("iae")
    ([2.0], True)
    """
    names = list(values)
    fig, axes = _campaign_grid(len(names), panel_h=2.8)
    for ax, nm in zip(axes, names, strict=False):  # the grid may hold spare (hidden) axes
        v_all = np.asarray(values[nm], dtype=float)
        v = v_all[np.isfinite(v_all)]
        lo, hi = limits.get(nm, (None, None))
        ok = np.isfinite(v_all) & (v_all <= (np.inf if hi is None else hi)) \
            & (v_all >= (-np.inf if lo is None else lo))
        title = f"{nm}\n{int(ok.sum())} of {v_all.size} runs meet it"
        if v.size < v_all.size:
            title += f" ({v_all.size - v.size} without a value)"
        ax.set_title(title, fontsize="small")
        if v.size == 0:
            continue
        marks = [x for x in (lo, hi) if x is not None]
        span = np.concatenate([v, marks])
        logx = bool(np.all(span > 0) and span.max() / span.min() > 100)
        edges = (np.geomspace(span.min(), span.max(), bins + 1) if logx
                 else np.linspace(span.min(), span.max(), bins + 1)
                 if span.max() > span.min() else bins)
        ax.hist(v, bins=edges, color="C0", alpha=0.8)
        if logx:
            ax.set_xscale("log")
        for x in marks:
            ax.axvline(x, color="C3", lw=1.5)
        ax.set_ylabel("runs", fontsize="small")
        ax.tick_params(labelsize="small")
        ax.grid(alpha=0.3)
    fig.suptitle("Acceptance criteria over the runs (red: the limit)", fontsize="medium",
                 y=1 - 0.25 / fig.get_figheight())
    return fig


def fig_draws_pass_fail(drawn: Mapping[str, np.ndarray], passed: Sequence[bool],
                        labels: tuple[str, str] = ("passes every criterion", "fails")
                        ) -> Figure:
    """The drawn parameters of a campaign, each pair of them in a panel, every run coloured by
    whether it passes (green) or not (red), as ``labels`` name the two in the legend; one
    parameter alone is drawn against the run index.

    Examples
    --------
    >>> x = np.linspace(0, 1, 20)
    >>> fig = fig_draws_pass_fail({"a": x, "b": x[::-1], "c": x**2}, x < 0.5)
    >>> len([ax for ax in fig.axes if ax.get_visible()]), fig.axes[0].get_xlabel()
    (3, 'a')
    """
    params = list(drawn)
    ok = np.asarray(passed, dtype=bool)
    pairs = list(itertools.combinations(params, 2))
    if not pairs:  # one parameter: against the run's index
        fig, axes = figure(1, 1, height=3.2)
        ax = axes[0, 0]
        x = np.asarray(drawn[params[0]], dtype=float) if params else np.zeros(ok.size)
        idx = np.arange(ok.size)
        ax.scatter(idx[ok], x[ok], s=8, color=_PASS, edgecolors="none")
        ax.scatter(idx[~ok], x[~ok], s=10, color=_FAIL, edgecolors="none")
        ax.set_xlabel("run", fontsize="small")
        ax.set_ylabel(params[0] if params else "", fontsize="small")
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        fig.subplots_adjust(left=0.1, right=0.97, bottom=0.16, top=0.8)
        axes = [ax]
    else:
        fig, axes = _campaign_grid(len(pairs), panel_h=2.9)
        for ax, (p, q) in zip(axes, pairs, strict=False):
            x, y = (np.asarray(drawn[k], dtype=float) for k in (p, q))
            ax.scatter(x[ok], y[ok], s=12, alpha=0.7, color=_PASS, edgecolors="none")
            ax.scatter(x[~ok], y[~ok], s=14, alpha=0.9, color=_FAIL, edgecolors="none")
            ax.set_xlabel(p, fontsize="small")
            ax.set_ylabel(q, fontsize="small")
    for ax in axes:
        ax.tick_params(labelsize="small")
        ax.grid(alpha=0.3)
    handles = [Line2D([], [], ls="", marker="o", color=_PASS,
                      label=f"{labels[0]} ({int(ok.sum())})"),
               Line2D([], [], ls="", marker="o", color=_FAIL,
                      label=f"{labels[1]} ({int((~ok).sum())})")]
    fig.legend(handles=handles, loc="upper right", fontsize="small", ncol=2, frameon=False)
    fig.suptitle("The drawn parameters of each run", fontsize="medium", x=0.3,
                 y=1 - 0.25 / fig.get_figheight())
    return fig
