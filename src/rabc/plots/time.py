"""Time histories of one or more runs: the reference, tracking errors, estimates, commands.

Each function takes Results (anything with ``time``, ``signals``, ``error``, ``window`` and
``controller``) and returns a Matplotlib Figure; they are laid out like the paper's (§IV).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure

from ._base import LABELS, figure

__all__ = ["fig_reference", "fig_tracking_error", "fig_estimates", "fig_control",
           "fig_error_panels", "fig_error_inset", "fig_result"]


def _runs(results) -> list:
    return [results] if hasattr(results, "signals") else list(results)


def fig_reference(result, title: str = "Desired trajectory") -> Figure:
    """Fig. 1: the desired trajectory ``y_d``."""
    fig, ax = figure()
    ax = ax[0, 0]
    ax.plot(result.time, result["yd"], color="C0", label=r"$y_d$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$y_d$")
    ax.set_title(title)
    ax.set_xlim(result.time[0], result.time[-1])
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


def fig_tracking_error(results, title: str = "Tracking error",
                       window: tuple[float, float] | None = None) -> Figure:
    """The tracking error ``e = y - y_d`` of one or more runs, overlaid.

    ``window`` restricts the time axis (e.g. ``(70, 80)`` for the last ten seconds).
    """
    results = _runs(results)
    fig, ax = figure()
    ax = ax[0, 0]
    for k, r in enumerate(results):
        m = r.window(*window) if window else slice(None)
        ax.plot(r.time[m], r.error[m], color=f"C{k}", lw=1.0, label=r.controller.upper())
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tracking error e (-)")
    ax.set_title(title)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.grid(alpha=0.3)
    if window:
        ax.set_xlim(*window)
    if len(results) > 1:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5))
    elif results[0].controller:
        ax.legend(loc="best")
    fig.tight_layout()
    return fig


def _estimate_names(result) -> list[str]:
    keys = [k for k in result.signals
            if k.startswith(("theta_hat[", "eta_hat[", "Theta_hat[")) or k in ("D_hat", "beta_hat")]
    order = {"theta_hat": 0, "eta_hat": 1, "Theta_hat": 2, "D_hat": 3, "beta_hat": 4}
    return sorted(keys, key=lambda k: (order[k.split("[")[0]], k))


def fig_estimates(result, labels: dict[str, str] | None = None,
                  truth: dict[str, float] | None = None,
                  title: str = "Parameter estimation of RABC",
                  names: Sequence[str] | None = None) -> Figure:
    """Figs. 4 and 8: each estimate in its own panel, with its true value dashed.

    ``labels`` maps signal names to axis labels (e.g. ``{"eta_hat[0]": "b̂"}``); ``truth``
    maps them to the true value (drawn as a dashed line where known); ``names`` chooses the
    estimates and their order, top to bottom (default: every estimate of the run).
    """
    labels, truth = labels or {}, truth or {}
    names = list(names) if names is not None else _estimate_names(result)
    fig, axes = figure(len(names), 1, height=2.0, sharex=True)
    for ax, nm in zip(axes[:, 0], names):
        ax.plot(result.time, result[nm], color="C0", lw=1.2, label="estimate")
        if nm in truth:
            ax.axhline(truth[nm], color="C3", ls="--", lw=1.0, label="true value")
            ax.legend(loc="best", fontsize="small")
        base, _, idx = nm.partition("[")
        ax.set_ylabel(labels.get(nm, LABELS.get(base, base) + (f"[{idx}" if idx else "")))
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title)
    axes[-1, 0].set_xlabel("time (s)")
    axes[-1, 0].set_xlim(result.time[0], result.time[-1])
    fig.tight_layout()
    return fig


def fig_control(result, title: str = "Control input of RABC") -> Figure:
    """Figs. 5 and 9: the command ``v`` (and the dead-zone output ``u``)."""
    fig, ax = figure()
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
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    fig.tight_layout()
    return fig


def _error_axes(ax, r, color: str, label: str | None = None, lw: float = 1.0,
                window: tuple[float, float] | None = None) -> None:
    m = r.window(*window) if window else slice(None)
    ax.plot(r.time[m], r.error[m], color=color, lw=lw, label=label)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.grid(alpha=0.3)


def fig_error_panels(results,
                     title: str = "Comparative tracking errors") -> Figure:
    """Fig. 2: the tracking error of each run in its own panel (two columns), whole horizon.

    Each panel has its own error scale, so that a run with a large transient does not flatten
    the others; the panel's y label names the controller.
    """
    results = list(results)
    if not results:
        raise ValueError("fig_error_panels needs at least one Result")
    cols = 2 if len(results) > 1 else 1
    rows = -(-len(results) // cols)
    fig, axes = figure(rows, cols, height=2.9, width=9.0, sharex=True)
    for k, ax in enumerate(axes.ravel()):
        if k >= len(results):
            ax.set_visible(False)
            continue
        r = results[k]
        _error_axes(ax, r, f"C{k}")
        ax.set_ylabel(f"{r.controller.upper()}\ne (-)")
        ax.set_xlim(r.time[0], r.time[-1])
        if k >= len(results) - cols:
            ax.set_xlabel("time (s)")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig_error_inset(results, inset: tuple[float, float] = (50, 80),
                    title: str = "Tracking error",
                    bounds: tuple[float, float] = (0.42, 0.52, 0.54, 0.40)) -> Figure:
    """Figs. 6 and 7: tracking errors over the whole run, with an inset zoomed on ``inset``.

    ``bounds`` places the inset in axes coordinates ``(x0, y0, width, height)``.
    """
    results = _runs(results)
    fig, ax = figure(height=3.8)
    ax = ax[0, 0]
    sub = ax.inset_axes(list(bounds))
    for k, r in enumerate(results):
        _error_axes(ax, r, f"C{k}", label=r.controller.upper())
        _error_axes(sub, r, f"C{k}", lw=0.8, window=inset)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tracking error e (-)")
    ax.set_title(title, pad=14)
    t_lo, t_hi = results[0].time[0], results[0].time[-1]
    ax.set_xlim(t_lo, t_hi)
    # raise the top of the main axes so that no data runs under the inset
    x0, y0, w, _ = bounds
    span = (t_lo + x0 * (t_hi - t_lo), t_lo + (x0 + w) * (t_hi - t_lo))
    under = [r.error[r.window(*span)] for r in results]
    top = max(float(np.max(e)) for e in under if e.size) if any(e.size for e in under) else 0.0
    lo, hi = ax.get_ylim()
    need = lo + (top - lo) / max(y0 - 0.04, 0.05)
    ax.set_ylim(lo, max(hi, need))
    sub.set_xlim(*inset)
    sub.set_title(f"{inset[0]:g}–{inset[1]:g} s", fontsize="small")
    sub.tick_params(labelsize="small")
    sub.yaxis.get_offset_text().set_fontsize("small")
    if len(results) > 1:
        ax.legend(loc="lower right")
    fig.tight_layout()
    return fig




def fig_result(result, title: str | None = None) -> Figure:
    """One run at a glance: output against the reference, tracking error, command.

    Examples
    --------
    >>> from rabc.study import example1
    >>> fig = example1.loop("rabc").simulate(1.0).plot()
    >>> [ax.get_ylabel() for ax in fig.axes]
    ['output', 'e = y − y_d', 'command v']
    """
    fig, axes = figure(3, 1, height=2.2, sharex=True)
    ax0, ax1, ax2 = axes[:, 0]
    ax0.plot(result.time, result.signals["yd"], color="k", ls="--", lw=1.0, label=r"$y_d$")
    ax0.plot(result.time, result.signals["x1"], color="C0", lw=1.0, label="$y = x_1$")
    ax0.set_ylabel("output")
    ax0.legend(loc="best", fontsize="small")
    ax1.plot(result.time, result.error, color="C3", lw=1.0)
    ax1.set_ylabel("e = y − y_d")
    ax1.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax2.plot(result.time, result.signals["v"], color="C0", lw=0.8)
    ax2.set_ylabel("command v")
    ax2.set_xlabel("time (s)")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    if result.time.size:
        ax2.set_xlim(result.time[0], result.time[-1])
    status = "" if result.success else f" (stopped: {result.status.label})"
    ax0.set_title(title or f"{result.controller.upper()}{status}")
    fig.tight_layout()
    return fig
