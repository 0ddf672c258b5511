"""Every figure rabc draws. Each function takes Results and returns a Matplotlib Figure.

Figures are laid out like the paper's (§IV). They never call ``plt.show()``; use
:func:`save` to write one atomically.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

from ._io import atomic_write  # noqa: E402
from .result import Result  # noqa: E402

__all__ = [
    "save",
    "fig_reference",
    "fig_tracking_error",
    "fig_estimates",
    "fig_control",
    "fig_campaign_histograms",
    "fig_campaign_scatter",
]

_LABELS = {
    "theta_hat": r"$\hat\theta$",
    "Theta_hat": r"$\hat\Theta$",
    "eta_hat": r"$\hat\eta$",
}


def _figure(rows: int = 1, cols: int = 1, height: float = 3.2, **kw):
    fig, axes = plt.subplots(rows, cols, figsize=(7.0, height * rows), squeeze=False, **kw)
    return fig, axes


def save(fig: Figure, path, dpi: int = 120) -> None:
    """Write ``fig`` as PNG atomically, then close it."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png",
                                               bbox_inches="tight"))
    plt.close(fig)


def fig_reference(result: Result) -> Figure:
    """Fig. 1: the desired trajectory ``y_d``."""
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(result.time, result["yd"], color="C0", label=r"$y_d$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$y_d$")
    ax.set_title("Desired trajectory")
    ax.set_xlim(result.time[0], result.time[-1])
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fig_tracking_error(results: Result | Sequence[Result], title: str = "Tracking error",
                       window: tuple[float, float] | None = None) -> Figure:
    """The tracking error ``e = y - y_d`` of one or more runs, overlaid.

    ``window`` restricts the time axis (e.g. ``(70, 80)`` for the last ten seconds).
    """
    results = [results] if isinstance(results, Result) else list(results)
    fig, ax = _figure()
    ax = ax[0, 0]
    for k, r in enumerate(results):
        m = r.window(*window) if window else slice(None)
        ax.plot(r.time[m], r.error[m], color=f"C{k}", lw=1.0, label=r.controller.upper())
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tracking error e (-)")
    ax.set_title(title)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.grid(alpha=0.3)
    if len(results) > 1 or results[0].controller:
        ax.legend(loc="best")
    fig.tight_layout()
    return fig


def _estimate_names(result: Result) -> list[str]:
    keys = [k for k in result.signals if k.startswith(("theta_hat[", "eta_hat[", "Theta_hat["))]
    order = {"theta_hat": 0, "eta_hat": 1, "Theta_hat": 2}
    return sorted(keys, key=lambda k: (order[k.split("[")[0]], k))


def fig_estimates(result: Result, labels: dict[str, str] | None = None,
                  truth: dict[str, float] | None = None,
                  title: str = "Parameter estimation of RABC") -> Figure:
    """Figs. 4 and 8: each estimate in its own panel, with its true value dashed.

    ``labels`` maps signal names to axis labels (e.g. ``{"eta_hat[0]": "b̂"}``); ``truth``
    maps them to the true value (drawn as a dashed line where known).
    """
    labels, truth = labels or {}, truth or {}
    names = _estimate_names(result)
    fig, axes = _figure(len(names), 1, height=2.0, sharex=True)
    for ax, nm in zip(axes[:, 0], names):
        ax.plot(result.time, result[nm], color="C0", lw=1.2, label="estimate")
        if nm in truth:
            ax.axhline(truth[nm], color="C3", ls="--", lw=1.0, label="true value")
            ax.legend(loc="lower right", fontsize="small")
        base = nm.split("[")[0]
        ax.set_ylabel(labels.get(nm, f"{_LABELS.get(base, base)}[{nm.split('[')[1]}"))
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 0].set_xlim(result.time[0], result.time[-1])
    fig.tight_layout()
    return fig


def fig_control(result: Result, title: str = "Control input of RABC") -> Figure:
    """Figs. 5 and 9: the command ``v`` (and the dead-zone output ``u``)."""
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(result.time, result["v"], color="C0", lw=1.0, label="command v")
    if "u" in result.signals:
        ax.plot(result.time, result["u"], color="C1", lw=0.8, alpha=0.8,
                label="dead-zone output u")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("control input")
    ax.set_title(title)
    ax.set_xlim(result.time[0], result.time[-1])
    ax.grid(alpha=0.3)
    ax.legend(loc="best")
    fig.tight_layout()
    return fig


# -- Monte-Carlo campaigns --------------------------------------------------------------------
def _campaign_grid(k: int, width: float = 10.0, panel_h: float = 2.6):
    cols = min(3, max(1, k))
    rows = math.ceil(k / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(width, panel_h * rows), squeeze=False)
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
    for ax, nm in zip(axes, names):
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
                 fontsize="medium")
    fig.tight_layout()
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
    for ax, p in zip(axes, params):
        ax.scatter(np.asarray(drawn[p], dtype=float), y, s=6, alpha=0.6, color="C0",
                   edgecolors="none")
        if logy:
            ax.set_yscale("log")
        ax.set_xlabel(p, fontsize="small")
        ax.set_ylabel(name, fontsize="small")
        ax.tick_params(labelsize="small")
        ax.grid(alpha=0.3)
    fig.suptitle(f"{name} against each drawn parameter", fontsize="medium")
    fig.tight_layout()
    return fig
