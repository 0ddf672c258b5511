"""The loop's fastest rates against the sample rate of a digital controller.

A continuous design run on a zero-order hold every ``Ts`` seconds behaves like its continuous
self only while its fastest rates stay well below the sample rate ``1/Ts``. This module reads
them from a synthesised law's parameters, without running it:

- the backstepping gains ``k_i`` (``ż_i = −k_i z_i + …``), against ``1/Ts``;
- the robust terms' gain near ``z_i = 0``, ``∂α_is2/∂z_i = k_s,i Θ̂_i² / δ_i(t)`` (from
  ``α_is2 = k_s z Θ̂² / (k_s z tanh(z/δ) Θ̂ + δ)``), which grows as ``δ_i(t) =
  a3/(a1 t² + a2) (+ δ_min)`` decays; with ``Θ̂_i`` at the top of its box ``Theta_max`` (the
  worst case the projection allows), the time it passes ``1/Ts`` and the floor ``δ_min ≥
  k_s Θ_max² Ts`` that keeps it below;
- CF-RABC's filter frequencies ``ω_n``, against Nyquist ``π/Ts``.

Examples
--------
>>> from rabc.study import example2
>>> lines = rate_check(example2.loop("rabc").law, 0.1, 80.0)
>>> print(lines[0].split(": ")[0])
gain k[1] = 200 /s is above the sample rate 1/Ts = 10 /s
"""

from __future__ import annotations

import math

import numpy as np

from .. import _validate as V

__all__ = ["rate_check", "robust_gain_crossing"]


def robust_gain_crossing(ks: float, Theta_max: float, a3: float, a1: float, a2: float,
                         delta_min: float, Ts: float) -> float | None:
    """The first time ``t >= 0`` at which ``k_s Θ_max² / δ(t)`` exceeds ``1/Ts`` (``None``:
    never), ``δ(t) = a3/(a1 t² + a2) + δ_min``.

    >>> round(robust_gain_crossing(1.0, 60.0, 5000.0, 1.0, 1.0, 0.0, 1e-3), 2)  # δ = 3.6
    37.25
    >>> robust_gain_crossing(1.0, 60.0, 5000.0, 1.0, 1.0, 4.0, 1e-3) is None
    True
    """
    need = ks * Theta_max ** 2 * Ts  # the gain stays below 1/Ts while δ(t) > need
    if delta_min >= need:
        return None
    t2 = (a3 / (need - delta_min) - a2) / a1
    return 0.0 if t2 <= 0 else math.sqrt(t2)


def rate_check(law, Ts: float, t_final: float) -> list[str]:
    """One line for each of the law's rates that does not fit the sample period ``Ts`` (an
    empty list: they all do), each with what to change."""
    Ts, t_final = V.positive("Ts", Ts), V.positive("t_final", t_final)
    d, out, fs = law.params.defaults, [], 1.0 / Ts
    for i, k in enumerate(np.atleast_1d(d.get("k", []))):
        if k > fs:
            out.append(f"gain k[{i + 1}] = {k:g} /s is above the sample rate 1/Ts = {fs:g} /s: "
                       f"lower it below {fs:g} or sample faster (Ts < {1 / k:.3g} s)")
    if "delta_a3" in d and "k_s" in d and "Theta_max" in d:
        n = len(d["k_s"])
        dmin = np.broadcast_to(np.asarray(d.get("delta_min", 0.0), float), (n,))
        for i in range(n):
            th = float(d["Theta_max"][i])
            t = robust_gain_crossing(float(d["k_s"][i]), th, float(d["delta_a3"][i]),
                                     float(d["delta_a1"][i]), float(d["delta_a2"][i]),
                                     float(dmin[i]), Ts)
            if t is not None and t <= t_final:
                need = float(d["k_s"][i]) * th ** 2 * Ts
                out.append(f"at Ts = {Ts:g} s the robust term's gain k_s Θ̂²/δ(t) of step "
                           f"{i + 1} (Θ̂ at Theta_max = {th:g}) passes 1/Ts at t = {t:.3g} s: "
                           f"delta_min >= {need:.3g} keeps it below (or a lower Theta_max "
                           "or k_s)")
    nyq = math.pi / Ts
    for i, w in enumerate(np.atleast_1d(d.get("omega_n", []))):
        if w >= nyq:
            out.append(f"filter frequency omega_n[{i + 1}] = {w:g} rad/s is above Nyquist "
                       f"π/Ts = {nyq:.3g} rad/s: set omega_n below it")
    return out
