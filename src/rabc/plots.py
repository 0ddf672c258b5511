"""Every figure rabc draws. Each function takes Results and returns a Matplotlib Figure.

Figures are laid out like the paper's (§IV). They never call ``plt.show()``; use
:func:`save` to write one atomically.
"""

from __future__ import annotations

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
    "fig_sampled_vs_continuous",
    "fig_ts_sweep",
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


# -- sampled data ---------------------------------------------------------------------------
def fig_sampled_vs_continuous(sampled: Result, continuous: Result,
                              window: tuple[float, float] = (50.0, 80.0),
                              title: str = "Sampled-data against continuous-time") -> Figure:
    """The tracking error of a sampled-data run and of the continuous run, whole and zoomed.

    Panels: both errors over the run; both over ``window``; their difference over ``window``
    at the times the two grids share; the commands ``v`` over the window (the sampled run's
    held command as steps).
    """
    Ts = sampled.extra.get("sampled", {}).get("Ts")
    lab_s = f"sampled, Ts = {Ts:g} s" if Ts else "sampled"
    fig, axes = _figure(4, 1, height=2.2)
    ax0, ax1, ax2, ax3 = axes[:, 0]
    for ax, m_s, m_c in ((ax0, slice(None), slice(None)),
                         (ax1, sampled.window(*window), continuous.window(*window))):
        ax.plot(continuous.time[m_c], continuous.error[m_c], color="C0", lw=1.0,
                label="continuous")
        ax.plot(sampled.time[m_s], sampled.error[m_s], color="C3", lw=0.8, alpha=0.8,
                label=lab_s)
        ax.set_ylabel("e = y - y_d")
        ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
        ax.grid(alpha=0.3)
    ax0.set_title(title)
    ax0.legend(loc="upper right", fontsize="small")
    # difference where the grids meet (no interpolation)
    j = np.clip(np.searchsorted(sampled.time, continuous.time), 0, sampled.time.size - 1)
    same = np.abs(sampled.time[j] - continuous.time) <= 1e-9 * max(1.0, continuous.time[-1])
    same &= continuous.window(*window)
    ax2.plot(continuous.time[same], sampled.error[j[same]] - continuous.error[same],
             color="C2", lw=0.8)
    ax2.set_ylabel("difference")
    ax2.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax2.grid(alpha=0.3)
    m_s, m_c = sampled.window(*window), continuous.window(*window)
    ax3.plot(continuous.time[m_c], continuous["v"][m_c], color="C0", lw=1.0, label="continuous")
    ax3.step(sampled.time[m_s], sampled["v"][m_s], where="post", color="C3", lw=0.6, alpha=0.8,
             label=lab_s)
    ax3.set_ylabel("command v")
    ax3.set_xlabel("time (s)")
    ax3.grid(alpha=0.3)
    for ax in (ax1, ax2, ax3):
        ax.set_xlim(*window)
    fig.tight_layout()
    return fig


def fig_ts_sweep(sweeps, title: str = "Tracking against the sample period") -> Figure:
    """Three log–log panels against ``Ts``, over the sweep's window: ``max |e|``, the largest
    deviation of the error from the continuous run's, and ``max |v|``.

    ``sweeps`` is one :class:`rabc.sampled.TsSweep` or a sequence of them (e.g. with and without
    a computation delay), one line each. The continuous-time level is dashed; a run that
    diverged is marked with × at the top of each panel.
    """
    sweeps = [sweeps] if hasattr(sweeps, "Ts") else list(sweeps)
    fig, axes = _figure(3, 1, height=2.6, sharex=True)
    lo, hi = sweeps[0].window
    panels = (("max_abs_error", f"max |e| over [{lo:g}, {hi:g}] s"),
              ("max_abs_deviation", "max |e - e_continuous|"),
              ("max_abs_v", f"max |v| over [{lo:g}, {hi:g}] s"))
    for ax, (attr, ylabel) in zip(axes[:, 0], panels):
        top = np.nanmax([np.nanmax(getattr(s, attr)) if np.isfinite(getattr(s, attr)).any()
                         else np.nan for s in sweeps])
        for k, sw in enumerate(sweeps):
            val = getattr(sw, attr)
            ok = np.isfinite(val)
            ax.loglog(sw.Ts[ok], val[ok], "o-", color=f"C{k}", lw=1.2, ms=4,
                      label=sw.label or f"sweep {k + 1}")
            if (~ok).any() and np.isfinite(top):
                ax.plot(sw.Ts[~ok], np.full((~ok).sum(), top * 3 * 2.5**k), "x",
                        color=f"C{k}", ms=9, mew=2)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3, which="both")
    cont = sweeps[0].continuous
    axes[0, 0].axhline(cont, color="k", ls="--", lw=1.0, label=f"continuous ({cont:.3g})")
    axes[0, 0].set_title(title + " (× = diverged)")
    axes[0, 0].legend(loc="upper left", fontsize="small")
    axes[-1, 0].set_xlabel("sample period Ts (s)")
    fig.tight_layout()
    return fig
