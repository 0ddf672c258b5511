"""The Lyapunov certificate of a run (Theorem 1): ``V`` against its bounds."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ._base import figure

__all__ = ["fig_certificate"]


def fig_certificate(result, cert, title: str | None = None) -> Figure:
    """The Lyapunov certificate of a run (see :func:`rabc.certify`).

    Three panels, one time axis:

    1. ``V_n(t)`` of (54) and the cumulative bound (58) (log scale): the solid line must stay
       below the dashed one.
    2. ``V̇_n(t)`` and the pointwise bound (57) (symmetric log scale): again solid below dashed.
    3. The margin of (57), ``bound - V̇``, divided by the scale ``S(t)`` of the terms that
       cancel in ``V̇``. It must stay above the dotted line at ``-tol``; points below it are
       violations and are marked with red crosses.

    Examples
    --------
    >>> from rabc import certify
    >>> from rabc.study import example1
    >>> loop = example1.loop("rabc")
    >>> res = loop.simulate(1.0)
    >>> fig = fig_certificate(res, certify(loop, res))
    >>> len(fig.axes)
    3
    """
    if not cert.applies:
        raise ValueError(cert.message)
    t = cert.time
    fig, axes = figure(3, 1, height=2.3, sharex=True)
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

    tol = cert.rounding_tolerance
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = cert.margin_57 / np.where(cert.scale > 0, cert.scale, np.nan)
    ax3.plot(t, rel, color="C2", lw=1.0, label="(bound − $\\dot V_n$) / S")
    ax3.axhline(-tol, color="k", ls=":", lw=1.0, label="−tol")
    bad = cert.margin_57 < -cert.tol_57
    if bad.any():
        ax3.plot(t[bad], rel[bad], "x", color="C3", ms=5, label="violation")
    ax3.set_yscale("symlog", linthresh=tol)
    _thin_symlog(ax3)
    ax3.set_ylabel("margin of (57)")
    ax3.set_xlabel("time (s)")
    ax3.legend(loc="best", fontsize="small")
    for ax in (ax1, ax2, ax3):
        ax.grid(alpha=0.3)
    if t.size:
        ax3.set_xlim(t[0], t[-1])
    verdict = "holds" if cert.ok else "fails"
    label = result.controller.upper()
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


