"""Every figure rabc draws, split by what it shows; each function returns a Matplotlib Figure.

The figures take Results, certificates and arrays, never call ``plt.show()`` and never select a
Matplotlib backend; :func:`save` writes one atomically.
"""

import importlib

#: Where each figure function lives: a submodule (and Matplotlib) is imported when one of its
#: functions is first used, so that ``import rabc`` does not import Matplotlib.
_WHERE = {
    "save": "_base", "png_bytes": "_base",
    "fig_acceptance_histograms": "acceptance", "fig_draws_pass_fail": "acceptance",
    "fig_campaign_histograms": "campaign", "fig_campaign_scatter": "campaign",
    "fig_certificate": "certificate",
    "fig_design_runs": "compare", "fig_error_vs_omega": "compare",
    "fig_tradeoff_front": "compare",
    "fig_sampled_vs_continuous": "sampled", "fig_ts_sweep": "sampled",
    "fig_output_feedback": "sampled",
    "fig_control": "time", "fig_error_panels": "time", "fig_error_zoom": "time",
    "fig_estimates": "time", "fig_reference": "time", "fig_result": "time",
    "fig_runs_error_command": "time", "fig_tracking_error": "time",
    "fig_before_after": "tuning", "fig_sobol_indices": "tuning",
    "fig_tune_convergence": "tuning",
}


def __getattr__(name: str):
    where = _WHERE.get(name)
    if where is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{where}", __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


__all__ = [
    "fig_acceptance_histograms",
    "fig_before_after",
    "fig_campaign_histograms",
    "fig_campaign_scatter",
    "fig_certificate",
    "fig_control",
    "fig_design_runs",
    "fig_draws_pass_fail",
    "fig_error_panels",
    "fig_error_vs_omega",
    "fig_error_zoom",
    "fig_estimates",
    "fig_output_feedback",
    "fig_reference",
    "fig_result",
    "fig_runs_error_command",
    "fig_sampled_vs_continuous",
    "fig_sobol_indices",
    "fig_tracking_error",
    "fig_tradeoff_front",
    "fig_ts_sweep",
    "fig_tune_convergence",
    "png_bytes",
    "save",
]
