"""The boxes of the estimates a scenario declares, checked against the file's own values.

Every estimate of a sampled scenario is projected into a box (the dead-zone estimates into
the declared bounds of the dead band, :func:`rabc.scenarios.adaptation.deadzone_box`). A box
that excludes the value the file gives as the truth, or a projection width as wide as its box,
is refused here, at the key that sets it:

- ``[plant.theta.<name>]``: ``min <= true <= max``;
- ``[controller.adaptation]``: ``br <= br_max`` and ``bl_min <= bl``;
- ``[plant.deadzone]`` with ``model = "all_unknown"``: ``m_min <= mr, ml <= m_max`` and
  ``br, -bl <= b_max``;
- ``[controller] width_theta``, ``width_Theta``, ``width_eta``: each width below the span of
  its box (a width as wide as the box lets the estimate leave it by its own size).
"""

from __future__ import annotations

import numpy as np

__all__ = ["check_boxes"]


def check_boxes(sc) -> None:
    """Refuse a box that excludes the file's value or a width not below its box's span."""
    C = sc._check
    if sc._nominal:  # a drawn copy may leave the box on purpose (a robustness study)
        for t in sc.theta:
            if not t.min <= t.true <= t.max:
                raise C.err(("plant", "theta", t.name, "true"),
                            f"true = {t.true:g} lies outside the box [min, max] = "
                            f"[{t.min:g}, {t.max:g}] the estimate is projected into; widen "
                            "the box or correct the value")
        _deadzone_values(sc)
    ctl = sc.controller_fields
    spans = {"width_theta": [t.max - t.min for t in sc.theta]}
    if "Theta_max" in ctl:
        hi = np.broadcast_to(np.asarray(ctl["Theta_max"], float), (sc.order,))
        lo = np.broadcast_to(np.asarray(ctl.get("Theta_min", 0.0), float), (sc.order,))
        spans["width_Theta"] = list(hi - lo)
    dzm = sc.deadzone_model()
    if dzm.eta_min is not None:
        spans["width_eta"] = list(dzm.eta_max - dzm.eta_min)
    for nm, span in spans.items():
        if nm not in ctl:
            continue
        w = np.broadcast_to(np.asarray(ctl[nm], float), (len(span),))
        for j, (wj, sj) in enumerate(zip(w, span, strict=True)):
            if sj > 0 and wj >= sj:
                raise C.err(("controller", nm),
                            f"{nm}[{j}] = {wj:g} is not below the span {sj:g} of its box: a "
                            f"projection width is a small margin of the box (unset, it is "
                            f"1 % of the span, {0.01 * sj:.4g})")


def _deadzone_values(sc) -> None:
    """The file's dead-zone inside the box its estimates are projected into."""
    C, dz, a = sc._check, sc.deadzone, sc.adaptation
    if dz["model"] == "all_unknown":
        path = ("plant", "deadzone")
        for k in ("mr", "ml"):
            if not dz["m_min"] <= dz[k] <= dz["m_max"]:
                raise C.err(path + (k,), f"{k} = {dz[k]:g} lies outside the slope box "
                                         f"[m_min, m_max] = [{dz['m_min']:g}, "
                                         f"{dz['m_max']:g}]")
        for k, b in (("br", dz["br"]), ("bl", -dz["bl"])):
            if b > dz["b_max"]:
                raise C.err(path + ("b_max",), f"b_max = {dz['b_max']:g} is below |{k}| = "
                                               f"{b:g}: the box of the estimates excludes "
                                               "the file's breakpoint")
        return
    if a is None:
        return
    path = ("controller", "adaptation")
    if dz["br"] > a["br_max"]:
        raise C.err(path + ("br_max",), f"br_max = {a['br_max']:g} is below br = "
                                        f"{dz['br']:g}: the box of the dead-zone estimates "
                                        "excludes the file's breakpoint")
    if dz["bl"] < a["bl_min"]:
        raise C.err(path + ("bl_min",), f"bl_min = {a['bl_min']:g} is above bl = "
                                        f"{dz['bl']:g}: the box of the dead-zone estimates "
                                        "excludes the file's breakpoint")
