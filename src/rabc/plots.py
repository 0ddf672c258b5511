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
    "fig_error_panels",
    "fig_error_inset",
    "fig_certificate",
    "fig_sampled_vs_continuous",
    "fig_ts_sweep",
    "fig_campaign_histograms",
    "fig_campaign_scatter",
]

_LABELS = {
    "theta_hat": r"$\hat\theta$",
    "Theta_hat": r"$\hat\Theta$",
    "eta_hat": r"$\hat\eta$",
    "D_hat": r"$\hat D$",
    "beta_hat": r"$\hat\beta$",
}


def _figure(rows: int = 1, cols: int = 1, height: float = 3.2, **kw):
    fig, axes = plt.subplots(rows, cols, figsize=(7.0, height * rows), squeeze=False, **kw)
    return fig, axes


def save(fig: Figure, path, dpi: int = 120) -> None:
    """Write ``fig`` as PNG atomically, then close it."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png",
                                               bbox_inches="tight"))
    plt.close(fig)


def fig_reference(result: Result, title: str = "Desired trajectory") -> Figure:
    """Fig. 1: the desired trajectory ``y_d``."""
    fig, ax = _figure()
    ax = ax[0, 0]
    ax.plot(result.time, result["yd"], color="C0", label=r"$y_d$")
    ax.set_xlabel("time (s)")
    ax.set_ylabel(r"$y_d$")
    ax.set_title(title)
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
    if window:
        ax.set_xlim(*window)
    if len(results) > 1:
        ax.legend(loc="center left", bbox_to_anchor=(1.01, 0.5))
    elif results[0].controller:
        ax.legend(loc="best")
    fig.tight_layout()
    return fig


def _estimate_names(result: Result) -> list[str]:
    keys = [k for k in result.signals
            if k.startswith(("theta_hat[", "eta_hat[", "Theta_hat[")) or k in ("D_hat", "beta_hat")]
    order = {"theta_hat": 0, "eta_hat": 1, "Theta_hat": 2, "D_hat": 3, "beta_hat": 4}
    return sorted(keys, key=lambda k: (order[k.split("[")[0]], k))


def fig_estimates(result: Result, labels: dict[str, str] | None = None,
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
    fig, axes = _figure(len(names), 1, height=2.0, sharex=True)
    for ax, nm in zip(axes[:, 0], names):
        ax.plot(result.time, result[nm], color="C0", lw=1.2, label="estimate")
        if nm in truth:
            ax.axhline(truth[nm], color="C3", ls="--", lw=1.0, label="true value")
            ax.legend(loc="best", fontsize="small")
        base, _, idx = nm.partition("[")
        ax.set_ylabel(labels.get(nm, _LABELS.get(base, base) + (f"[{idx}" if idx else "")))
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
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=2, frameon=False)
    fig.tight_layout()
    return fig


def _error_axes(ax, r: Result, color: str, label: str | None = None, lw: float = 1.0,
                window: tuple[float, float] | None = None) -> None:
    m = r.window(*window) if window else slice(None)
    ax.plot(r.time[m], r.error[m], color=color, lw=lw, label=label)
    ax.ticklabel_format(axis="y", style="sci", scilimits=(-2, 2))
    ax.grid(alpha=0.3)


def fig_error_panels(results: Sequence[Result],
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
    fig, axes = plt.subplots(rows, cols, figsize=(9.0, 2.9 * rows), squeeze=False,
                             sharex=True)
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


def fig_error_inset(results: Result | Sequence[Result], inset: tuple[float, float] = (50, 80),
                    title: str = "Tracking error",
                    bounds: tuple[float, float] = (0.42, 0.52, 0.54, 0.40)) -> Figure:
    """Figs. 6 and 7: tracking errors over the whole run, with an inset zoomed on ``inset``.

    ``bounds`` places the inset in axes coordinates ``(x0, y0, width, height)``.
    """
    results = [results] if isinstance(results, Result) else list(results)
    fig, ax = _figure(height=3.8)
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


# -- Lyapunov certificate (Theorem 1) ---------------------------------------------------------



def fig_certificate(result: Result, cert, title: str | None = None) -> Figure:
    """The Lyapunov certificate of a run (see :func:`rabc.certificate.certify`).

    Three panels, one time axis:

    1. ``V_n(t)`` of (54) and the cumulative bound (58) (log scale): the solid line must stay
       below the dashed one.
    2. ``V̇_n(t)`` and the pointwise bound (57) (symmetric log scale): again solid below dashed.
    3. The margin of (57), ``bound - V̇``, divided by the scale ``S(t)`` of the terms that
       cancel in ``V̇``. It must stay above the dotted line at ``-tol``; points below it are
       violations and are marked with red crosses.

    Examples
    --------
    >>> from rabc.paper import example1
    >>> from rabc.certificate import certify
    >>> loop = example1.loop("rabc")
    >>> res = loop.simulate(1.0)
    >>> fig = fig_certificate(res, certify(loop, res))
    >>> len(fig.axes)
    3
    """
    if not cert.applies:
        raise ValueError(cert.message)
    t = cert.time
    fig, axes = _figure(3, 1, height=2.3, sharex=True)
    ax1, ax2, ax3 = axes[:, 0]
    tiny = np.finfo(float).tiny
    ax1.semilogy(t, np.maximum(cert.V, tiny), color="C0", lw=1.2, label=r"$V_n(t)$ (54)")
    ax1.semilogy(t, np.maximum(cert.bound_58, tiny), color="C3", ls="--", lw=1.0,
                 label="bound (58)")
    ax1.set_ylabel(r"$V_n$")
    ax1.legend(loc="best", fontsize="small")

    # linear near zero below the typical size of V̇ and the bound
    mags = np.abs(np.concatenate([cert.V_dot, cert.bound_57]))
    mags = mags[np.isfinite(mags) & (mags > 0)]
    lin = float(np.percentile(mags, 10)) if mags.size else 1.0
    ax2.plot(t, cert.V_dot, color="C0", lw=1.0, label=r"$\dot V_n(t)$")
    ax2.plot(t, cert.bound_57, color="C3", ls="--", lw=1.0, label="bound (57)")
    ax2.set_yscale("symlog", linthresh=lin)
    _thin_symlog(ax2, 6)
    ax2.set_ylabel(r"$\dot V_n$")
    ax2.legend(loc="best", fontsize="small")

    from .certificate import ROUNDING_TOLERANCE

    with np.errstate(divide="ignore", invalid="ignore"):
        rel = cert.margin_57 / np.where(cert.scale > 0, cert.scale, np.nan)
    ax3.plot(t, rel, color="C2", lw=1.0, label="(bound − $\\dot V_n$) / S")
    ax3.axhline(-ROUNDING_TOLERANCE, color="k", ls=":", lw=1.0, label="−tol")
    bad = cert.margin_57 < -cert.tol_57
    if bad.any():
        ax3.plot(t[bad], rel[bad], "x", color="C3", ms=5, label="violation")
    ax3.set_yscale("symlog", linthresh=ROUNDING_TOLERANCE)
    _thin_symlog(ax3)
    ax3.set_ylabel("margin of (57)")
    ax3.set_xlabel("time (s)")
    ax3.legend(loc="best", fontsize="small")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    if t.size:
        ax3.set_xlim(t[0], t[-1])
    verdict = "holds" if cert.ok else "fails"
    label = " ".join(s for s in (result.example, result.controller.upper()) if s)
    ax1.set_title(title or f"Lyapunov certificate{' of ' + label if label else ''}: {verdict} "
                  f"(worst margin {cert.worst_margin:.3g} at t = {cert.worst_time:.4g} s)")
    fig.tight_layout()
    return fig


def _thin_symlog(ax, numticks: int = 7) -> None:
    """Few, non-overlapping labelled decades on a symlog axis (by default it labels every one)."""
    from matplotlib.ticker import FixedLocator, NullLocator, SymmetricalLogLocator

    loc = SymmetricalLogLocator(ax.yaxis.get_transform())
    loc.set_params(numticks=numticks)
    lo, hi = ax.get_ylim()
    ticks = [v for v in loc.tick_values(lo, hi) if lo <= v <= hi]
    to_axes = ax.transScale.transform  # data -> scaled (symlog) coordinates
    span = abs(float(to_axes((0, hi))[1] - to_axes((0, lo))[1])) or 1.0
    kept: list[float] = []
    for v in sorted(ticks, key=lambda v: (v != 0, -abs(v))):  # 0 and the extremes first
        y = float(to_axes((0, v))[1])
        if all(abs(y - float(to_axes((0, k))[1])) > 0.08 * span for k in kept):
            kept.append(v)
    ax.yaxis.set_major_locator(FixedLocator(sorted(kept)))
    ax.yaxis.set_minor_locator(NullLocator())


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
