"""The Lyapunov certificate of a run (Theorem 1): ``V`` against its bounds."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from ..errors import InputError
from ._base import figure, scaled_yaxis, time_axis

__all__ = ["fig_certificate"]


def fig_certificate(result, cert, title: str | None = None) -> Figure:
    """The Lyapunov certificate of a run (see :func:`rabc.certify`).

    Three panels, one time axis, each labelled with what must hold:

    1. ``V_n(t)``, the Lyapunov function (54), and the cumulative bound (58),
       ``V_n(0) + Σ (c_i / k_si) ∫ δ_i`` (log scale): the solid line stays below the dashed.
    2. The slack of the pointwise bound (57), ``bound(57) − V̇_n`` (log scale), and the
       rounding tolerance ``√ε · S(t)``, where ``S(t)`` is the sum of the magnitudes of the
       terms of ``V̇_n`` that cancel. (57) holds where the slack is positive, or negative by
       less than the tolerance; points where it is negative are marked at the bottom (grey:
       within the tolerance; red crosses: violations).
    3. The share of the growth that (58) allows which ``V_n`` used,
       ``(V_n(t) − V_n(0)) / (bound(58)(t) − V_n(0))`` (linear scale): it stays at most 1;
       below 0, ``V_n`` is under its start.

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
        raise InputError(cert.message)
    t = cert.time
    tiny = np.finfo(float).tiny
    fig, axes = figure(3, 1, height=2.4, width=7.6, sharex=True)
    ax1, ax2, ax3 = axes[:, 0]

    ax1.semilogy(t, np.maximum(cert.V, tiny), color="C0", lw=1.2,
                 label=r"$V_n(t)$, the Lyapunov function (54)")
    ax1.semilogy(t, np.maximum(cert.bound_58, tiny), color="C3", ls="--", lw=1.0,
                 label=r"bound (58): $V_n(0) + \sum_i (c_i/k_{si}) \int_0^t \delta_i$")
    ax1.set_ylabel(r"$V_n$")
    ax1.legend(loc="center right", fontsize="small")  # between V_n and the bound

    slack, tol = cert.margin_57, cert.tol_57
    pos = slack > 0
    ax2.semilogy(t, np.where(pos, slack, np.nan), color="C0", lw=1.0,
                 label=r"slack of (57): bound $-\ \dot V_n$")
    ax2.semilogy(t, np.maximum(tol, tiny), color="k", ls=":", lw=1.0,
                 label=r"rounding tolerance $\sqrt{\varepsilon}\,S(t)$, $S$: the size of the "
                       r"terms of $\dot V_n$")
    floor = ax2.get_ylim()[0]
    near = ~pos & (slack >= -tol)
    bad = slack < -tol
    if near.any():
        ax2.plot(t[near], np.full(near.sum(), floor), "|", color="0.5", ms=6,
                 label="slack ≤ 0, within the tolerance")
    if bad.any():
        ax2.plot(t[bad], np.full(bad.sum(), floor), "x", color="C3", ms=6,
                 label="violation of (57)")
    ax2.set_ylim(bottom=floor)
    ax2.set_ylabel("(57): slack")
    ax2.legend(loc="best", fontsize="small")

    g = cert.growth_58
    ax3.plot(t, g, color="C2", lw=1.0,
             label=r"$(V_n(t) - V_n(0))\,/\,(\mathrm{bound}_{58}(t) - V_n(0))$, at most 1")
    if np.nanmax(g, initial=-np.inf) > 0.5:
        ax3.axhline(1.0, color="C3", ls="--", lw=1.0, label="bound (58)")
    scaled_yaxis(ax3, g[np.isfinite(g)], "(58): growth used")
    ax3.legend(loc="best", fontsize="small")
    for ax in axes[:, 0]:
        ax.grid(alpha=0.3)
    time_axis(ax3, t)
    verdict = "holds" if cert.ok else "fails"
    label = result.controller_label
    ax1.set_title(title or f"Lyapunov certificate{' of ' + label if label else ''}: {verdict} "
                  f"(worst slack of (57) {cert.worst_margin:.3g} at t = {cert.worst_time:.4g} s)")
    fig.tight_layout()
    return fig
