"""RABC tuned against CF-RABC tuned on ``tune-example2``: the table of docs/cf-rabc.md.

Reads the stored outputs of the two tunes (``tune.json`` of each, copied to ``docs/cf-tuned``)
and checks that both were validated on the same held-out plant draws::

    PYTHONPATH=src python docs/cf_tuned.py                       # the stored outputs
    PYTHONPATH=src python docs/cf_tuned.py OUT_RABC OUT_CF       # two tune folders

The tunes themselves (about an hour together on two shared cores)::

    rabc tune tune-example2 --generations 4 --out out/tune-rabc
    rabc tune docs/cf-tuned/cf-tune-example2.toml --generations 4 --out out/tune-cf
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent / "cf-tuned"
FILES = {"RABC": "tune-example2", "CF-RABC": str(HERE / "cf-tune-example2.toml")}
TARGETS = {"iae": 1.0, "tv_v": 0.1}  # CF-RABC tuned / RABC tuned, at most (issue 18)


def summary(folder: Path) -> dict:
    """The held-out rows of one tune: IAE q90 (the objective), TV(v) q90, max |e| q90."""
    data = json.loads((folder / "tune.json").read_text())
    out = {"tuned": None, "values": {}}
    for which in ("baseline", "tuned"):
        if data[which] is None:  # no candidate met every constraint on the training draws
            continue
        h = data[which]["holdout"]
        # "90 % quantile of tv_v ≤ 0.5 × the baseline's": keyed by the metric
        by = {c["constraint"].split(" of ")[1].split(" ")[0]: c for c in h["constraints"]
              if "limit" in c}
        out[which] = {"iae_q90": h["objective"], "feasible": h["feasible"],
                      "failed_runs": h["failed_runs"],
                      **{k: by[k]["value"] for k in by}}
        out["values"] = data[which]["values"]
    out["generations"] = data["generations"]
    return out


def candidates(store: Path, train: int = 24) -> list[dict]:
    """Every candidate of a tune on its training draws, from its store (``tune.sqlite``):
    IAE q90, TV(v) q90, max |e| 50–80 s q90 and its failed runs (the baseline first)."""
    import sqlite3

    import numpy as np

    con = sqlite3.connect(f"file:{store}?mode=ro", uri=True)
    blocks: dict[int, list] = {}
    for idx, status, metrics in con.execute("select idx, status, metrics from runs "
                                            "where idx < 1000000000 order by idx"):
        blocks.setdefault(idx // train, []).append((status, json.loads(metrics or "{}")))
    con.close()
    out = []
    for b, rows in sorted(blocks.items()):
        ok = [m for st, m in rows if st == "ok"]
        row = {"candidate": b, "runs": len(rows), "failed": len(rows) - len(ok)}
        for k in ("iae", "tv_v", "max_abs_error_50_80"):
            row[k] = (float(np.quantile([m[k] for m in ok], 0.9))
                      if ok and len(ok) == len(rows) else float("nan"))
        out.append(row)
    return out


def holdout(file: str, folder: Path, block: int, workers: int = 2) -> dict:
    """One training candidate of a finished tune (``block`` of :func:`candidates`) on the
    tune's 200 held-out draws, stored in the tune's own store at the index the tune gives a
    tuned candidate's held-out runs; the same summary as ``tune.json``'s."""
    import math

    from rabc.campaign.store import Store
    from rabc.scenarios import load
    from rabc.tuning import optimizer as opt
    from rabc.tuning.definition import tune_def

    sc = load(file)
    td = tune_def(sc)
    popsize = td.popsize or 4 + int(3 * math.log(len(td.parameters)))
    gen, index = divmod(block - 1, popsize)
    store = Store(folder, name=opt.STORE_NAME, lock=True)
    try:
        store.claim(*opt.fingerprint(sc, td))
        ev = opt._Evaluator(sc, td, sc.options, store, {"workers": workers, "scheduler": None,
                                                        "chunk_size": None, "mp_context": None})
        drawn = ev.rows[block * td.train]["drawn"]
        values = {k: v for k, v in drawn.items() if k.startswith("controller.")}
        base = opt.Candidate(-1, 0, opt.baseline_of(td, sc))
        ev.runs([(base, "holdout", opt._HOLDOUT_BASE)])
        m, f = ev.metrics("holdout", opt._HOLDOUT_BASE)
        href = {c: opt.metric_value(c, m) for c in td.constraints if c.metric}
        cand = opt.Candidate(gen, index, values)
        hbase = opt._TUNED_HOLDOUT + (gen * popsize + index) * td.holdout
        ev.runs([(cand, "holdout", hbase)])
        m, f = ev.metrics("holdout", hbase)
        k = opt._NOMINAL + 1 + gen * popsize + index
        opt._assess(td, cand, m, f, ev.gain_condition(cand), opt._cert_of(ev, cand, k), href)
        return {"values": values, "holdout": cand.summary()}
    finally:
        store.close()


def same_draws() -> bool:
    """Whether both files' held-out plant draws are the same (they are drawn from the
    ``[campaign]`` and ``[tune]`` tables, which the CF-RABC file inherits unchanged)."""
    from rabc.scenarios import load
    from rabc.tuning.definition import tune_def

    draws = [tune_def(load(f)).plant_draws("holdout") for f in FILES.values()]
    return draws[0] == draws[1] and len(draws[0]) == 200


def table(folders: dict[str, Path]) -> str:
    rows = {name: summary(f) for name, f in folders.items()}
    key_tv, key_e = "tv_v", "max_abs_error_50_80"
    lines = ["| held-out draws (200) | IAE q90 | TV(v) q90 | max \\|e\\| 50–80 s q90 | "
             "constraints met |", "|---|---|---|---|---|"]
    for name, r in rows.items():
        for which in ("baseline", "tuned"):
            x = r[which]
            label = f"{name}, {'file gains' if which == 'baseline' else 'tuned'}"
            if x is None:
                lines.append(f"| {label} | no candidate of {r['generations']} generations met "
                             "every constraint | | | |")
                continue
            met = "—" if which == "baseline" else ("yes" if x["feasible"] else "no")
            lines.append(f"| {label} | {x['iae_q90']:.4g} | {x[key_tv]:.4g} | "
                         f"{x[key_e]:.4g} | {met} |")
    cf_label = "CF-RABC tuned"
    extra = folders["CF-RABC"] / "candidate-10-holdout.json"
    if extra.is_file():  # no feasible CF-RABC candidate: the one of the stated rule, held out
        h = json.loads(extra.read_text())["holdout"]
        by = {c["constraint"].split(" of ")[1].split(" ")[0]: c for c in h["constraints"]
              if "limit" in c}
        lines.append(f"| CF-RABC, training candidate 10 (not feasible) | {h['objective']:.4g} | "
                     f"{by[key_tv]['value']:.4g} | {by[key_e]['value']:.4g} | no |")
        if rows["CF-RABC"]["tuned"] is None:
            cf_label = "CF-RABC candidate 10"
            rows["CF-RABC"]["tuned"] = {"iae_q90": h["objective"], key_tv: by[key_tv]["value"]}
            rows["CF-RABC"]["values"] = h["values"]
    a, b = rows["RABC"]["tuned"], rows["CF-RABC"]["tuned"]
    lines.append("")
    if a is not None and b is not None:
        iae, tv = b["iae_q90"] / a["iae_q90"], b[key_tv] / a[key_tv]
        lines += [f"{cf_label} / RABC tuned: IAE q90 {iae:.3g} (target <= "
                  f"{TARGETS['iae']:g}: {'met' if iae <= TARGETS['iae'] else 'NOT met'}), "
                  f"TV(v) q90 {tv:.3g} (target <= {TARGETS['tv_v']:g}: "
                  f"{'met' if tv <= TARGETS['tv_v'] else 'NOT met'})", ""]
    else:
        lines += ["CF-RABC tuned / RABC tuned: not measured (a tune found no feasible "
                  "candidate); the targets are NOT shown to hold", ""]
    for name, r in rows.items():
        if r["tuned"] is not None:
            vals = ", ".join(f"{k.removeprefix('controller.')} = {v:.4g}"
                             for k, v in r["values"].items())
            lines.append(f"- {cf_label if name == 'CF-RABC' else 'RABC tuned'}: {vals}")
    lines.append(f"- the same 200 held-out plant draws: {same_draws()}")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if argv[:1] == ["--candidates"]:  # from the stores of two tune folders, into docs/cf-tuned
        for name, folder in zip(("rabc", "cf-rabc"), argv[1:], strict=True):
            rows = candidates(Path(folder) / "tune.sqlite")
            (HERE / name / "candidates.json").write_text(json.dumps(rows, indent=1) + "\n")
        return 0
    if argv[:1] == ["--holdout"]:  # FILE FOLDER BLOCK: a training candidate, held out
        file, folder, block = argv[1], Path(argv[2]), int(argv[3])
        print(json.dumps(holdout(file, folder, block), indent=1, default=str))
        return 0
    if len(argv) == 2:
        folders = dict(zip(FILES, map(Path, argv), strict=True))
    else:
        folders = {"RABC": HERE / "rabc", "CF-RABC": HERE / "cf-rabc"}
    print(table(folders))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
