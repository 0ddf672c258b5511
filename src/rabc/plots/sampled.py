"""Sampled-data runs against continuous ones, tracking against the sample period, and runs of
one loop read through different sensors and estimators."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..errors import InputError
from ._base import figure, scaled_yaxis, time_axis

__all__ = ["fig_output_feedback", "fig_sampled_vs_continuous", "fig_ts_sweep"]


def fig_sampled_vs_continuous(sampled, continuous,
                              window: tuple[float, float] | None = None,
                              title: str = "Sampled-data against continuous-time") -> Figure:
    """The tracking error of a sampled-data run and of the continuous run, whole and zoomed.

    Panels: both errors over the run; both over ``window`` (default: the last 3/8 of the
    run, 50–80 s of an 80 s run); their difference over ``window`` at the times the two grids
    share; the commands ``v`` over the window (the sampled run's held command as steps). The
    title names what the sampled run applied (sample time, method, noise, quantisation,
    saturation, delay).
    """
    o = sampled.options
    lab_s = f"sampled, Ts = {o.Ts:g} s" if getattr(o, "Ts", None) else "sampled"
    t_end = float(continuous.time[-1])
    window = window or (5 * t_end / 8, t_end)
    fig, axes = figure(4, 1, height=2.2, width=7.6)
    ax0, ax1, ax2, ax3 = axes[:, 0]
    ms, mc = sampled.window(*window), continuous.window(*window)
    for ax, m_s, m_c in ((ax0, slice(None), slice(None)), (ax1, ms, mc)):
        ax.plot(continuous.time[m_c], continuous.error[m_c], color="C0", lw=1.0,
                label="continuous")
        ax.plot(sampled.time[m_s], sampled.error[m_s], color="C3", lw=0.8, alpha=0.8,
                label=lab_s)
        scaled_yaxis(ax, np.concatenate([continuous.error[m_c], sampled.error[m_s]]),
                     "e" if ax is ax0 else f"e, {window[0]:g}–{window[1]:g} s")
        ax.grid(alpha=0.3)
    ax0.set_title(f"{title}\n{o.describe()}" if hasattr(o, "describe") else title,
                  fontsize="medium")
    ax0.legend(loc="upper right", fontsize="small")
    # difference where the grids meet (no interpolation)
    j = np.clip(np.searchsorted(sampled.time, continuous.time), 0, sampled.time.size - 1)
    same = np.abs(sampled.time[j] - continuous.time) <= 1e-9 * max(1.0, t_end)
    same &= mc
    diff = sampled.error[j[same]] - continuous.error[same]
    ax2.plot(continuous.time[same], diff, color="C2", lw=0.8)
    scaled_yaxis(ax2, diff, "difference")
    ax2.grid(alpha=0.3)
    ax3.plot(continuous.time[mc], continuous["v"][mc], color="C0", lw=1.0, label="continuous")
    ax3.step(sampled.time[ms], sampled["v"][ms], where="post", color="C3", lw=0.6, alpha=0.8,
             label=lab_s)
    ax3.set_ylabel("command v")
    ax3.set_xlabel("time (s)")
    ax3.grid(alpha=0.3)
    time_axis(ax0, continuous.time)
    ax0.set_xlabel("")
    for ax in (ax1, ax2, ax3):
        if window[1] > window[0]:  # (a run that stopped at its start has no window)
            ax.set_xlim(*window)
    fig.tight_layout()
    return fig


def fig_ts_sweep(sweeps, title: str = "Tracking against the sample period") -> Figure:
    """Three log–log panels against ``Ts``, over the sweep's window: ``max |e|``, the largest
    deviation of the error from the continuous run's, and ``max |v|``.

    ``sweeps`` is one :class:`rabc.simulation.sweep.TsSweep` or a sequence of them (e.g.
    with and without a computation delay), one line each. The continuous-time level is dashed;
    a run that
    diverged is marked with × at the top of each panel.
    """
    sweeps = [sweeps] if hasattr(sweeps, "Ts") else list(sweeps)
    fig, axes = figure(3, 1, height=2.6, sharex=True)
    lo, hi = sweeps[0].window
    panels = (("max_abs_error", f"max |e| over [{lo:g}, {hi:g}] s"),
              ("max_abs_deviation", "max |e - e_continuous|"),
              ("max_abs_v", f"max |v| over [{lo:g}, {hi:g}] s"))
    for ax, (attr, ylabel) in zip(axes[:, 0], panels, strict=True):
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




def fig_output_feedback(results, labels, windows=((0.0, 0.3), (10.0, 11.0)),
                        title: str = "The command and the error with each estimator") -> Figure:
    """Sampled runs of one loop, each read through other sensors or another estimator: one
    row per run, the command ``v`` over each of ``windows`` (as held; the limit dashed in the
    first, and in the others where the command reaches it), then
    ``|e|`` over the run on a log scale (four decades below the largest).

    The first window's panels (the start: an estimator's peaking, up to the limit) and the
    error's share their scale across the rows, so that the rows compare directly; the other
    windows' panels each have their own, so that the command's noise in the steady motion
    shows at its size. ``labels`` name the runs, above each row.

    Examples
    --------
    >>> from rabc import simulate_sampled
    >>> from rabc.study import example2
    >>> r = simulate_sampled(example2.loop("rabc"), 0.2, Ts=1e-3, saturation=20.0)
    >>> fig = fig_output_feedback([r, r], ["a", "b"], windows=((0, 0.05), (0.1, 0.2)))
    >>> len(fig.axes), fig.axes[2].get_yscale()
    (6, 'log')
    """
    results = list(results)
    if not results or len(labels) != len(results):
        raise InputError("fig_output_feedback needs one label per run, and a run")
    nw = len(windows)
    fig, axes = figure(len(results), nw + 1, height=1.75, width=11.0)
    for k in range(1, len(results)):
        for j in (0, nw):
            axes[k, j].sharey(axes[0, j])
    for k, (r, label) in enumerate(zip(results, labels, strict=True)):
        v_max = getattr(r.options, "saturation", None)
        for j, (a, b) in enumerate(windows):
            ax = axes[k, j]
            m = (r.time >= a - 1e-12) & (r.time <= b + 1e-12)
            ax.step(r.time[m], np.asarray(r.signals["v"])[m], where="post", color="C0",
                    lw=0.7)
            if v_max and (j == 0 or np.max(np.abs(np.asarray(r.signals["v"])[m]),
                                           initial=0.0) >= v_max * (1 - 1e-9)):
                for sgn in (-1, 1):
                    ax.axhline(sgn * v_max, color="k", ls="--", lw=0.7)
            ax.set_xlim(a, b)
            ax.set_ylabel("command v")
        ae = axes[k, nw]
        ae.semilogy(r.time, np.maximum(np.abs(r.error), 1e-12), color="C3", lw=0.6)
        ae.set_ylabel("|e|")
        time_axis(ae, r.time)
        axes[k, 0].set_title(label, fontsize="small", loc="left")
        for ax in axes[k]:
            ax.grid(alpha=0.3, which="both")
            ax.tick_params(labelsize="small")
            ax.set_xlabel("time (s)" if k == len(results) - 1 else "")
    top = max(float(np.max(np.abs(r.error))) for r in results)
    if top > 0:  # four decades below the largest error: the zero crossings do not set it
        axes[0, nw].set_ylim(top * 1e-4, top * 2)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
