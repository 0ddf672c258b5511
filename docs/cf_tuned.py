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
    out = {}
    for which in ("baseline", "tuned"):
        h = data[which]["holdout"]
        # "90 % quantile of tv_v ≤ 0.5 × the baseline's": keyed by the metric
        by = {c["constraint"].split(" of ")[1].split(" ")[0]: c for c in h["constraints"]
              if "limit" in c}
        out[which] = {"iae_q90": h["objective"], "feasible": h["feasible"],
                      "failed_runs": h["failed_runs"],
                      **{k: by[k]["value"] for k in by}}
    out["values"] = data["tuned"]["holdout"]["values"]
    out["definition"] = data["definition"]
    return out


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
            lines.append(f"| {label} | {x['iae_q90']:.4g} | {x[key_tv]:.4g} | "
                         f"{x[key_e]:.4g} | {'yes' if x['feasible'] else 'no'} |")
    a, b = rows["RABC"]["tuned"], rows["CF-RABC"]["tuned"]
    iae, tv = b["iae_q90"] / a["iae_q90"], b[key_tv] / a[key_tv]
    lines += ["", f"CF-RABC tuned / RABC tuned: IAE q90 {iae:.3g} (target <= "
                  f"{TARGETS['iae']:g}: {'met' if iae <= TARGETS['iae'] else 'NOT met'}), "
                  f"TV(v) q90 {tv:.3g} (target <= {TARGETS['tv_v']:g}: "
                  f"{'met' if tv <= TARGETS['tv_v'] else 'NOT met'})", ""]
    for name, r in rows.items():
        vals = ", ".join(f"{k.removeprefix('controller.')} = {v:.4g}"
                         for k, v in r["values"].items())
        lines.append(f"- {name} tuned: {vals}")
    lines.append(f"- the same 200 held-out plant draws: {same_draws()}")
    return "\n".join(lines)


def main(argv: list[str]) -> int:
    if len(argv) == 2:
        folders = dict(zip(FILES, map(Path, argv), strict=True))
    else:
        folders = {"RABC": HERE / "rabc", "CF-RABC": HERE / "cf-rabc"}
    print(table(folders))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
