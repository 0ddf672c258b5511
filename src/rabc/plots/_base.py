"""What every figure shares: Matplotlib figures without pyplot, and an atomic save.

Figures are built on :class:`matplotlib.figure.Figure` directly, so that importing rabc never
selects or starts a GUI backend; saving uses Agg through :meth:`Figure.savefig`.
"""

from __future__ import annotations

from matplotlib.figure import Figure

from .._io import atomic_write

__all__ = ["figure", "save", "LABELS"]

#: Axis labels of estimates by block name (1-based paper names are added per entry).
LABELS = {
    "theta_hat": r"$\hat\theta$",
    "Theta_hat": r"$\hat\Theta$",
    "eta_hat": r"$\hat\eta$",
    "D_hat": r"$\hat D$",
    "beta_hat": r"$\hat\beta$",
}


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
