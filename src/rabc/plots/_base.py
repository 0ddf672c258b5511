"""What every figure shares: Matplotlib figures without pyplot, and an atomic save.

Figures are built on :class:`matplotlib.figure.Figure` directly, so that importing rabc never
selects or starts a GUI backend; saving uses Agg through :meth:`Figure.savefig`.
"""

from __future__ import annotations

import io
import math
from collections.abc import Mapping
from typing import Protocol

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter

from .._io import atomic_write

__all__ = ["Run", "estimate_label", "figure", "png_bytes", "save", "scaled_yaxis", "time_axis"]


class Run(Protocol):
    """What a figure reads of a run: a :class:`rabc.Result` (plots sit above the simulation
    layer, so they name it by what they use)."""

    time: np.ndarray
    signals: Mapping[str, np.ndarray]

#: The paper's symbol of each block of estimates.
_SYMBOLS = {"theta_hat": r"\hat\theta", "Theta_hat": r"\hat\Theta", "eta_hat": r"\hat\eta",
            "D_hat": r"\hat D", "beta_hat": r"\hat\beta"}


def estimate_label(name: str, alias: str | None = None) -> str:
    r"""The paper's 1-based name of an estimate signal, with what it estimates.

    >>> print(estimate_label("theta_hat[0]"), estimate_label("eta_hat[1]", r"$\widehat{m_l b_l}$"))
    $\hat\theta_1$ $\hat\eta_2$ = $\widehat{m_l b_l}$
    """
    base, _, idx = name.partition("[")
    sym = _SYMBOLS.get(base)
    if sym is None:
        return alias or name
    sub = f"_{int(idx.rstrip(']')) + 1}" if idx else ""
    return f"${sym}{sub}$" + (f" = {alias}" if alias else "")


def scaled_yaxis(ax, values, label: str) -> None:
    """Label the y axis ``label (×10^k)`` and its ticks in units of ``10^k`` when the values
    are very small or large, instead of Matplotlib's offset text above the axis (which can
    collide with a title or an inset)."""
    v = np.abs(np.asarray(values, dtype=float).ravel())
    v = v[np.isfinite(v)]
    top = float(v.max()) if v.size else 0.0
    k = math.floor(math.log10(top)) if top > 0 else 0
    if -2 <= k <= 3:
        ax.set_ylabel(label)
        return
    ax.yaxis.set_major_formatter(
        FuncFormatter(lambda y, _: f"{y / 10.0**k:g}".replace("-", "\N{MINUS SIGN}")))
    ax.set_ylabel(f"{label} (×10$^{{{k}}}$)")


def time_axis(ax, time) -> None:
    """``time (s)`` over the run's span (nothing to span for a run of one point)."""
    ax.set_xlabel("time (s)")
    t = np.asarray(time, dtype=float)
    if t.size > 1 and t[-1] > t[0]:
        ax.set_xlim(t[0], t[-1])


def figure(rows: int = 1, cols: int = 1, height: float = 3.2, width: float = 7.0,
           **kw) -> tuple[Figure, object]:
    """A figure with a ``rows × cols`` grid of axes (always a 2-D array)."""
    fig = Figure(figsize=(width, height * rows))
    axes = fig.subplots(rows, cols, squeeze=False, **kw)
    return fig, axes


def save(fig: Figure, path, dpi: int = 120, tight: bool = True) -> None:
    """Write ``fig`` as PNG atomically; ``tight`` trims the margins to what is drawn (which
    draws the figure twice: figures laid out to fit their canvas can skip it)."""
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi, format="png",
                                               bbox_inches="tight" if tight else None))


def png_bytes(fig: Figure, dpi: int = 100) -> bytes:
    """``fig`` as PNG bytes (to embed in a page), its margins trimmed to what is drawn."""
    buf = io.BytesIO()
    fig.savefig(buf, dpi=dpi, format="png", bbox_inches="tight")
    return buf.getvalue()
