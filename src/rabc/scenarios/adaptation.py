"""The ``[controller.adaptation]`` table: robust modifications of the adaptation laws.

::

    [controller.adaptation]
    deadband = "auto"        # or a number (or one per step): the threshold d_i on z_i
    leakage = 0.0            # ℓ of the σ-modification, per second
    Theta_law = "compensate" # the Θ̂ laws under noise: "compensate" or "deadband"
    br_max = 10.0            # declared bounds of the dead band: b_r in [0, br_max],
    bl_min = -10.0           # b_l in [bl_min, 0]; they bound the dead-zone estimates

``"auto"`` sets the threshold from the declared measurement noise of a sampled scenario
(``[simulation] noise``) and the gains (:mod:`rabc.design.adaptation`); a continuous scenario
declares no noise, so there ``"auto"`` is the unmodified law. The ``Θ̂`` laws subtract the
mean rate the declared noise drives (``Theta_law = "compensate"``, the default) or stop
below the threshold like the others (``"deadband"``). With the table, the dead-zone
estimates of ``known_slopes`` and ``symmetric`` are projected into the box of the declared
bounds; without ``br_max`` and ``bl_min`` the bounds default to twice the wider of the file's
breakpoints, ``br_max = -bl_min = 2 max(br, -bl)`` (``symmetric``: ``b <= min(br_max,
-bl_min)``). ``all_unknown`` has its box from ``m_min``, ``m_max`` and ``b_max`` already.
A sampled scenario (``sample_time`` set) boxes the dead-zone estimates even without the
table, with the default bounds; a continuous one without it keeps the paper's law. A law that
reads an EKF's estimate from some of the states only has ``deadband = "auto"`` unless the file
sets it (``deadband = 0`` turns it off).
"""

from __future__ import annotations

from ..design.adaptation import THETA_LAWS, Adaptation
from . import measurement as _measurement
from .locations import isnum

__all__ = ["ADAPTATION_KEYS", "deadband_setting", "deadzone_box", "default_bounds", "parse",
           "spec"]

ADAPTATION_KEYS = ("deadband", "leakage", "Theta_law", "br_max", "bl_min")


def parse(C, ctl: dict, n: int, deadzone: dict) -> dict | None:
    """The checked table (``None`` when the file has none)."""
    path = ("controller", "adaptation")
    if "adaptation" not in ctl:
        return None
    raw = C.table({"controller": ctl}, path, ADAPTATION_KEYS)
    out: dict = {"deadband": None, "leakage": 0.0, "Theta_law": "compensate"}
    db = raw.get("deadband")
    if db is None:
        pass  # unset: resolved by deadband_setting
    elif isinstance(db, str):
        out["deadband"] = C.string(db, path + ("deadband",), ("auto",))
    elif isnum(db):
        out["deadband"] = C.number(db, path + ("deadband",), lo=0)
    else:
        out["deadband"] = C.numbers(db, path + ("deadband",), n, lo=0)
    if "leakage" in raw:
        out["leakage"] = C.number(raw["leakage"], path + ("leakage",), lo=0)
    if "Theta_law" in raw:
        out["Theta_law"] = C.string(raw["Theta_law"], path + ("Theta_law",), THETA_LAWS)
    given = [k for k in ("br_max", "bl_min") if k in raw]
    if given and deadzone["model"] == "all_unknown":
        raise C.err(path + (given[0],), "model = 'all_unknown' has its box from m_min, m_max "
                                        "and b_max in [plant.deadzone]")
    if len(given) == 1:
        raise C.err(path, f"{given[0]} needs {'bl_min' if given[0] == 'br_max' else 'br_max'}"
                          " too (the declared bounds of the dead band)")
    wide, _ = default_bounds(deadzone)
    out["br_max"] = (C.number(raw["br_max"], path + ("br_max",), lo=0) if given else wide)
    out["bl_min"] = (C.number(raw["bl_min"], path + ("bl_min",), hi=0) if given else -wide)
    return out


def deadband_setting(sc):
    """The dead-band of a scenario's adaptation laws: the file's ``deadband``, else ``"auto"``
    when the law reads an EKF's estimate from some of the states only (the band then follows
    the filter's covariance), else 0."""
    a = sc.adaptation
    if a is not None and a["deadband"] is not None:
        return a["deadband"]
    est = sc.estimator
    partial = sc.measurement is not None and not sc.measurement.every_state(sc.states)
    return "auto" if est.type == "ekf" and partial else 0.0


def spec(sc) -> Adaptation | None:
    """The :class:`~rabc.design.adaptation.Adaptation` of a scenario (``"auto"`` resolved;
    ``None``: neither the table nor a default from the estimator, the law's own)."""
    a = sc.adaptation
    db = deadband_setting(sc)
    if a is None:
        if db != "auto":
            return None
        a = {"leakage": 0.0, "Theta_law": "compensate"}
    if db == "auto":
        return Adaptation(noise=_measurement.deadband_noise(sc), leakage=a["leakage"],
                          Theta_law=a["Theta_law"])
    return Adaptation(deadband=db, leakage=a["leakage"], Theta_law=a["Theta_law"])


def default_bounds(deadzone: dict) -> tuple[float, float]:
    """The declared bounds of the dead band a file leaves unset: ``br_max = -bl_min =
    2 max(br, -bl)``."""
    wide = 2.0 * max(deadzone["br"], -deadzone["bl"])
    return wide, -wide


def deadzone_box(sc) -> dict:
    """Keyword arguments of the dead-zone model's box: from the table, or, for a sampled
    scenario without it, the default bounds (:func:`default_bounds`); empty for a continuous
    scenario without the table (the paper's unprojected law)."""
    a, model = sc.adaptation, sc.deadzone["model"]
    if model == "all_unknown" or (a is None and sc.sampled is None):
        return {}
    br_max, bl_min = (a["br_max"], a["bl_min"]) if a is not None else default_bounds(
        sc.deadzone)
    if model == "symmetric":
        return {"b_max": min(br_max, -bl_min)}
    return {"br_max": br_max, "bl_min": bl_min}
