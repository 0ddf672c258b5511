"""``[plant.deadzone]``: the true dead-zone and what the controller knows of it."""

from __future__ import annotations

from .locations import Checker

__all__ = ["DEADZONE_KEYS", "DEADZONE_MODELS", "parse_deadzone"]

DEADZONE_KEYS = ("mr", "ml", "br", "bl", "model", "m_min", "m_max", "b_max")
DEADZONE_MODELS = ("symmetric", "known_slopes", "all_unknown")


def parse_deadzone(C: Checker, data: dict, nominal: bool) -> dict:
    """The checked table: ``mr``, ``ml``, ``br``, ``bl``, ``model`` (and the estimate box of
    ``all_unknown``). ``nominal``: the file as written (a drawn copy may break the symmetry
    the controller's model was built on, and changes the plant only)."""
    path = ("plant", "deadzone")
    dz = C.table(data, path, DEADZONE_KEYS, ("mr", "ml", "br", "bl", "model"))
    mr = C.number(dz["mr"], path + ("mr",), lo=0, lo_open=True)
    ml = C.number(dz["ml"], path + ("ml",), lo=0, lo_open=True)
    br = C.number(dz["br"], path + ("br",), lo=0)
    bl = C.number(dz["bl"], path + ("bl",), hi=0)
    model = C.string(dz["model"], path + ("model",), DEADZONE_MODELS)
    extra = [k for k in ("m_min", "m_max", "b_max") if k in dz]
    if model != "all_unknown" and extra:
        raise C.err(path + (extra[0],), f"{extra[0]} is used with model = 'all_unknown' "
                                         f"only (here model = {model!r})")
    out = {"mr": mr, "ml": ml, "br": br, "bl": bl, "model": model}
    if model == "all_unknown":
        for k in ("m_min", "m_max", "b_max"):
            if k not in dz:
                raise C.err(path, f"missing key {k!r}: model = 'all_unknown' needs m_min, "
                                  "m_max (the slope box) and b_max (the breakpoint bound)")
        out["m_min"] = C.number(dz["m_min"], path + ("m_min",), lo=0, lo_open=True)
        out["m_max"] = C.number(dz["m_max"], path + ("m_max",), lo=out["m_min"])
        out["b_max"] = C.number(dz["b_max"], path + ("b_max",), lo=0)
    # the controller's known entries come from the true values of the file
    if nominal and model == "symmetric" and (mr != ml or br != -bl):
        raise C.err(path + ("model",), "model = 'symmetric' needs mr = ml and "
                                       f"br = -bl (got mr = {mr:g}, ml = {ml:g}, "
                                       f"br = {br:g}, bl = {bl:g})")
    return out
