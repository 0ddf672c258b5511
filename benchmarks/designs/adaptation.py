"""Adaptation under measurement noise: ``tune-example2`` with and without the modifications.

The paper's gains on the sampled ``tune-example2`` (Ts = 1 ms, σ = 1e-4 on each state,
|v| <= 20), over noise seeds, against the unmodified law. Variants: ``deadband = "auto"``
(signed laws behind the ``3σ`` dead-band, the ``Θ̂`` laws bias-compensated), the same with
``Theta_law = "deadband"`` (every law behind the band), and that rule's family
``d = κ σ_z``. Reported per variant: every estimate at 80 s against the noiseless run of the
unmodified law (the reference of issue 21's table) and of the same controller, the command's
total variation per sample over [10, 20] s and [50, 80] s (on ``v_cmd``, before
saturation), ``Θ̂₂``'s slope over [50, 80] s (drift) and max |e| over [50, 80] s on the 1 ms
grid. Max |e| on seed 0 is also measured as issue 21 measured it:
``rabc simulate tune-example2 --sample-time 1e-3 --noise 1e-4 --saturation 20 --seed 0``
replaces the file's ``[simulation]`` options, so the plant is integrated by CVODES
restarted every period (``plant_integrator = "cvodes"``), not the file's RK4.

    python -m benchmarks.designs.adaptation [--seeds 20]      # or in ``python -m benchmarks``
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

__all__ = ["ESTIMATES", "VARIANTS", "loop", "measure", "run", "scenario"]

ESTIMATES = ("theta_hat[0]", "Theta_hat[0]", "Theta_hat[1]", "eta_hat[0]", "eta_hat[1]")

#: name -> keyword arguments of :class:`~rabc.design.adaptation.Adaptation` (None: the paper's)
VARIANTS = {
    "unmodified": None,
    'auto': {},
    'auto, Theta_law = "deadband"': {"Theta_law": "deadband"},
    **{f'auto, Theta_law = "deadband", κ = {k:g}': {"Theta_law": "deadband", "noise_factor": k}
       for k in (1.5, 2.0, 2.5)},
    # a diagnostic, not a remedy offered here: with δ(t) >= 20 the robust gain k_s Θ̂²/δ no
    # longer grows in time, and neither does the chatter of "auto"
    "auto, delta_min = 20 (diagnostic)": {"delta_min": 20.0},
}


def scenario(deadband: str | None, noise_scale: float = 1.0):
    """``tune-example2``, optionally with ``[controller.adaptation] deadband = ...``."""
    from rabc.scenarios import load, loads

    base = load("tune-example2")
    text = f'base = "{base.sources[0]}"\nname = "adaptation"\n'
    if noise_scale != 1.0:
        text += ("[simulation]\nt_final = 80.0\nsample_time = 1e-3\nsaturation = 20.0\n"
                 f"plant_integrator = \"rk4\"\nnoise = {1e-4 * noise_scale!r}\n")
    if deadband is not None:
        db = f'"{deadband}"' if isinstance(deadband, str) else repr(deadband)
        text += f"[controller.adaptation]\ndeadband = {db}\n"
    return loads(text, name="adaptation.toml")


def loop(adaptation: dict | None):
    """``tune-example2``'s loop with ``Adaptation(noise=σ, **adaptation)`` (None: unmodified;
    a key ``delta_min`` goes to the controller)."""
    from rabc.design.adaptation import Adaptation
    from rabc.model.deadzone import DeadZoneModel
    from rabc.simulation.closedloop import ClosedLoop

    sc = scenario(None)
    spec = sc.controller()
    if adaptation is not None:
        kw = dict(adaptation)
        spec = dataclasses.replace(spec, delta_min=kw.pop("delta_min", None),
                                   adaptation=Adaptation(noise=sc.sampled.noise, **kw))
    system = sc.system()
    if adaptation is None:  # the paper's law: its dead-zone estimates unprojected (a sampled
        # file boxes them by default)
        dz = sc.deadzone
        system = dataclasses.replace(system, deadzone=DeadZoneModel.known_slopes(dz["mr"],
                                                                                dz["ml"]))
    return sc, ClosedLoop(sc.plant(system), spec.synthesize(system), sc.reference())


def _tv(t, v, a, b):
    m = (t >= a - 1e-9) & (t <= b + 1e-9)
    return float(np.sum(np.abs(np.diff(v[m]))) / (m.sum() - 1))


def run_metrics(res) -> dict:
    """The figures of one run of 80 s (of a shorter run, the windows scaled with it)."""
    t, s = res.time, res.signals
    f = t[-1] / 80.0
    out = {nm: float(s[nm][-1]) for nm in ESTIMATES}
    vc = np.asarray(s["v_cmd"])
    out["tv_10_20"], out["tv_50_80"] = _tv(t, vc, 10 * f, 20 * f), _tv(t, vc, 50 * f, 80 * f)
    th = np.asarray(s["Theta_hat[1]"])
    out["Theta2_slope_50_80"] = float((th[-1] - np.interp(50.0 * f, t, th))
                                      / (t[-1] - 50.0 * f))
    m = t >= 50 * f - 1e-9
    out["max_e_50_80"] = float(np.max(np.abs(np.asarray(s["z1"])[m])))
    return out


def measure(adaptation, seeds, plant_integrator: str | None = None,
            t_final: float | None = None) -> tuple[dict, list[dict]]:
    """The noiseless run's metrics and one row per noise seed. ``adaptation``: a key of
    :data:`VARIANTS`' values (a dict, or None), or a ``deadband`` of the scenario table;
    ``t_final``: a shorter horizon than the file's."""
    from rabc.simulation.sampled import simulate_sampled

    if isinstance(adaptation, dict) or adaptation is None:
        sc, lp = loop(adaptation)
    else:
        sc = scenario(adaptation)
        lp = sc.loop()
    opts = sc.sampled if plant_integrator is None else sc.sampled.replace(
        plant_integrator=plant_integrator)
    T = sc.t_final if t_final is None else t_final
    clean = run_metrics(simulate_sampled(lp, T, options=opts.replace(noise=0.0)))
    rows = [run_metrics(simulate_sampled(lp, T, options=opts.replace(seed=int(k))))
            for k in seeds]
    return clean, rows


def _issue_way(adaptation, t_final: float | None = None) -> float:
    """Max |e| over [50, 80] s on seed 0 with the plant integrated by CVODES."""
    from rabc.simulation.sampled import simulate_sampled

    sc, lp = loop(adaptation)
    res = simulate_sampled(lp, sc.t_final if t_final is None else t_final,
                           options=sc.sampled.replace(
        seed=0, plant_integrator="cvodes"))
    return run_metrics(res)["max_e_50_80"]


def run(options: dict | None = None) -> dict:
    """Every variant over the seeds (20; with ``quick``, 1 seed over 2 s); the issue's way on
    seed 0 (CVODES, the first three variants; with ``quick``, the first two over 2 s)."""
    quick = bool((options or {}).get("quick"))
    seeds = range(int((options or {}).get("seeds", 1 if quick else 20)))
    T = 2.0 if quick else None
    paper = None  # the unmodified law's noiseless run
    out: dict = {"seeds": len(seeds), "variants": {}}
    for i, (label, adaptation) in enumerate(VARIANTS.items()):
        clean, rows = measure(adaptation, seeds, t_final=T)
        paper = paper or clean
        r: dict = {"noiseless": clean, "estimates": {}}
        for nm in ESTIMATES:
            vals = np.array([x[nm] for x in rows])
            with np.errstate(divide="ignore", invalid="ignore"):  # an estimate still at 0
                r["estimates"][nm] = {
                    "min": float(vals.min()), "max": float(vals.max()),
                    "worst_dev_paper": float(np.max(np.abs(vals - paper[nm]) / abs(paper[nm]))),
                    "worst_dev_same": float(np.max(np.abs(vals - clean[nm]) / abs(clean[nm])))}
        for key in ("tv_10_20", "tv_50_80", "Theta2_slope_50_80", "max_e_50_80"):
            vals = [x[key] for x in rows]
            r[key] = [float(min(vals)), float(max(vals))]
        r["tv_ratio_max"] = float(max(x["tv_50_80"] / x["tv_10_20"] for x in rows))
        r["max_e_seed0_rk4"] = rows[0]["max_e_50_80"]
        if i < (2 if quick else 3):
            r["max_e_seed0_cvodes"] = _issue_way(adaptation, T)
        out["variants"][label] = r
    a, u = out["variants"]["auto"], out["variants"]["unmodified"]
    out["summary"] = {
        "adaptation_worst_estimate_dev": round(max(e["worst_dev_paper"] for e in
                                                   a["estimates"].values()), 3),
        "adaptation_tv_ratio_max": round(a["tv_ratio_max"], 3),
        "adaptation_max_e_seed0_over_unmodified": round(
            a.get("max_e_seed0_cvodes", a["max_e_seed0_rk4"])
            / u.get("max_e_seed0_cvodes", u["max_e_seed0_rk4"]), 3)}
    return out


def markdown(res: dict) -> str:
    L = ["## Adaptation under noise (`benchmarks/designs/adaptation.py`)", "",
         f"`tune-example2`, the paper's gains, {res['seeds']} noise seeds. Estimates at 80 s: "
         "worst deviation from the unmodified law's noiseless run (from the same controller's "
         "in brackets). Max |e| over [50, 80] s on seed 0: RK4 plant (the file) / CVODES plant "
         "(how issue 21 measured it).", "",
         "| variant | θ̂ | Θ̂₁ | Θ̂₂ | η̂₁ | η̂₂ | TV ratio max | Θ̂₂ slope [50, 80] | "
         "max \\|e\\| seed 0 | max \\|e\\| over the seeds |", "|---" * 10 + "|"]
    for label, r in res["variants"].items():
        est = " | ".join(f"{100 * e['worst_dev_paper']:.0f} % ({100 * e['worst_dev_same']:.0f} %)"
                         for e in r["estimates"].values())
        cv = r.get("max_e_seed0_cvodes")
        err = f"{r['max_e_seed0_rk4']:.4g}" + (f" / {cv:.4g}" if cv is not None else "")
        sl = r["Theta2_slope_50_80"]
        me = r["max_e_50_80"]
        L.append(f"| {label} | {est} | {r['tv_ratio_max']:.3g} | {sl[0]:.3g} … {sl[1]:.3g} | "
                 f"{err} | {me[0]:.3g} … {me[1]:.3g} |")
    L += [""] + [f"- {k}: {v}" for k, v in res["summary"].items()] + [""]
    return "\n".join(L)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--json", help="also write the results to this file")
    args = ap.parse_args()
    res = run({"seeds": args.seeds})
    print(markdown(res))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(res, fh, indent=1)


if __name__ == "__main__":
    main()
