"""Controller fields a scenario leaves unset, sized from the ranges the file declares.

The defaults of :class:`~rabc.design.rabc.RABC` suit the paper's normalised plants, where every
state is of order one. A plant in its own units declares its sizes: the box of each unknown
parameter, the dead band, the box of ``Θ`` (``Theta_max``), the operating region
(``[simulation] state_bound``). A field the file does not set follows them (every rule is in
the units of the quantity it sizes):

========================  ===============================================  =====================
field                     derived value                                    unit
========================  ===============================================  =====================
``width_theta[j]``        1 % of the box ``[min, max]`` of ``θ_j``          that of ``θ_j``
``width_Theta[i]``        1 % of ``[Theta_min_i, Theta_max_i]``, when the    that of ``ẋ_i``
                          file sets ``Theta_max``
``width_eta[j]``          1 % of the box of ``η_j``, when the dead-zone     that of ``v``
                          model has one
``eps``                   1 % of the file's dead band ``br - bl``           that of ``v``
                          (``all_unknown``: of ``2 b_max``)
``delta`` (``δ_i(t)``)    ``B_i / (t² + 1)``, ``B_i`` the ``state_bound``     that of ``x_i``
                          of ``x_i`` (steps without one: the default)
========================  ===============================================  =====================

A value the file sets is used as written; a field with no declared range keeps its default.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..design.adaptation import NOISE_FACTOR
from ..design.registry import CONTROLLER_TYPES
from ..model.delta import Delta
from . import adaptation as _adaptation
from .specs import spec_info

__all__ = ["FRACTION", "derived_fields", "describe_sizes"]

#: the share of a declared range a margin or blend width takes
FRACTION = 0.01


def derived_fields(sc, accepted) -> dict[str, tuple[object, str]]:
    """``{field: (value, rule)}`` for the fields of ``[controller]`` that the file does not set
    and that follow from its declared ranges; ``accepted`` holds the fields the controller type
    has."""
    ctl, out = sc.controller_fields, {}

    def want(name):
        return name in accepted and name not in ctl

    pct = f"{FRACTION:.0%}"
    if want("width_theta"):
        spans = [t.max - t.min for t in sc.theta]
        if all(s > 0 for s in spans):
            out["width_theta"] = ([FRACTION * s for s in spans],
                                  f"{pct} of each box [min, max] of θ")
    if want("width_Theta") and "Theta_max" in ctl:
        n = sc.order
        hi = np.broadcast_to(np.asarray(ctl["Theta_max"], float), (n,))
        lo = np.broadcast_to(np.asarray(ctl.get("Theta_min", 0.0), float), (n,))
        if np.all(hi > lo):
            out["width_Theta"] = ([float(FRACTION * s) for s in hi - lo],
                                  f"{pct} of [Theta_min, Theta_max]")
    if want("width_eta"):
        dzm = sc.deadzone_model()
        if dzm.eta_min is not None and np.all(dzm.eta_max > dzm.eta_min):
            out["width_eta"] = ([float(FRACTION * s) for s in dzm.eta_max - dzm.eta_min],
                                f"{pct} of each box of η (the dead-zone model's)")
    if want("eps"):
        dz = sc.deadzone
        band = 2 * dz["b_max"] if dz["model"] == "all_unknown" else dz["br"] - dz["bl"]
        if band > 0:
            out["eps"] = (FRACTION * band, f"{pct} of the dead band "
                                           + ("2 b_max" if dz["model"] == "all_unknown"
                                              else "br - bl"))
    if want("delta") and "state_bound" in sc.data.get("simulation", {}):
        sb = sc.options.state_bound
        bounds = [sb.get(f"x{i + 1}") if isinstance(sb, Mapping) else sb for i in range(sc.order)]
        if any(b is not None for b in bounds):
            out["delta"] = ([Delta() if b is None else Delta(float(b), 1.0, 1.0)
                             for b in bounds],
                            "B_i / (t² + 1), B_i the state_bound of x_i")
    return out


def _vec(v) -> str:
    a = np.atleast_1d(np.asarray(v, dtype=float))
    return f"{a[0]:.4g}" if a.size == 1 else "[" + ", ".join(f"{x:.4g}" for x in a) + "]"


def describe_sizes(sc, law) -> list[str]:
    """The sizes the built controller ``law`` uses, each with its unit and where it came from
    (``file``, ``derived: …`` from the declared ranges, ``default``), one line each."""
    hints, _, _ = spec_info(CONTROLLER_TYPES[sc.controller_type])
    rules = derived_fields(sc, hints)
    d, ctl = law.params.defaults, sc.controller_fields

    def src(*names):
        for nm in names:
            if nm in ctl:
                return "file"
            if nm in rules:
                return "derived: " + rules[nm][1]
        return "default"

    out = []
    if "delta_a3" in d:
        def delta(t):
            v = d["delta_a3"] / (d["delta_a1"] * t * t + d["delta_a2"])
            return v + d["delta_min"] if "delta_min" in d else v

        out.append(f"δ_i(t) (unit of x_i): δ(0) = {_vec(delta(0.0))}, δ(t_final = "
                   f"{sc.t_final:g} s) = {_vec(delta(sc.t_final))} ({src('delta', 'delta_min')})")
    units = {"Theta_max": "unit of ẋ_i", "eps": "unit of v", "width_theta": "unit of θ_j",
             "width_Theta": "unit of ẋ_i", "width_eta": "unit of η_j"}
    for nm, unit in units.items():
        if nm in d:
            out.append(f"{nm} ({unit}): {_vec(d[nm])} ({src(nm)})")
    db = _adaptation.deadband_setting(sc)
    if (sc.adaptation is not None or db == "auto") and "deadband" in d:
        if db == "auto":
            sigma = d["noise"]
            where = {"ekf": "the EKF's settled standard deviation",
                     "high-gain": "the sensor's on the first state"}.get(sc.estimator.type,
                                                              "[simulation] noise")
            out.append(f"dead-band (auto): d_i = {NOISE_FACTOR:g} σ_(z_i) from the declared "
                       f"noise σ = {_vec(sigma)} ({where}); d_1 = "
                       f"{NOISE_FACTOR * sigma[0]:.4g} (unit of x_1)" if np.any(sigma > 0) else
                       "dead-band (auto): none (no declared measurement noise)")
        else:
            out.append(f"dead-band: {_vec(d['deadband'])} (file)")
    if sc.sampled is not None:
        out.append(f"Ts = {sc.sampled.Ts:g} s (file)")
    if "omega_n" in d:
        how = ("file" if "omega_n" in ctl else
               "derived: " + ("omega_scale × " if "omega_scale" in ctl else "")
               + "the stable default of k and ζ")
        out.append(f"filters: ω_n = {_vec(d['omega_n'])} rad/s ({how}), "
                   f"ζ = {_vec(d['zeta'])} ({src('zeta')})")
    return out
