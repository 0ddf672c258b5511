"""What building a controller costs, predicted from the plant's order.

Backstepping differentiates each virtual control ``α_{i-1}`` once more at every step, so the
expressions, and the time CasADi takes to build them (the synthesis and the closed loop's
functions), grow geometrically with the order ``n``: about threefold per order (and the memory:
216 MB at n = 8, 646 MB at n = 9, 1.8 GB at n = 10). The table
:data:`BUILD_SECONDS` is measured (processor time, one core) on a chain plant with one unknown
parameter, ``ẋ_i = x_{i+1} + θ sin(x_i)``, the RABC law (the heaviest of the designs); more
unknown parameters cost more. Above :data:`MAX_ORDER` a controller would take minutes and
gigabytes to build: a scenario file is refused with the estimate.

Examples
--------
>>> round(build_seconds(2), 2)
0.05
>>> build_seconds(MAX_ORDER + 1) > 60.0
True
"""

from __future__ import annotations

import math

__all__ = ["BUILD_SECONDS", "MAX_ORDER", "build_seconds", "describe_build", "order_problem"]

#: Processor seconds to synthesise the controller and build the closed loop, by order
#: (``benchmarks/scaling``'s chain with one parameter, ``Scenario.loop()``).
BUILD_SECONDS = {2: 0.05, 3: 0.06, 4: 0.09, 5: 0.17, 6: 0.40, 7: 1.16, 8: 3.35, 9: 13.9,
                 10: 45.9}
#: The highest order a scenario file may have.
MAX_ORDER = 10


def build_seconds(order: int) -> float:
    """The predicted seconds of building a controller of ``order`` (beyond the table: its last
    growth per order, compounded)."""
    top = max(BUILD_SECONDS)
    if order <= top:
        return BUILD_SECONDS[max(order, min(BUILD_SECONDS))]
    rate = BUILD_SECONDS[top] / BUILD_SECONDS[top - 1]
    try:
        return BUILD_SECONDS[top] * rate ** (order - top)
    except OverflowError:  # an order in the hundreds: more seconds than a float holds
        return math.inf


def describe_build(order: int) -> str:
    """The estimate in words.

    >>> describe_build(8)
    'building the controller of an order-8 plant takes about 3.4 s (about 3.3× more per order)'
    >>> describe_build(1000).split(" (")[0]
    'building the controller of an order-1000 plant takes longer than a float can count'
    """
    top = max(BUILD_SECONDS)
    rate = BUILD_SECONDS[top] / BUILD_SECONDS[top - 1]
    need = build_seconds(order)
    if not math.isfinite(need):
        took = "longer than a float can count"
    else:
        took = f"about {need:.2g} s" if need < 100 or need >= 1e6 else \
            f"about {round(need, -1):.0f} s"
    return (f"building the controller of an order-{order} plant takes {took} "
            f"(about {rate:.1f}× more per order)")


def order_problem(order: int) -> str | None:
    """Why a plant of ``order`` is refused (``None``: it is not).

    >>> for part in order_problem(12).split(": "):
    ...     print(part)
    must be <= 10, got 12
    building the controller of an order-12 plant takes about 500 s (about 3.3× more per order)
    """
    if order <= MAX_ORDER:
        return None
    return f"must be <= {MAX_ORDER}, got {order}: {describe_build(order)}"
