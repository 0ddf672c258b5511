"""What a tune writes: the tuned scenario file, ``tune.json``, ``tune.md`` and its figures.

Every file is written atomically, so a crash never leaves half of one.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from .. import plots
from .._io import atomic_write_text
from ..scenarios import Scenario, ScenarioRunner
from .optimizer import Candidate, TuneResult

__all__ = ["tuned_scenario_text", "write_tune_report"]


def tuned_scenario_text(scenario: Scenario, values: dict[str, float], source: str) -> str:
    """The scenario with the tuned values, as a self-contained TOML file (``base`` merged)."""
    import tomli_w  # an optional dependency: pip install "rabc[tune]"

    data = scenario.with_values(values).data
    data = {k: v for k, v in data.items() if k != "base"}
    data["name"] = f"{scenario.name}-tuned"[:100]
    data["description"] = (f"{scenario.data.get('description', scenario.name)} — tuned by "
                           "rabc tune")
    head = (f"# Written by `rabc tune {source}`: the scenario with the tuned controller values\n"
            f"# ({', '.join(f'{k} = {v:.6g}' for k, v in values.items())}).\n"
            "# Runnable as is by rabc simulate and rabc campaign.\n\n")
    return head + tomli_w.dumps(data)


def _num(x) -> str:
    if x is None:
        return ""
    if isinstance(x, bool):
        return "yes" if x else "no"
    if isinstance(x, float) and not math.isfinite(x):
        return "—"
    return f"{x:.4g}" if isinstance(x, float) else str(x)


def _table(rows: list[tuple], head: tuple) -> list[str]:
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(_num(c) if not isinstance(c, str) else c for c in r) + " |"
            for r in rows]
    return out


HEAD = ("", "baseline", "tuned", "tuned ÷ baseline, or the constraint")


def _compare(td, before: Candidate, after: Candidate | None) -> list[tuple]:
    rows = [("objective: " + td.describe_objective(), before.objective,
             after.objective if after else None,
             after.objective / before.objective if after and before.objective else None)]
    for k, c in enumerate(td.constraints):
        b = before.constraints[k]
        a = after.constraints[k] if after else None
        lim = a.limit if a is not None and a.is_limit else b.limit
        rows.append((c.describe() + (f" (limit {lim:.4g})" if isinstance(lim, float) else ""),
                     b.value, a.value if a else None, "met" if a and a.ok else
                     ("not met" if after else "")))
    return rows


def write_tune_report(result: TuneResult, scenario: Scenario, source: str) -> list[str]:
    """Write the tuned file (when a tuned controller was found), ``tune.json``, ``tune.md``
    and the figures into ``result.out``; returns the file names."""
    out, td = Path(result.out), result.definition
    files = []
    best = result.best
    tuned_name = None
    if best is not None:
        tuned_name = f"{scenario.name}-tuned.toml"
        atomic_write_text(out / tuned_name, tuned_scenario_text(scenario, best.values, source))
        files.append(tuned_name)

    conv = plots.fig_tune_convergence([[c.objective for c in gen] for gen in result.history],
                                      [[c.feasible for c in gen] for gen in result.history],
                                      result.baseline.objective, td.describe_objective())
    plots.save(conv, out / "convergence.png")
    files.append("convergence.png")
    if best is not None:
        run = ScenarioRunner(scenario, certificate=False)
        before, after = run.run().result, run.run(best.values).result
        plots.save(plots.fig_before_after(before, after), out / "nominal.png")
        files.append("nominal.png")

    summary = {
        "scenario": scenario.name, "source": source, "definition": td.to_json(),
        "baseline": {"values": result.baseline.values,
                     "train": result.baseline.to_json(),
                     "holdout": result.holdout["baseline"].to_json()},
        "tuned": None if best is None else {
            "values": best.values, "train": best.to_json(),
            "holdout": result.holdout["tuned"].to_json(), "file": tuned_name},
        "generations": len(result.history),
        "evaluations": sum(len(g) for g in result.history),
        "runs_simulated_now": result.ran, "wall_s": result.wall_s, "ok": result.ok,
    }
    atomic_write_text(out / "tune.json", json.dumps(summary, indent=1, default=str) + "\n")
    files.append("tune.json")

    md = [f"# Tuning of `{scenario.name}`", "",
          f"Objective: {td.describe_objective()}, over {td.train} training draws of the plant "
          f"(`[campaign.parameters]`); validated on {td.holdout} held-out draws. CMA-ES, "
          f"{len(result.history)} generations of {len(result.history[0]) if result.history else 0}"
          f" candidates; {result.ran} runs simulated in this call ({result.wall_s:.0f} s).", ""]
    if best is None:
        md += ["**No candidate met every constraint; no tuned controller is written.** How "
               "many of the candidates met each constraint:", ""]
        cands = [c for gen in result.history for c in gen]
        rows = []
        for k, c in enumerate(td.constraints):
            met = sum(x.constraints[k].ok for x in cands) if cands else 0
            rows.append((c.describe(), f"{met} of {len(cands)} candidates"))
        md += _table(rows, ("constraint", "met by")) + [""]
    else:
        md += ["Tuned values (written to `" + tuned_name + "`):", ""]
        md += _table([(p.path, result.baseline.values[p.path], best.values[p.path],
                       f"[{p.low:g}, {p.high:g}], {p.scale}") for p in td.parameters],
                     ("field", "baseline", "tuned", "box")) + [""]
        md += ["## Held-out draws", ""]
        md += _table(_compare(td, result.holdout["baseline"], result.holdout["tuned"]),
                     HEAD) + [""]
        md += ["## Training draws", ""]
        md += _table(_compare(td, result.baseline, best), HEAD) + [""]
        md += ["## Nominal plant", "", "![before and after](nominal.png)", ""]
    md += ["## Convergence", "", "![convergence](convergence.png)", ""]
    atomic_write_text(out / "tune.md", "\n".join(md))
    files.append("tune.md")
    return files
