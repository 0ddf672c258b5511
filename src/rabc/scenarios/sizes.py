"""What a scenario's run would hold, checked when the file is read, before anything is built.

The output grid (``dt`` ≤ ``t_final``, and at most :data:`~rabc.simulation.sizes.MAX_POINTS`
points or :data:`~rabc.simulation.sizes.MAX_BYTES` of signals, counted with a lower bound of
the signals every controller logs: ``x``, ``y_d`` and its ``n`` derivatives, ``z``, ``v`` and
``u``), and an initial state within ``state_bound``: a run that would stop at ``t = 0`` is
refused instead.
"""

from __future__ import annotations

from ..errors import ParameterError
from ..simulation.options import T_FINAL, SampledOptions, SimOptions
from ..simulation.sizes import check_points

__all__ = ["check_run_size", "least_columns"]


def least_columns(order: int) -> int:
    """The fewest signals a run of a plant of ``order`` logs per output point (``3n + 3``)."""
    return 3 * order + 3


def check_run_size(scenario) -> None:
    """Refuse ``[simulation]`` of ``scenario`` when its run would not fit, naming the key
    that makes it so; refuse an ``x0`` outside ``state_bound``."""
    C, T, o = scenario.checker, scenario.t_final, scenario.options
    if o.dt > T:
        raise C.err(("simulation", "dt"), f"must be <= t_final = {T:g}, got {o.dt:g}")
    s = scenario.sampled
    step, key, usual = (o.dt, "dt", SimOptions.dt) if s is None else (s.Ts, "sample_time",
                                                                     SampledOptions.Ts)
    # the key that departs further from an ordinary run (80 s in steps of 0.01 s, or 1 ms)
    blamed = "t_final" if usual / step < T / T_FINAL else key
    try:
        check_points(T, step, columns=least_columns(scenario.order), name=key,
                     substeps=1 if s is None else s.substeps, sampled=s is not None,
                     subject=f"t_final = {T:g}" if blamed == "t_final" else None)
    except ParameterError as exc:
        raise C.err(("simulation", blamed), str(exc)) from None
    bounds = o.bounds([f"x{i + 1}" for i in range(scenario.order)])
    for i, (x, b) in enumerate(zip(scenario.x0, bounds, strict=True)):
        if abs(x) > b:
            raise C.err(("plant", "x0", i),
                        f"{scenario.states[i]}(0) = {x:g} is beyond state_bound = {b:g} of "
                        f"[simulation] (a run stops when a state leaves ±state_bound): it must "
                        f"be within it")
