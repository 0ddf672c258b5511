"""CF-RABC tuned against RABC tuned on ``tune-example2`` (the table and figure of
``docs/cf-rabc.md``).

    python -m benchmarks.designs.cf_tuned                   # the stored tunes of docs/cf-tuned
    python -m benchmarks.designs.cf_tuned --tune --out DIR  # run both tunes first (about 1.5 h)
    python -m benchmarks.designs.cf_tuned --rabc DIR --cf DIR  # two finished tune folders
    python -m benchmarks.designs.cf_tuned --nominal [--wide]   # the best IAE, nominal plant

Both tunes are ``rabc tune`` with each file's own budget (40 generations): ``tune-example2``
for RABC, ``docs/cf-tuned/cf-tune-example2.toml`` for CF-RABC (the same plant draws, noise,
saturation, objective and boxes of the shared gains, its filters added, and TV(v) q90 at most a
tenth of RABC tuned's). Reported, on the 200 held-out draws both were validated on (checked):
IAE q90, TV(v) q90 and max |e| over [50, 80] s q90 of the file gains and of each tuned
controller, and the ratios CF-RABC tuned / RABC tuned against the targets (IAE at most 1, TV
at most 0.1). ``--tune`` and ``--rabc/--cf`` also write every candidate's training numbers
(``candidates.json``, read from each tune's store) and the trade-off figure
``cf_tuned_front.png``; the stored ones are in ``docs/cf-tuned`` and ``docs/img``.
``--nominal`` searches CF-RABC's fields (CMA-ES, 1500 runs, about 10 min on one core) for the
smallest IAE on the nominal plant alone, with TV(v) at most ``--tv-max``, in the CF-RABC file's
boxes or, with ``--wide``, in boxes ten times wider for ``k_2``, ``Γ``, ``γ`` and ``ζ`` down to
0.3: how far the design can go at that chatter on the easiest plant of the draws.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

__all__ = ["candidates", "markdown", "nominal_search", "run", "summary"]

ROOT = Path(__file__).resolve().parents[2]
STORED = ROOT / "docs" / "cf-tuned"
FILES = {"rabc": "tune-example2", "cf_rabc": str(STORED / "cf-tune-example2.toml")}
LABELS = {"rabc": "RABC", "cf_rabc": "CF-RABC"}
TARGETS = {"iae": 1.0, "tv_v": 0.1}  # CF-RABC tuned / RABC tuned, at most
METRICS = ("iae", "tv_v", "max_abs_error_50_80")


def summary(folder: Path) -> dict:
    """The held-out rows of one tune's ``tune.json``: IAE q90 (the objective), TV(v) q90 and
    max |e| over [50, 80] s q90, for the file gains (``baseline``) and the tuned controller
    (``None`` when no candidate met every constraint)."""
    data = json.loads((Path(folder) / "tune.json").read_text())
    out = {"generations": data["generations"], "evaluations": data["evaluations"],
           "wall_s": data["wall_s"]}
    for which in ("baseline", "tuned"):
        row = data[which]
        if row is None:
            out[which] = None
            continue
        h = row["holdout"]
        by = {c["constraint"].split(" of ")[1].split(" ")[0]: c["value"]
              for c in h["constraints"] if " of " in c["constraint"]}
        out[which] = {"iae": h["objective"], "feasible": h["feasible"],
                      "failed_runs": h["failed_runs"], "values": row["values"],
                      **{k: by[k] for k in METRICS[1:]}}
    return out


def candidates(folder: Path, file: str) -> list[dict]:
    """Every candidate of a finished tune on its training draws, read from its store: the
    90 % quantiles of IAE, TV(v) and max |e| over [50, 80] s, and its failed runs (candidate
    0 is the file gains)."""
    from rabc.campaign.record import RunStatus
    from rabc.campaign.store import Store
    from rabc.scenarios import load
    from rabc.tuning.definition import tune_def
    from rabc.tuning.optimizer import STORE_NAME, RunKind

    train = tune_def(load(file)).train
    store = Store(folder, readonly=True, name=STORE_NAME)
    try:
        blocks: dict[int, list] = {}
        for r in store.rows():
            if RunKind.of(r.idx) is RunKind.TRAIN:
                blocks.setdefault(r.idx // train, []).append(r)
    finally:
        store.close()
    out = []
    for b, rows in sorted(blocks.items()):
        ok = [r.metrics for r in rows if r.status is RunStatus.OK]
        row = {"candidate": b, "runs": len(rows), "failed": len(rows) - len(ok)}
        for k in METRICS:
            row[k] = (float(np.quantile([m.column(k) for m in ok], 0.9)) if len(ok) == len(rows)
                      else None)
        out.append(row)
    return out


def same_draws() -> bool:
    """Whether both files validate on the same 200 held-out plant draws (the CF-RABC file
    inherits ``[campaign]`` and ``[tune]``'s draws from ``tune-example2``)."""
    from rabc.scenarios import load
    from rabc.tuning.definition import tune_def

    draws = [tune_def(load(f)).plant_draws("holdout") for f in FILES.values()]
    return draws[0] == draws[1] and len(draws[0]) == 200


def figure(cands: dict[str, list[dict]], tuned: dict[str, dict | None], path: Path) -> None:
    """IAE q90 against TV(v) q90 of every candidate of both tunes (training draws) and their
    fronts, with the tuned controllers on the held-out draws."""
    from rabc import plots

    points = {LABELS[k]: ([c["tv_v"] if c["tv_v"] is not None else np.nan for c in rows],
                          [c["iae"] if c["iae"] is not None else np.nan for c in rows])
              for k, rows in cands.items()}
    marks = {f"{LABELS[k]} tuned, held-out draws": (t["tv_v"], t["iae"])
             for k, t in tuned.items() if t is not None}
    plots.save(plots.fig_tradeoff_front(
        points, marks, xlabel="TV(v) q90 over 80 s", ylabel="IAE q90 over 80 s",
        title="tune-example2: every candidate of each tune, 24 training draws"), path)


def nominal_search(tv_max: float, evals: int = 1500, wide: bool = False, seed: int = 3) -> dict:
    """The smallest IAE of CF-RABC on the nominal plant of the CF-RABC file (its sampled
    settings, noise seed of the file) with TV(v) at most ``tv_max``: CMA-ES on the tuned
    fields (log scale; ``omega_scale`` within [0.55, 10]), a penalty above ``tv_max``."""
    import cma

    from rabc.scenarios import load
    from rabc.scenarios.runner import ScenarioRunner
    from rabc.simulation.metrics import metrics
    from rabc.tuning.definition import tune_def

    sc = load(FILES["cf_rabc"])
    boxes = {p.path: (p.low, p.high) for p in tune_def(sc).parameters}
    boxes["controller.omega_scale"] = (0.55, 10.0)
    if wide:
        for k in ("controller.k[1]", "controller.Gamma", "controller.gamma[0]",
                  "controller.gamma[1]"):
            boxes[k] = (boxes[k][0], 10 * boxes[k][1])
        boxes["controller.zeta"] = (0.3, boxes["controller.zeta"][1])
    names = list(boxes)
    run_ = ScenarioRunner(sc, certificate=False)
    seen: list[dict] = []

    def values(u) -> dict:
        return {k: lo * (hi / lo) ** float(np.clip(x, 0.0, 1.0))
                for k, (lo, hi), x in zip(names, boxes.values(), u, strict=True)}

    def cost(u) -> float:
        vals = values(u)
        try:
            m = metrics(run_.run(vals).result)
        except ValueError:
            return 1e3
        if not m.success:
            return 1e3
        seen.append({"iae": m.iae, "tv_v": m.tv_v, **vals})
        return float(np.log(m.iae) + 5.0 * max(0.0, m.tv_v / tv_max - 1.0))

    es = cma.CMAEvolutionStrategy([0.5] * len(names), 0.25,
                                  {"bounds": [0, 1], "seed": seed, "maxfevals": evals,
                                   "verbose": -9})
    while not es.stop():
        x = es.ask()
        es.tell(x, [cost(u) for u in x])
    ok = [r for r in seen if r["tv_v"] <= tv_max]
    return {"tv_max": tv_max, "evaluations": len(seen), "wide": wide, "boxes": boxes,
            "best": min(ok, key=lambda r: r["iae"]) if ok else None}


def stored_at(folder: Path) -> str | None:
    """``commit date`` of the last commit that changed ``folder`` (None outside a git
    checkout): when a stored tune was measured."""
    try:
        proc = subprocess.run(["git", "log", "-1", "--format=%h %cs", "--", str(folder)],
                              cwd=ROOT, capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout.strip() or None if proc.returncode == 0 else None


def run(options: dict | None = None) -> dict:
    """The section of ``python -m benchmarks``: the tunes of ``options["folders"]`` (label ->
    tune folder; default the stored ones, which are read, not run again: the two tunes take
    about 1.5 h)."""
    given = (options or {}).get("folders")
    folders = {k: Path(v) for k, v in (given or
                                        {k: STORED / k.replace("_", "-") for k in FILES}).items()}
    rows = {k: summary(f) for k, f in folders.items()}
    out: dict = {"folders": {k: str(f) for k, f in folders.items()}, **rows,
                 "same_holdout_draws": same_draws()}
    if not given:
        out["stored"] = {k: stored_at(f) for k, f in folders.items()}
    a, b = rows["rabc"]["tuned"], rows["cf_rabc"]["tuned"]
    if a is not None and b is not None:
        ratios = {k: b[k] / a[k] for k in ("iae", "tv_v")}
        out["summary"] = {f"cf_tuned_{k}_ratio": v for k, v in ratios.items()}
        out["targets_met"] = all(ratios[k] <= TARGETS[k] for k in TARGETS)
    return out


def markdown(r: dict) -> str:
    lines = ["## CF-RABC tuned against RABC tuned (`benchmarks/designs/cf_tuned.py`)", ""]
    if r.get("stored"):
        when = "; ".join(f"{LABELS[k]} at commit {v.split()[0]} ({v.split()[1]})" if v
                         else f"{LABELS[k]} at an unknown commit" for k, v in r["stored"].items())
        lines += ["The stored tunes of `docs/cf-tuned` (each `rabc tune` with its file's 40 "
                  "generations, about 1.5 h for both), read, not run again by `python -m "
                  f"benchmarks`; measured {when}. `python -m "
                  "benchmarks.designs.cf_tuned --tune` runs them afresh.", ""]
    lines += ["| held-out draws (200) | generations | IAE q90 | TV(v) q90 | "
             "max \\|e\\| 50–80 s q90 | constraints met |", "|---|---|---|---|---|---|"]
    for k in FILES:
        for which in ("baseline", "tuned"):
            x = r[k][which]
            label = f"{LABELS[k]}, {'file gains' if which == 'baseline' else 'tuned'}"
            if x is None:
                lines.append(f"| {label} | {r[k]['generations']} | no candidate met every "
                             "constraint | | | |")
                continue
            met = "—" if which == "baseline" else ("yes" if x["feasible"] else "no")
            lines.append(f"| {label} | {r[k]['generations']} | {x['iae']:.4g} | "
                         f"{x['tv_v']:.4g} | {x['max_abs_error_50_80']:.4g} | {met} |")
    lines.append("")
    s = r.get("summary")
    if s is None:
        lines.append("CF-RABC tuned / RABC tuned: not measured (a tune wrote no tuned "
                     "controller); the targets are not shown to hold")
    else:
        for key, name in (("iae", "IAE q90"), ("tv_v", "TV(v) q90")):
            v = s[f"cf_tuned_{key}_ratio"]
            lines.append(f"- CF-RABC tuned / RABC tuned, {name}: {v:.3g} (target <= "
                         f"{TARGETS[key]:g}: {'met' if v <= TARGETS[key] else 'NOT met'})")
    for k in FILES:
        t = r[k]["tuned"]
        if t is not None:
            vals = ", ".join(f"{n.removeprefix('controller.')} = {v:.4g}"
                             for n, v in t["values"].items())
            lines.append(f"- {LABELS[k]} tuned: {vals}")
    lines.append(f"- the same 200 held-out plant draws: {r['same_holdout_draws']}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tune", action="store_true", help="run both tunes into --out first")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks" / "out" / "cf_tuned")
    ap.add_argument("--rabc", type=Path, help="a finished tune folder of tune-example2")
    ap.add_argument("--cf", type=Path, help="a finished tune folder of the CF-RABC file")
    ap.add_argument("--nominal", action="store_true", help="the nominal-plant search only")
    ap.add_argument("--wide", action="store_true", help="--nominal in wider boxes")
    ap.add_argument("--tv-max", type=float, default=6.65e4)
    args = ap.parse_args(argv)
    if args.nominal:
        res = nominal_search(args.tv_max, wide=args.wide)
        print(json.dumps(res, indent=1))
        return 0
    folders = None
    if args.tune:
        folders = {k: args.out / k for k in FILES}
        for k, f in FILES.items():
            cmd = [sys.executable, "-m", "rabc", "tune", f, "--out", str(folders[k]),
                   "--no-progress"]
            # exit status 1: the tune ran, but its tuned controller misses a constraint
            if subprocess.run(cmd, cwd=ROOT).returncode not in (0, 1):
                return 1
    elif args.rabc or args.cf:
        if not (args.rabc and args.cf):
            ap.error("--rabc and --cf go together")
        folders = {"rabc": args.rabc, "cf_rabc": args.cf}
    res = run({"folders": folders})
    args.out.mkdir(parents=True, exist_ok=True)
    if folders is not None:  # every candidate's training numbers, and the figure
        cands = {k: candidates(folders[k], FILES[k]) for k in FILES}
        for k, rows in cands.items():
            (folders[k] / "candidates.json").write_text(json.dumps(rows, indent=1) + "\n")
        figure(cands, {k: res[k]["tuned"] for k in FILES}, args.out / "cf_tuned_front.png")
    (args.out / "cf_tuned.json").write_text(json.dumps(res, indent=1, default=float) + "\n")
    print(markdown(res))
    return 0


if __name__ == "__main__":
    sys.exit(main())
