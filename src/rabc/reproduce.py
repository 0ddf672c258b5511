"""The paper's comparative study (§IV): runs, metrics and figures."""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path

from . import plots
from ._io import ensure_writable_dir
from .paper import EXAMPLES
from .result import Result, write_metrics_csv

__all__ = ["run_example", "reproduce", "SIM_OPTIONS"]

#: Integrator settings of the study (CVODES BDF with the exact Jacobian).
SIM_OPTIONS = {"dt": 0.01, "rtol": 1e-8, "atol": 1e-10}


def run_example(example: int, controllers: Iterable[str] | None = None,
                progress: Callable[[str], None] | None = None, **sim) -> dict[str, Result]:
    """Simulate Example ``example`` (1 or 2) with each of its controllers.

    Returns a controller name → :class:`Result` dict, in the paper's order.
    """
    if example not in EXAMPLES:
        raise ValueError(f"example must be 1 or 2, got {example!r}")
    mod = EXAMPLES[example]
    available = mod.controllers()
    names = list(controllers or [c for c in mod.CONTROLLERS if c in available])
    opts = {**SIM_OPTIONS, **sim}
    out = {}
    for name in names:
        if progress:
            progress(f"Example {example}: {name.upper()}")
        loop = mod.loop(name)
        out[name] = loop.simulate(mod.T_FINAL, example=f"example{example}", **opts)
    return out


def _figures_example1(res: dict[str, Result], out: Path) -> list[str]:
    r = res["rabc"]
    written = []
    figs = {
        "fig1.png": plots.fig_reference(r),
        "fig4.png": plots.fig_estimates(
            r, labels={"theta_hat[0]": r"$\hat a$", "eta_hat[0]": r"$\hat b_r$",
                       "Theta_hat[0]": r"$\hat\Theta$"},
            truth={"theta_hat[0]": 1.0, "eta_hat[0]": 1.0}),
        "fig5.png": plots.fig_control(r),
        "example1_error.png": plots.fig_tracking_error(
            r, title="Example 1: tracking error of RABC"),
    }
    for name, fig in figs.items():
        plots.save(fig, out / name)
        written.append(name)
    return written


def _figures_example2(res: dict[str, Result], out: Path) -> list[str]:
    r = res["rabc"]
    written = []
    figs = {
        "fig8.png": plots.fig_estimates(
            r, labels={"theta_hat[0]": r"$\hat\sigma$", "eta_hat[0]": r"$\widehat{m_r b_r}$",
                       "eta_hat[1]": r"$\widehat{m_l b_l}$", "Theta_hat[0]": r"$\hat\Theta_1$",
                       "Theta_hat[1]": r"$\hat\Theta_2$"},
            truth={"theta_hat[0]": 3.0, "eta_hat[0]": 5.0, "eta_hat[1]": -3.0}),
        "fig9.png": plots.fig_control(r),
        "example2_error.png": plots.fig_tracking_error(
            r, title="Example 2: tracking error of RABC"),
    }
    for name, fig in figs.items():
        plots.save(fig, out / name)
        written.append(name)
    return written


def reproduce(out: str | Path = "rabc-out", examples: Iterable[int] = (1, 2),
              progress: Callable[[str], None] | None = None) -> dict[int, dict[str, Result]]:
    """Run the study and write ``metrics.csv`` and the figures into ``out``."""
    out = ensure_writable_dir(out)
    results: dict[int, dict[str, Result]] = {}
    for ex in examples:
        results[ex] = run_example(ex, progress=progress)
    for ex, res in results.items():
        if progress:
            progress(f"Example {ex}: figures")
        (_figures_example1 if ex == 1 else _figures_example2)(res, out)
    write_metrics_csv(out / "metrics.csv", [r for res in results.values() for r in res.values()])
    return results
