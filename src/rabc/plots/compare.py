"""Two designs side by side: runs on the same plant, the error against the filter speed, and
the trade-off fronts of their tunes."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
from matplotlib.figure import Figure

from ._base import Run, figure

__all__ = ["fig_design_runs", "fig_error_vs_omega", "fig_tradeoff_front"]


def fig_design_runs(runs: Mapping[str, Run], window: tuple[float, float] = (50.0, 80.0),
                    zoom: float = 0.5, title: str = "") -> Figure:
    """``|e|`` over ``window`` (log scale) and the command over its last ``zoom`` seconds,
    one colour per run (label → Result); sampled runs show the command they sent
    (``v_cmd``)."""
    fig, axes = figure(2, 1, height=3.0, width=7.6)
    ax0, ax1 = axes[:, 0]
    for j, (label, res) in enumerate(runs.items()):
        t = np.asarray(res.time)
        m = (t >= window[0] - 1e-9) & (t <= window[1] + 1e-9)
        ax0.semilogy(t[m], np.maximum(np.abs(np.asarray(res.signals["z1"])[m]), 1e-12),
                     color=f"C{j}", lw=0.6, alpha=0.75, label=label)
        held = "v_cmd" in res.signals  # a sampled run: the held command, as steps
        v = np.asarray(res.signals["v_cmd" if held else "v"])
        mz = (t >= window[1] - zoom - 1e-9) & (t <= window[1] + 1e-9)
        if held:
            ax1.step(t[mz], v[mz], where="post", color=f"C{j}", lw=0.7, label=label)
        else:
            ax1.plot(t[mz], v[mz], color=f"C{j}", lw=0.9, label=label)
    ax0.set_ylabel(f"|e|, {window[0]:g}–{window[1]:g} s")
    ax0.legend(fontsize="small", loc="lower right", ncol=len(runs))
    sampled = any("v_cmd" in res.signals for res in runs.values())
    ax1.set_ylabel("controller output v\n(before saturation)" if sampled else "command v")
    ax1.set_xlabel("time (s)")
    for ax in (ax0, ax1):
        ax.grid(alpha=0.3)
    if title:
        ax0.set_title(title, fontsize="medium")
    return fig


def fig_error_vs_omega(omega: Sequence[float], series: Mapping[str, Sequence[float]],
                       reference: float | None = None, reference_label: str = "",
                       title: str = "") -> Figure:
    """Maxima against the filter frequency ``ω_n`` on log–log axes, with a ``1/ω_n`` guide
    through the first point of the first series and an optional horizontal reference."""
    fig, axes = figure(1, 1, height=3.6, width=6.4)
    ax = axes[0, 0]
    om = np.asarray(omega, dtype=float)
    for j, (label, vals) in enumerate(series.items()):
        ax.loglog(om, vals, "o-", color=f"C{j}", label=label)
    first = np.asarray(next(iter(series.values())), dtype=float)
    ax.loglog(om, first[0] * om[0] / om, "k:", lw=1.0, label="∝ 1/ω_n")
    if reference is not None:
        ax.axhline(reference, color="0.4", ls="--", lw=1.0, label=reference_label)
    ax.set_xticks(om)
    ax.set_xticks([], minor=True)
    ax.set_xticklabels([f"{w:g}" for w in om])
    ax.set_xlabel("ω_n (rad/s)")
    ax.set_ylabel("max over 50–80 s")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title, fontsize="medium")
    return fig


def _front(x: Sequence[float], y: Sequence[float]) -> np.ndarray:
    """Indices of the points no other point beats in both ``x`` and ``y`` (both minimised),
    sorted by ``x``; non-finite points are left out.

    Examples
    --------
    >>> _front([1.0, 2.0, 3.0, 2.5], [3.0, 1.0, 0.5, 2.0]).tolist()
    [0, 1, 2]
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    idx = [i for i in np.argsort(x, kind="stable") if np.isfinite(x[i]) and np.isfinite(y[i])]
    out, best = [], np.inf
    for i in idx:
        if y[i] < best:
            out.append(i)
            best = y[i]
    return np.asarray(out, dtype=int)


def fig_tradeoff_front(points: Mapping[str, tuple[Sequence[float], Sequence[float]]],
                       marks: Mapping[str, tuple[float, float]] | None = None,
                       xlabel: str = "", ylabel: str = "", title: str = "") -> Figure:
    """Every candidate of each tune (label → ``(x, y)``, both minimised, log–log axes) with
    its front of non-dominated candidates as a line; ``marks`` (label → ``(x, y)``) are
    single points drawn on top, such as the tuned controllers on held-out draws."""
    fig, axes = figure(1, 1, height=4.0, width=6.4)
    ax = axes[0, 0]
    for j, (label, (x, y)) in enumerate(points.items()):
        x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
        ax.loglog(x, y, "o", color=f"C{j}", ms=3.5, alpha=0.35, mec="none")
        f = _front(x, y)
        ax.loglog(x[f], y[f], "-", color=f"C{j}", lw=1.4, label=f"{label}: candidates, front")
    for j, (label, (x, y)) in enumerate((marks or {}).items()):
        ax.loglog([x], [y], "*", color=f"C{j + len(points)}", ms=12, mec="k", mew=0.6,
                  label=label, zorder=5)
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title, fontsize="medium")
    return fig
