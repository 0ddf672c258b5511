"""CF-RABC against RABC, side by side in one run (``docs/cf-rabc.md``, issue 18).

    python -m benchmarks.designs.cf_rabc [--out DIR] [--quick]

- ``noise``: the sampled ``tune-example2`` (Ts = 1 ms, σ = 1e-4 on each state, |v| <= 20,
  seed 0), the file's gains, CF-RABC's default filters: the command's total variation per
  sample over [50, 80] s (on ``v_cmd``, before saturation) and max |e| over [50, 80] s.
- ``omega``: continuous Example 2 with CF-RABC (ζ = 1) for ω_n = 150 … 2400: max |e|,
  max |ξ_1| and max |z̄_1| over [50, 80] s, against RABC's max |e|, and the spread of
  ``(max|e| − max|z̄_1|) ω_n`` (the filter's share of the error against ``1/ω_n``).
  ``omega_damped``: the same at ζ = 3 for ω_n = 40 … 160, where the filter's share dominates:
  the spread of ``max|e| · ω_n`` and the log–log slope of max |e| against ω_n.
- ``cost``: the chain plant of ``benchmarks/scaling/chain.py`` at n = 1 … 8, both designs:
  synthesis time, instructions of the law and one evaluation of it (fastest of repeats,
  interleaved), and the geometric mean of the growth per order.
- ``export``: the C step of CF-RABC at n = 8 with filter limits (and RABC at n = 6 as the
  peer), through
  ``benchmarks/export/c_and_fmu.py``: compile time at -O2, one step, replay against Python.
- ``certificate``: the CF-RABC certificate on Examples 1, 2 and a third-order chain.
- ``start``: the chain plant at n = 3 … 8 from its start, the filters at rest against started
  on the law (``filter_start``): the start transient and the tracking.

Results go to ``DIR/cf_rabc.json`` (default ``benchmarks/out``).
"""

from __future__ import annotations

import argparse
import itertools
import json
import math
import time
from pathlib import Path

import casadi as ca
import numpy as np

__all__ = ["example_cf", "markdown", "noise_scenario", "run", "tv_per_sample"]

SHARED = ("k", "c", "k_s", "eps", "Theta_min", "Theta_max", "theta_hat0", "Theta_hat0",
          "eta_hat0", "Gamma", "gamma", "M", "delta")


def tv_per_sample(t, v, a: float, b: float) -> float:
    m = (t >= a - 1e-9) & (t <= b + 1e-9)
    return float(np.sum(np.abs(np.diff(np.asarray(v)[m]))) / (m.sum() - 1))


def example_cf(mod, **changes):
    """The example's loop with CF-RABC and the file's RABC gains."""
    from rabc import CFRABC, ClosedLoop

    rab = mod.scenario().controller()
    spec = CFRABC(**{**{k: getattr(rab, k) for k in SHARED}, **changes})
    sys_ = mod.system()
    return ClosedLoop(mod.plant(sys_), spec.synthesize(sys_), mod.reference())


def noise_scenario(controller: str = ""):
    """``tune-example2`` with extra ``[controller]`` lines (e.g. ``type = "cf-rabc"``)."""
    from rabc.scenarios import load, loads

    base = load("tune-example2")
    text = f'base = "{base.sources[0]}"\nname = "noise"\n'
    if controller:
        text += "[controller]\n" + controller + "\n"
    return loads(text, name="noise.toml")


def noise(t_final: float | None = None) -> dict:
    """The two designs on the sampled file (``t_final``: a shorter horizon than the file's
    80 s, the window [50, 80] s scaled with it)."""
    from rabc.simulation.sampled import simulate_sampled

    out = {}
    for label, extra in (("rabc", ""), ("cf_rabc", 'type = "cf-rabc"')):
        sc = noise_scenario(extra)
        T = sc.t_final if t_final is None else t_final
        a = T * 50.0 / 80.0
        res = simulate_sampled(sc.loop(), T, options=sc.sampled.replace(seed=0))
        t, s = res.time, res.signals
        m = t >= a - 1e-9
        out[label] = {"success": bool(res.success),
                      "tv_v_per_sample_50_80": tv_per_sample(t, s["v_cmd"], a, T),
                      "max_e_50_80": float(np.max(np.abs(np.asarray(s["z1"])[m]))),
                      "std_v_50_80": float(np.std(np.asarray(s["v_cmd"])[m]))}
    r, c = out["rabc"], out["cf_rabc"]
    out["tv_ratio"] = c["tv_v_per_sample_50_80"] / r["tv_v_per_sample_50_80"]
    out["error_ratio"] = c["max_e_50_80"] / r["max_e_50_80"]
    out["ok"] = bool(out["tv_ratio"] <= 1 / 20 and out["error_ratio"] <= 3.0)
    return out


def omega(omegas=(150.0, 300.0, 600.0, 1200.0, 2400.0), zeta: float = 1.0,
          t_final: float = 80.0) -> dict:
    """Continuous Example 2 with CF-RABC at each ω_n (window [50, 80] s, scaled with
    ``t_final``)."""
    from rabc.study import example2

    a = t_final * 50.0 / 80.0
    res = example2.loop("rabc").simulate(t_final)
    w = res.time >= a
    rows = []
    for om in omegas:
        r = example_cf(example2, omega_n=om, zeta=zeta).simulate(t_final)
        m = r.time >= a
        rows.append({"omega_n": om, **{f"max_{nm}_50_80": float(np.max(np.abs(r.signals[nm][m])))
                                       for nm in ("z1", "xi1", "zbar1")}})
    om_, e = (np.array([row[k] for row in rows]) for k in ("omega_n", "max_z1_50_80"))
    xi_om = [row["max_xi1_50_80"] * row["omega_n"] for row in rows]
    # the filter's share of the error, max|e| − max|z̄_1|, against 1/ω_n (max|e| levels at z̄_1)
    extra_om = [(row["max_z1_50_80"] - row["max_zbar1_50_80"]) * row["omega_n"] for row in rows]
    return {"zeta": zeta, "rabc_max_e_50_80": float(np.max(np.abs(res.signals["z1"][w]))),
            "rows": rows,
            "xi1_times_omega_spread": float(np.ptp(xi_om) / np.mean(xi_om)),
            "excess_error_times_omega_spread": float(np.ptp(extra_om) / np.mean(extra_om)),
            "error_times_omega_spread": float(np.ptp(e * om_) / np.mean(e * om_)),
            "error_loglog_slope": float(np.polyfit(np.log(om_), np.log(e), 1)[0])}


def _geomean(values) -> float:
    vals = [v for v in values if v]
    return float(math.exp(np.mean(np.log(vals)))) if vals else float("nan")


def cost(orders=range(1, 9), repeats: int = 3) -> dict:
    from rabc import CFRABC

    from ..scaling.chain import chain_spec, chain_system, per_point_us, typical_point

    base = chain_spec()
    specs = {"rabc": base, "cf_rabc": CFRABC(**{k: getattr(base, k) for k in SHARED})}
    rows = {k: [] for k in specs}
    fns = {}
    for n in orders:
        for label, spec in specs.items():
            t0 = time.perf_counter()
            law = spec.synthesize(chain_system(n))
            synth = time.perf_counter() - t0
            fx = law.function.expand()
            fns[label, n] = (fx, typical_point(law))
            rows[label].append({"n": n, "synthesis_s": synth,
                                "instructions": fx.n_instructions(), "eval_us": math.inf})
    for _ in range(repeats):  # interleaved: load on the machine hits both designs alike
        for i, n in enumerate(orders):
            for label in specs:
                fx, pt = fns[label, n]
                rows[label][i]["eval_us"] = min(rows[label][i]["eval_us"],
                                                per_point_us(fx, pt, budget_s=0.02, repeats=3))
    out = {}
    for label, rr in rows.items():
        growth = [b["eval_us"] / a["eval_us"] for a, b in itertools.pairwise(rr)]
        out[label] = {"rows": rr, "eval_growth_geomean": _geomean(growth),
                      "instruction_growth_geomean": _geomean(
                          [b["instructions"] / a["instructions"]
                           for a, b in itertools.pairwise(rr)])}
    out["cf_rabc_synthesis_n8_s"] = rows["cf_rabc"][-1]["synthesis_s"]
    return out


def export(n_cf: int = 8, n_rabc: int = 6) -> dict:
    import shutil

    if shutil.which("gcc") is None:
        return {"skipped": "no gcc"}
    from rabc import CFRABC

    from ..export.c_and_fmu import order
    from ..scaling.chain import chain_spec

    base = chain_spec()
    # the replay's sampled run starts on RABC's manifold; with the filters started on the law
    # the continuous eighth-order run stays bounded but |v| reaches 1.5e6 in its first
    # second, so the filters are limited (docs/cf-rabc.md, "High orders")
    cf = CFRABC(**{k: getattr(base, k) for k in SHARED}, xc_max=2.0, xc_dot_max=10.0)
    return {"cf_rabc": order(n_cf, spec=cf), "rabc": order(n_rabc)}


def start(orders=range(3, 9), t_final: float = 20.0) -> dict:
    """The chain plant from the benchmark's start, the default filters started at rest and
    started on the law (``filter_start``): the start transient over [0, 1] s and tracking over
    the second half."""
    from rabc import CFRABC

    from ..scaling.chain import chain_loop, chain_spec, chain_system

    base = chain_spec()
    rows = []
    for n in orders:
        for how in ("rest", "consistent"):
            spec = CFRABC(**{k: getattr(base, k) for k in SHARED}, filter_start=how)
            loop = chain_loop(n, spec.synthesize(chain_system(n)))
            res = loop.simulate(t_final)
            first, late = res.time <= 1.0, res.time >= t_final / 2
            xi = np.vstack([res.signals[nm] for nm in loop.law.states["xi"].names])
            rows.append({
                "n": n, "filter_start": how, "omega_n": float(loop.law.params.defaults[
                    "omega_n"][0]), "success": bool(res.success), "t_end": float(res.time[-1]),
                "max_v_0_1": float(np.max(np.abs(res.signals["v"][first]))),
                "max_xi_0_1": float(np.max(np.abs(xi[:, first]))),
                "max_v": float(np.max(np.abs(res.signals["v"]))),
                "max_xi": float(np.max(np.abs(xi))),
                "max_e_10_20": (float(np.max(np.abs(res.signals["z1"][late]))) if late.any()
                                else float("nan"))})
    return {"rows": rows}


def certificate(scale: float = 1.0) -> dict:
    """The certificate on Examples 1, 2 (80 s) and a third-order chain (20 s), the horizons
    times ``scale``."""
    from rabc import (
        ClosedLoop,
        DeadZone,
        DeadZoneModel,
        Delta,
        Plant,
        Reference,
        StrictFeedbackSystem,
        certify,
    )
    from rabc.design.cfrabc import CFRABC
    from rabc.study import example1, example2

    n = 3
    system = StrictFeedbackSystem(
        n=n, phi=lambda x, t: [[ca.tanh(x[i])] for i in range(n)],
        theta_min=[0.0], theta_max=[2.0], deadzone=DeadZoneModel.known_slopes(1.0, 1.0))
    plant = Plant(system, theta=[0.5], deadzone=DeadZone(1.0, 1.0, 0.2, -0.1), x0=[0.0] * n,
                  disturbance=lambda x, t, c: [c["A"] * ca.sin(t)] * n, constants={"A": 0.1})
    third = ClosedLoop(plant, CFRABC(k=5.0, Gamma=2.0, eps=0.05, delta=Delta(1.0))
                       .synthesize(system), Reference(lambda t: 0.5 * ca.sin(t)))
    out = {}
    for label, loop, T in (("example1", example_cf(example1), 80.0),
                           ("example2", example_cf(example2), 80.0), ("third_order", third, 20.0)):
        cert = certify(loop, loop.simulate(scale * T))
        out[label] = {"ok": bool(cert.ok), "worst_margin_57": cert.worst_margin,
                      "message": cert.message}
    return out


def run(options: dict | None = None) -> dict:
    quick = bool((options or {}).get("quick"))  # the smoke run: short horizons, low orders
    T = 4.0 if quick else 80.0
    out = {"noise": noise(T if quick else None),
           "omega": omega((150.0, 600.0) if quick else (150.0, 300.0, 600.0, 1200.0, 2400.0),
                          t_final=T),
           # a well-damped filter, slow enough that the filter's share dominates the error
           "omega_damped": omega((40.0, 160.0) if quick else (40.0, 80.0, 160.0), zeta=3.0,
                                 t_final=T),
           "cost": cost(range(1, 4) if quick else range(1, 9)),
           "certificate": certificate(0.05 if quick else 1.0),
           "start": start(range(3, 5) if quick else range(3, 9), 2.0 if quick else 20.0)}
    out["export"] = export(2, 2) if quick else export()
    c = out["cost"]
    out["summary"] = {
        "cf_noise_tv_ratio": out["noise"]["tv_ratio"],
        "cf_noise_error_ratio": out["noise"]["error_ratio"],
        "cf_eval_growth_geomean": c["cf_rabc"]["eval_growth_geomean"],
        "cf_synthesis_n8_s": c["cf_rabc_synthesis_n8_s"],
        "cf_c_step_n8_us": out["export"].get("cf_rabc", {}).get("step_us"),
        "cf_compile_n8_s": out["export"].get("cf_rabc", {}).get("compile_s"),
    }
    return out


def markdown(r: dict) -> str:
    nz, om, c = r["noise"], r["omega"], r["cost"]
    lines = ["## CF-RABC against RABC (`benchmarks/designs/cf_rabc.py`)", "",
             "Noise (`tune-example2`, seed 0, the file's gains, CF-RABC's default filters):", "",
             "| design | TV(v) per sample [50, 80] s | max \\|e\\| [50, 80] s |", "|---|---|---|"]
    for k in ("rabc", "cf_rabc"):
        lines.append(f"| {k} | {nz[k]['tv_v_per_sample_50_80']:.3g} | {nz[k]['max_e_50_80']:.3g} |")
    lines += ["", f"ratios CF/RABC: TV {nz['tv_ratio']:.3g} (target <= 0.05), error "
                  f"{nz['error_ratio']:.3g} (target <= 3)", "",
              "Continuous Example 2, ζ = 1 (RABC max |e| [50, 80] s "
              f"{om['rabc_max_e_50_80']:.3g}):", "",
              "| ω_n | max \\|e\\| | max \\|ξ_1\\| | max \\|z̄_1\\| |", "|---|---|---|---|"]
    for row in om["rows"]:
        lines.append(f"| {row['omega_n']:g} | {row['max_z1_50_80']:.3g} | "
                     f"{row['max_xi1_50_80']:.3g} | {row['max_zbar1_50_80']:.3g} |")
    od = r["omega_damped"]
    lines += ["", f"ζ = {od['zeta']:g}, where the filter's share dominates:", "",
              "| ω_n | max \\|e\\| | max \\|ξ_1\\| | max \\|z̄_1\\| |", "|---|---|---|---|"]
    for row in od["rows"]:
        lines.append(f"| {row['omega_n']:g} | {row['max_z1_50_80']:.3g} | "
                     f"{row['max_xi1_50_80']:.3g} | {row['max_zbar1_50_80']:.3g} |")
    lines += ["", f"max |e| · ω_n spread {od['error_times_omega_spread']:.3g}, log–log slope "
                  f"{od['error_loglog_slope']:.3g} (1/ω_n: −1)"]
    lines += ["", "Cost on the chain plant (one evaluation of the law, µs; instructions):", "",
              "| n | RABC µs | CF µs | RABC instr. | CF instr. | CF synthesis s |",
              "|---|---|---|---|---|---|"]
    for a, b in zip(c["rabc"]["rows"], c["cf_rabc"]["rows"], strict=True):
        lines.append(f"| {a['n']} | {a['eval_us']:.3g} | {b['eval_us']:.3g} | "
                     f"{a['instructions']} | {b['instructions']} | {b['synthesis_s']:.3g} |")
    g = {k: c[k]["eval_growth_geomean"] for k in ("rabc", "cf_rabc")}
    lines += ["", f"growth per order (geometric mean): RABC {g['rabc']:.3g}, "
                  f"CF-RABC {g['cf_rabc']:.3g} (target <= 1.6)", ""]
    ex = r["export"]
    if "cf_rabc" in ex:
        for k in ("cf_rabc", "rabc"):
            e = ex[k]
            lines.append(f"- C export {k} n = {e['n']}: compile {e['compile_s']} s, one step "
                         f"{e['step_us']} µs, replay max rel. deviation {e['max_rel_dev']:.3g}")
    lines += ["", "The chain plant from its start, the default filters at rest and started on the "
              "law:", "", "| n | filter_start | reaches 20 s | max \\|v\\| [0, 1] s | "
              "max \\|ξ\\| [0, 1] s | max \\|e\\| [10, 20] s |", "|---|---|---|---|---|---|"]
    for row in r["start"]["rows"]:
        lines.append(f"| {row['n']} | {row['filter_start']} | {row['success']} | "
                     f"{row['max_v_0_1']:.3g} | {row['max_xi_0_1']:.3g} | "
                     f"{row['max_e_10_20']:.3g} |")
    lines.append("")
    for k, v in r["certificate"].items():
        lines.append(f"- certificate {k}: {'holds' if v['ok'] else 'FAILS'} "
                     f"(worst margin {v['worst_margin_57']:.3g})")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parents[1] / "out")
    ap.add_argument("--quick", action="store_true")
    args = ap.parse_args(argv)
    res = run({"quick": args.quick})
    args.out.mkdir(parents=True, exist_ok=True)
    (args.out / "cf_rabc.json").write_text(json.dumps(res, indent=2, default=float))
    print(markdown(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
