"""Time histories of one or more runs: the reference, tracking errors, estimates, commands.

Each function takes Results (anything with ``time``, ``signals``, ``error``, ``window`` and
``controller``) and returns a Matplotlib Figure; they are laid out like the paper's (§IV).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ..errors import InputError
from ._base import estimate_label, figure, scaled_yaxis, time_axis

__all__ = [
    "fig_control",
    "fig_error_panels",
    "fig_error_zoom",
    "fig_estimates",
    "fig_reference",
    "fig_result",
    "fig_runs_error_command",
    "fig_tracking_error",
]


def _runs(results) -> list:
    return [results] if hasattr(results, "signals") else list(results)


def fig_reference(result, title: str = "Desired trajectory") -> Figure:
    """Fig. 1: the desired trajectory ``y_d``."""
    fig, ax = figure()
    ax = ax[0, 0]
    ax.plot(result.time, result["yd"], color="C0", label=r"$y_d$")
    ax.set_ylabel(r"$y_d(t)$")
    ax.set_title(title)
    time_axis(ax, result.time)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return fig


_E = r"$e = x_1 - y_d$"


def fig_tracking_error(results, title: str = "Tracking error",
                       window: tuple[float, float] | None = None,
                       log_panel: bool = False) -> Figure:
    """The tracking error ``e = x1 - y_d`` of one or more runs, overlaid.

    ``window`` restricts the time axis (e.g. ``(70, 80)`` for the last ten seconds).
    ``log_panel`` adds ``|e|`` on a logarithmic scale below, where errors that differ by
    orders of magnitude stay apart (the paper's Fig. 3 compares such errors).
    """
    results = _runs(results)
    fig, axes = figure(2 if log_panel else 1, 1, height=2.9 if log_panel else 3.2,
                       sharex=True)
    ax = axes[0, 0]
    shown = []
    for k, r in enumerate(results):
        m = r.window(*window) if window else slice(None)
        ax.plot(r.time[m], r.error[m], color=f"C{k}", lw=1.0, label=r.controller_label)
        shown.append(r.error[m])
        if log_panel:
            tiny = np.finfo(float).tiny
            axes[1, 0].semilogy(r.time[m], np.maximum(np.abs(r.error[m]), tiny),
                                color=f"C{k}", lw=0.9)
    scaled_yaxis(ax, np.concatenate(shown) if shown else [], _E)
    ax.set_title(title)
    last = axes[-1, 0]
    time_axis(last, results[0].time)
    if log_panel:
        last.set_ylabel(r"$|e|$ (log scale)")
        lo = min(float(np.percentile(np.abs(e)[np.abs(e) > 0], 1)) for e in shown
                 if np.any(np.abs(e) > 0))
        last.set_ylim(bottom=lo / 2)
        ax.set_xlabel("")
    if window:
        last.set_xlim(*window)
    for a in axes[:, 0]:
        a.grid(alpha=0.3)
    if len(results) > 1:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5 if not log_panel else 0.0))
    elif results[0].controller:
        ax.legend(loc="best")
    fig.tight_layout()
    return fig


def _estimate_names(result) -> list[str]:
    keys = [k for k in result.signals
            if k.startswith(("theta_hat[", "eta_hat[", "Theta_hat[")) or k in ("D_hat", "beta_hat")]
    order = {"theta_hat": 0, "eta_hat": 1, "Theta_hat": 2, "D_hat": 3, "beta_hat": 4}
    return sorted(keys, key=lambda k: (order[k.split("[")[0]], k))


def fig_estimates(result, aliases: Mapping[str, str] | None = None,
                  truth: Mapping[str, float] | None = None,
                  title: str = "Parameter estimation of RABC",
                  names: Sequence[str] | None = None) -> Figure:
    r"""Figs. 4 and 8: each estimate in its own panel, with its true value dashed.

    Each panel is labelled with the paper's 1-based name of the estimate (``θ̂_1``, ``η̂_2``,
    ``Θ̂_1``), followed by what it estimates where ``aliases`` says (e.g.
    ``{"theta_hat[0]": r"$\hat\sigma$"}``); ``truth`` maps signal names to the true value
    (drawn dashed where known); ``names`` chooses the estimates and their order, top to
    bottom (default: every estimate of the run).
    """
    aliases, truth = aliases or {}, truth or {}
    names = list(names) if names is not None else _estimate_names(result)
    fig, axes = figure(len(names), 1, height=2.0, sharex=True)
    for ax, nm in zip(axes[:, 0], names, strict=True):
        ax.plot(result.time, result[nm], color="C0", lw=1.2, label="estimate")
        if nm in truth:
            ax.axhline(truth[nm], color="C3", ls="--", lw=1.0, label="true value")
            ax.legend(loc="best", fontsize="small")
        ax.ticklabel_format(axis="y", useOffset=False)  # a point box: its value, not an offset
        scaled_yaxis(ax, result[nm], estimate_label(nm, aliases.get(nm)))
        _pad_flat(ax, result[nm])
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(title)
    time_axis(axes[-1, 0], result.time)
    fig.tight_layout()
    return fig


def _pad_flat(ax, values) -> None:
    """A signal that does not move gets a visible range around its value (Matplotlib would
    otherwise zoom into rounding noise)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if v.size and np.ptp(v) <= 1e-9 * max(1.0, float(np.max(np.abs(v)))):
        c = float(v.mean())
        half = max(0.05 * abs(c), 1e-3)
        ax.set_ylim(c - half, c + half)


def fig_control(result, title: str = "Control input of RABC") -> Figure:
    """Figs. 5 and 9: the command ``v`` and, on its own axes, the dead-zone output ``u``.

    With a plant in its own units the two can differ in scale (a dead-zone with slopes far
    from one), so each has its axis.
    """
    has_u = "u" in result.signals
    fig, axes = figure(2 if has_u else 1, 1, height=2.4 if has_u else 3.2, sharex=True)
    ax = axes[0, 0]
    ax.plot(result.time, result["v"], color="C0", lw=1.0)
    ax.set_ylabel("command v")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    if has_u:
        au = axes[1, 0]
        au.plot(result.time, result["u"], color="C1", lw=0.9)
        au.set_ylabel("u = DZ(v)")
        au.grid(alpha=0.3)
    time_axis(axes[-1, 0], result.time)
    fig.tight_layout()
    return fig


def fig_error_panels(results,
                     title: str = "Comparative tracking errors") -> Figure:
    """Fig. 2: the tracking error of each run in its own panel (two columns), whole horizon.

    Each panel has its own error scale, so that a run with a large transient does not flatten
    the others; the panel's y label names the controller.
    """
    results = list(results)
    if not results:
        raise InputError("fig_error_panels needs at least one Result")
    cols = 2 if len(results) > 1 else 1
    rows = -(-len(results) // cols)
    fig, axes = figure(rows, cols, height=2.9, width=9.0, sharex=True)
    for k, ax in enumerate(axes.ravel()):
        if k >= len(results):
            ax.set_visible(False)
            continue
        r = results[k]
        ax.plot(r.time, r.error, color=f"C{k}", lw=1.0)
        ax.grid(alpha=0.3)
        scaled_yaxis(ax, r.error, f"{r.controller_label}: e")
        time_axis(ax, r.time)
        if k < len(results) - cols:
            ax.set_xlabel("")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def fig_error_zoom(results, zoom: tuple[float, float] = (50, 80),
                   title: str = "Tracking error") -> Figure:
    """Figs. 6 and 7: tracking errors over the whole run, and below them zoomed on ``zoom``.

    The paper shows the zoom as an inset; a panel of its own hides none of the data and
    gives the small late errors their own scale. The zoomed window is shaded above.
    """
    results = _runs(results)
    fig, axes = figure(2, 1, height=2.6)
    ax, sub = axes[:, 0]
    for k, r in enumerate(results):
        ax.plot(r.time, r.error, color=f"C{k}", lw=1.0, label=r.controller_label)
        m = r.window(*zoom)
        sub.plot(r.time[m], r.error[m], color=f"C{k}", lw=0.9)
    ax.axvspan(*zoom, color="0.85", alpha=0.5, lw=0, label=f"{zoom[0]:g}–{zoom[1]:g} s, below")
    scaled_yaxis(ax, np.concatenate([r.error for r in results]), _E)
    scaled_yaxis(sub, np.concatenate([r.error[r.window(*zoom)] for r in results]),
                 f"{_E}, {zoom[0]:g}–{zoom[1]:g} s")
    ax.set_title(title)
    time_axis(ax, results[0].time)
    time_axis(sub, results[0].time)
    sub.set_xlim(*zoom)
    for a in (ax, sub):
        a.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize="small")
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
    scaled_yaxis(ax1, result.error, "e = y − y_d")
    ax2.plot(result.time, result.signals["v"], color="C0", lw=0.8)
    ax2.set_ylabel("command v")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    time_axis(ax2, result.time)
    status = "" if result.success else f" (stopped: {result.status.label})"
    ax0.set_title(title or f"{result.controller_label}{status}")
    fig.tight_layout()
    return fig


def fig_runs_error_command(results, labels: Sequence[str],
                           title: str = "Tracking error and command") -> Figure:
    """Several runs, one row each: the tracking error (left) and the command ``v`` (right).

    ``labels`` name the runs (e.g. ``"run 17: max_abs_error 3.1e-4 (limit <= 2e-4)"``), above
    each row; each panel has its own scale, so that a run with a large error does not flatten
    the others.

    Examples
    --------
    >>> from rabc.study import example1
    >>> r = example1.loop("rabc").simulate(1.0)
    >>> fig = fig_runs_error_command([r, r], ["run 0", "run 1"])
    >>> len(fig.axes), fig.axes[1].get_ylabel()
    (4, 'command v')
    """
    results = _runs(results)
    if not results or len(labels) != len(results):
        raise InputError("fig_runs_error_command needs one label per run, and a run")
    fig, axes = figure(len(results), 2, height=2.3, width=10.0)
    for k, (r, label) in enumerate(zip(results, labels, strict=True)):
        ae, av = axes[k]
        ae.plot(r.time, r.error, color="C3", lw=0.9)
        scaled_yaxis(ae, r.error, "e = y − y_d")
        av.plot(r.time, r.signals["v"], color="C0", lw=0.8)
        av.set_ylabel("command v")
        status = "" if r.success else f" (stopped: {r.status.label})"
        ae.set_title(f"{label}{status}", fontsize="small", loc="left")
        for ax in (ae, av):
            ax.grid(alpha=0.3)
            ax.tick_params(labelsize="small")
            time_axis(ax, r.time)
            if k < len(results) - 1:
                ax.set_xlabel("")
    fig.suptitle(title)
    fig.tight_layout()
    return fig
