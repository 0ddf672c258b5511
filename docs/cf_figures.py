"""Re-create the figures of docs/cf-rabc.md (about a minute on one core).

    PYTHONPATH=src python docs/cf_figures.py [OUTDIR]
"""

import json
import sys
import time
from pathlib import Path

import numpy as np

from rabc import CFRABC, ClosedLoop, plots, simulate_sampled
from rabc.scenarios import load, loads
from rabc.study import example2

out = Path(sys.argv[1] if len(sys.argv) > 1 else "docs/img")
out.mkdir(parents=True, exist_ok=True)
t0 = time.perf_counter()
SHARED = ("k", "c", "k_s", "eps", "Theta_min", "Theta_max", "theta_hat0", "Theta_hat0",
          "eta_hat0", "Gamma", "gamma", "M", "delta")


def say(msg: str) -> None:
    print(f"[{time.perf_counter() - t0:6.1f} s] {msg}", flush=True)


def cf_loop(**changes):
    rab = example2.scenario().controller()
    spec = CFRABC(**{**{k: getattr(rab, k) for k in SHARED}, **changes})
    sys_ = example2.system()
    return ClosedLoop(example2.plant(sys_), spec.synthesize(sys_), example2.reference())


def window_max(res, name, a=50.0, b=80.0):
    m = (res.time >= a - 1e-9) & (res.time <= b + 1e-9)
    return float(np.max(np.abs(np.asarray(res.signals[name])[m])))


table = {}
# continuous Example 2: the file's gains, CF-RABC's default filter (ω = k_1/ζ, ζ = 1.5)
runs = {"RABC": example2.loop("rabc").simulate(80.0), "CF-RABC": cf_loop().simulate(80.0)}
table["continuous"] = {k: window_max(r, "z1") for k, r in runs.items()}
say(f"continuous: {table['continuous']}")
plots.save(plots.fig_design_runs(runs, zoom=10.0,
                                 title="Example 2, continuous, the file's gains"),
           out / "cf_continuous.png")

# sampled with noise: tune-example2 (1 ms, σ = 1e-4, |v| <= 20), seed 0
base = load("tune-example2")
runs, tv = {}, {}
for label, extra in (("RABC", ""), ("CF-RABC", '[controller]\ntype = "cf-rabc"\n')):
    sc = loads(f'base = "{base.sources[0]}"\nname = "noise"\n' + extra, name="noise.toml")
    res = simulate_sampled(sc.loop(), sc.t_final, options=sc.sampled.replace(seed=0))
    m = res.time >= 50 - 1e-9
    tv[label] = float(np.sum(np.abs(np.diff(np.asarray(res.signals["v_cmd"])[m]))) /
                      (m.sum() - 1))
    runs[label] = res
table["noise"] = {k: {"max_e_50_80": window_max(r, "z1"), "tv_v_per_sample": tv[k]}
                  for k, r in runs.items()}
say(f"noise: {table['noise']}")
plots.save(plots.fig_design_runs(runs, title="tune-example2: Ts = 1 ms, σ = 1e-4, |v| ≤ 20, "
                                 "seed 0, the file's gains"), out / "cf_noise.png")

def omega_sweep(omegas, zeta):
    """max |e|, max |ξ_1| and max |z̄_1| over 50–80 s of continuous Example 2 per ω_n."""
    rows = {"max |e|": [], "max |ξ_1|": [], "max |z̄_1|": []}
    for om in omegas:
        r = cf_loop(omega_n=om, zeta=zeta).simulate(80.0)
        for key, nm in (("max |e|", "z1"), ("max |ξ_1|", "xi1"), ("max |z̄_1|", "zbar1")):
            rows[key].append(window_max(r, nm))
    say(f"omega, zeta = {zeta:g}: {rows}")
    return {"omega_n": list(omegas), **rows}


def omega_figure(sweep, series, zeta, name):
    plots.save(plots.fig_error_vs_omega(sweep["omega_n"], series,
                                        reference=table["continuous"]["RABC"],
                                        reference_label="RABC max |e|",
                                        title=f"Example 2, CF-RABC (ζ = {zeta:g}): 50–80 s"),
               out / name)


# error against ω_n (ζ = 1): max |e| levels at the compensated error; what the filter adds
# above it falls as 1/ω_n
rows = table["omega"] = omega_sweep([150.0, 300.0, 600.0, 1200.0, 2400.0], 1.0)
omega_figure(rows, {r"max $|\xi_1|$": rows["max |ξ_1|"], "max |e|": rows["max |e|"],
                    r"max $|\bar z_1|$ (compensated error)": rows["max |z̄_1|"],
                    r"max |e| $-$ max $|\bar z_1|$": [
                        e - z for e, z in zip(rows["max |e|"], rows["max |z̄_1|"],
                                              strict=True)]}, 1.0, "cf_omega.png")

# a well-damped filter (ζ = 3: stable above k_1/(2ζ) = 33 rad/s): slow enough filters make the
# filter's share dominate, and max |e| itself falls as 1/ω_n
rows = table["omega_zeta3"] = omega_sweep([40.0, 80.0, 160.0, 320.0, 640.0], 3.0)
omega_figure(rows, {"max |e|": rows["max |e|"], r"max $|\xi_1|$": rows["max |ξ_1|"],
                    r"max $|\bar z_1|$ (compensated error)": rows["max |z̄_1|"]}, 3.0,
             "cf_omega_damped.png")
(out / "cf_rabc.json").write_text(json.dumps(table, indent=1))
say("done")
