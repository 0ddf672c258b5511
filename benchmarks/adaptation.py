"""Adaptation under measurement noise: ``tune-example2`` with and without the dead-band.

The paper's gains on the sampled ``tune-example2`` (Ts = 1 ms, σ = 1e-4 on each state,
|v| <= 20), over noise seeds, with ``[controller.adaptation] deadband = "auto"`` against the
unmodified law. Reported per variant: every estimate at 80 s against its noiseless value of
the same variant (relative deviation), the command's total variation per sample over
[10, 20] s and [50, 80] s (on ``v_cmd``, the command before saturation) and max |e| over
[50, 80] s on the 1 ms grid.

    python -m benchmarks.adaptation [--seeds 20]
"""

from __future__ import annotations

import argparse

import numpy as np

__all__ = ["ESTIMATES", "measure", "scenario"]

ESTIMATES = ("theta_hat[0]", "Theta_hat[0]", "Theta_hat[1]", "eta_hat[0]", "eta_hat[1]")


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


def _tv(t, v, a, b):
    m = (t >= a - 1e-9) & (t <= b + 1e-9)
    return float(np.sum(np.abs(np.diff(v[m]))) / (m.sum() - 1))


def run_metrics(res) -> dict:
    t, s = res.time, res.signals
    out = {nm: float(s[nm][-1]) for nm in ESTIMATES}
    vc = np.asarray(s["v_cmd"])
    out["tv_10_20"], out["tv_50_80"] = _tv(t, vc, 10, 20), _tv(t, vc, 50, 80)
    m = t >= 50 - 1e-9
    out["max_e_50_80"] = float(np.max(np.abs(np.asarray(s["z1"])[m])))
    return out


def measure(deadband, seeds) -> tuple[dict, list[dict]]:
    """The noiseless run's metrics and one row per noise seed."""
    from rabc.simulation.sampled import simulate_sampled

    sc = scenario(deadband)
    loop = sc.loop()
    clean = run_metrics(simulate_sampled(loop, sc.t_final, options=sc.sampled.replace(
        noise=0.0)))
    rows = [run_metrics(simulate_sampled(loop, sc.t_final,
                                         options=sc.sampled.replace(seed=int(k))))
            for k in seeds]
    return clean, rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20)
    args = ap.parse_args()
    seeds = range(args.seeds)
    paper = None  # the unmodified law's noiseless run
    for label, db in (("unmodified", None), ('deadband = "auto"', "auto")):
        clean, rows = measure(db, seeds)
        paper = paper or clean
        print(f"\n== {label}: {len(rows)} seeds (deviation from the noiseless run of the same "
              "controller; of the unmodified law)")
        for nm in ESTIMATES:
            vals = np.array([r[nm] for r in rows])
            dev = np.abs(vals - clean[nm]) / abs(clean[nm])
            dev0 = np.abs(vals - paper[nm]) / abs(paper[nm])
            print(f"{nm:14s} noiseless {clean[nm]:9.4g}  noisy min {vals.min():9.4g} max "
                  f"{vals.max():9.4g}  worst deviation {100 * dev.max():6.1f} %; "
                  f"{100 * dev0.max():6.1f} %")
        r = np.array([[x["tv_10_20"], x["tv_50_80"], x["max_e_50_80"]] for x in rows])
        ratio = r[:, 1] / r[:, 0]
        print(f"TV(v)/sample [10,20] {r[:, 0].min():.3g}..{r[:, 0].max():.3g}; [50,80] "
              f"{r[:, 1].min():.3g}..{r[:, 1].max():.3g}; ratio max {ratio.max():.3g}")
        print(f"max|e| [50,80]: seed 0 {rows[0]['max_e_50_80']:.4g}, worst "
              f"{r[:, 2].max():.4g}; noiseless {clean['max_e_50_80']:.4g}")


if __name__ == "__main__":
    main()
