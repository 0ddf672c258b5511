"""Monte-Carlo campaigns: the distribution of each metric, and a metric against each draw."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ._base import figure, scaled_yaxis

__all__ = ["fig_campaign_histograms", "fig_campaign_scatter"]


def _campaign_grid(k: int, width: float = 10.0, panel_h: float = 2.6):
    """A grid of ``k`` panels, three to a row, with fixed margins (a regular grid needs no
    layout engine, which would cost a full draw per figure)."""
    cols = min(3, max(1, k))
    rows = math.ceil(k / cols)
    fig, axes = figure(rows, cols, height=panel_h, width=width)
    h = panel_h * rows
    fig.subplots_adjust(left=0.07, right=0.98, bottom=0.5 / h, top=1 - 0.8 / h,
                        wspace=0.3, hspace=0.6 * 2.6 / panel_h)
    for ax in axes.ravel():
        ax.xaxis.set_major_locator(MaxNLocator(nbins=4))  # readable ticks in narrow panels
    for ax in axes.ravel()[k:]:
        ax.set_visible(False)
    return fig, axes.ravel()


def fig_campaign_histograms(metrics: dict[str, np.ndarray], bins: int = 30) -> Figure:
    """A histogram of each campaign metric, with its 5th, 50th and 95th percentiles dashed.

    ``metrics`` maps a metric name to its values over the runs (NaNs are left out). A metric
    spanning more than two decades of positive values is binned on a log axis.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> fig = fig_campaign_histograms({"max_abs_error": rng.lognormal(size=50)})
    >>> len([ax for ax in fig.axes if ax.get_visible()])
    1
    """
    names = list(metrics)
    fig, axes = _campaign_grid(len(names))
    for ax, nm in zip(axes, names, strict=False):  # the grid may have spare axes
        v = np.asarray(metrics[nm], dtype=float)
        v = v[np.isfinite(v)]
        if v.size == 0:
            ax.set_title(f"{nm} (no finite value)", fontsize="small")
            continue
        logx = bool(np.all(v > 0) and v.max() / v.min() > 100)
        edges = (np.geomspace(v.min(), v.max(), bins + 1) if logx and v.max() > v.min()
                 else bins)
        ax.hist(v, bins=edges, color="C0", alpha=0.8)
        if logx:
            ax.set_xscale("log")
        for q, ls in ((5, ":"), (50, "--"), (95, ":")):
            ax.axvline(np.percentile(v, q), color="C3", ls=ls, lw=1.0)
        ax.set_title(nm, fontsize="small")
        ax.set_ylabel("runs", fontsize="small")
        ax.tick_params(labelsize="small")
        ax.grid(alpha=0.3)
    fig.suptitle("Campaign metrics (dashed: median; dotted: 5th and 95th percentiles)",
                 fontsize="medium", y=1 - 0.25 / fig.get_figheight())
    return fig


def fig_campaign_scatter(drawn: dict[str, np.ndarray], metric: np.ndarray,
                         name: str) -> Figure:
    """One metric against each drawn parameter of a campaign, one panel per parameter.

    Examples
    --------
    >>> x = np.linspace(0, 1, 20)
    >>> fig = fig_campaign_scatter({"plant.deadzone.br": x}, x**2, "max_abs_error")
    >>> fig.axes[0].get_ylabel()
    'max_abs_error'
    """
    params = list(drawn)
    fig, axes = _campaign_grid(len(params))
    y = np.asarray(metric, dtype=float)
    logy = bool(np.all(y[np.isfinite(y)] > 0) and np.nanmax(y) / np.nanmin(y) > 100) \
        if np.isfinite(y).any() else False
    for ax, p in zip(axes, params, strict=False):  # the grid may have spare axes
        ax.scatter(np.asarray(drawn[p], dtype=float), y, s=6, alpha=0.6, color="C0",
                   edgecolors="none")
        ax.set_xlabel(p, fontsize="small")
        if logy:
            ax.set_yscale("log")
            ax.set_ylabel(name, fontsize="small")
        else:
            scaled_yaxis(ax, y[np.isfinite(y)], name)
            ax.yaxis.label.set_fontsize("small")
        ax.tick_params(labelsize="small")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name} against each drawn parameter", fontsize="medium",
                 y=1 - 0.25 / fig.get_figheight())
    return fig
