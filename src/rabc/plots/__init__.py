"""Every figure rabc draws, split by what it shows; each function returns a Matplotlib Figure.

The figures take Results, certificates and arrays, never call ``plt.show()`` and never select a
Matplotlib backend; :func:`save` writes one atomically.
"""

from ._base import save
from .campaign import fig_campaign_histograms, fig_campaign_scatter
from .certificate import fig_certificate
from .compare import fig_design_runs, fig_error_vs_omega
from .sampled import fig_sampled_vs_continuous, fig_ts_sweep
from .time import (
                   fig_control,
                   fig_error_panels,
                   fig_error_zoom,
                   fig_estimates,
                   fig_reference,
                   fig_result,
                   fig_tracking_error,
)
from .tuning import fig_before_after, fig_sobol_indices, fig_tune_convergence

__all__ = [
    "fig_before_after",
    "fig_campaign_histograms",
    "fig_campaign_scatter",
    "fig_certificate",
    "fig_control",
    "fig_design_runs",
    "fig_error_panels",
    "fig_error_vs_omega",
    "fig_error_zoom",
    "fig_estimates",
    "fig_reference",
    "fig_result",
    "fig_sobol_indices",
    "fig_sampled_vs_continuous",
    "fig_tracking_error",
    "fig_ts_sweep",
    "fig_tune_convergence",
    "save",
]
