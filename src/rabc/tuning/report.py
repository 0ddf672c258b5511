"""What a tune writes: the tuned scenario file, ``tune.json``, ``tune.md`` and its figures.

Every file is written atomically, so a crash never leaves half of one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

from .. import plots
from .._io import atomic_write_text
from ..scenarios import Scenario, ScenarioRunner, parse_path
from ..scenarios.files import relocated_base
from .definition import TuneDef
from .optimizer import Candidate, TuneResult

__all__ = ["at_bounds", "tuned_scenario_text", "write_tune_report"]


def tuned_scenario_text(scenario: Scenario, values: Mapping[str, float], source: str,
                        folder: str | Path | None = None) -> str:
    """The scenario's own file with only the tuned ``values`` changed: its comments, layout,
    ``base`` and every other key kept (``name`` gets ``-tuned``, so that its runs do not write
    over the original's). A tuned field the file takes from its ``base`` is added to it.
    ``source`` is how the file was named on the command line; with ``folder``, where the tuned
    file is written, a ``base`` of the user's is named by its path from there.

    Examples
    --------
    >>> from rabc.scenarios import load
    >>> sc = load("example1")
    >>> text = tuned_scenario_text(sc, {"controller.k": 123.5, "controller.delta.a3": 40.0},
    ...                            "example1")
    >>> print(text[text.index("[controller]"):text.index("c = ")])
    [controller]                            # the paper's RABC gains for Example 1
    type = "rabc"
    k = 123.5
    <BLANKLINE>
    >>> [ln for ln in text.splitlines() if ln.startswith("delta")]
    ['delta = { a3 = 40.0, a1 = 1.0, a2 = 1.0 }   # delta(t) = 5000 / (t^2 + 1)']
    """
    import tomlkit  # an optional dependency: pip install "rabc[tune]"

    doc = tomlkit.parse(scenario.text)
    tuned = scenario.with_values(values).data
    for key in values:
        _set(doc, parse_path(key), tuned)
    if folder is not None and "base" in doc:
        doc["base"] = relocated_base(source, doc["base"], folder)
    doc["name"] = f"{scenario.name}-tuned"[:100]
    head = (f"# Written by `rabc tune {source}`: the scenario with the tuned controller values\n"
            f"# ({', '.join(f'{k} = {v:.6g}' for k, v in values.items())}).\n"
            "# Runnable as is by rabc simulate and rabc campaign.\n\n")
    return head + tomlkit.dumps(doc)


def _set(doc, path: tuple, tuned: Mapping) -> None:
    """Set the value at ``path`` of the TOML document ``doc`` to that of the merged data
    ``tuned``; where the document lacks a part of the path (a field of ``base``), add the
    tables down to it and the field's whole value (an array with its other entries)."""
    import tomlkit

    node, merged = doc, tuned
    for i, key in enumerate(path):
        merged = merged[key]
        here = key < len(node) if isinstance(key, int) else key in node
        if i == len(path) - 1 or (not here and not isinstance(merged, dict)):
            node[key] = merged
            return
        if not here:
            node[key] = (tomlkit.inline_table() if isinstance(node, tomlkit.items.InlineTable)
                         else tomlkit.table())
        node = node[key]


def at_bounds(td: TuneDef, values: Mapping[str, float]) -> list[str]:
    """A sentence for each tuned value within 1 % of an end of its box (of the box's width,
    on its scale): the optimiser was stopped by the box, and a better value may lie outside.

    >>> from rabc.scenarios import load
    >>> from rabc.tuning import tune_def
    >>> td = tune_def(load("tune-example2"))
    >>> middle = {p.path: (p.low * p.high) ** 0.5 for p in td.parameters}
    >>> at_bounds(td, {**middle, "controller.eps": 1.99})  # doctest: +NORMALIZE_WHITESPACE
    ['controller.eps = 1.99 is at the upper end of its box [0.005, 2]: a better value may lie
      above it; widen the box in [tune.parameters] and tune again']
    """
    out = []
    for p in td.parameters:
        end = p.at_bound(values[p.path])
        if end is not None:
            side, where = ("upper", "above") if end == "high" else ("lower", "below")
            out.append(f"{p.path} = {values[p.path]:.4g} is at the {side} end of its box "
                       f"[{p.low:g}, {p.high:g}]: a better value may lie {where} it; widen the "
                       "box in [tune.parameters] and tune again")
    return out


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
READING = ("Each row is the objective or one constraint, evaluated on the same draws with the "
           "file's own values (baseline) and with the tuned ones. The last column is their "
           "ratio for the objective (below 1: the tuned controller is better), and for a "
           "constraint whether the tuned controller meets it. A limit on a metric is given in "
           "its row. A check shows its value: λ_min(Λ) of the gain condition (53), met when "
           "positive; the number of runs that stopped before t_final, met when none did; "
           "whether the certificate holds; the share of the draws that pass [acceptance], met "
           "when it is at least its limit.")


def _compare(td, before: Candidate, after: Candidate | None) -> list[tuple]:
    rows = [("objective: " + td.describe_objective(), before.objective,
             after.objective if after else None,
             after.objective / before.objective if after and before.objective else None)]
    for k, c in enumerate(td.constraints):
        b = before.constraints[k]
        a = after.constraints[k] if after else None
        lim = a.limit if a is not None and a.is_limit else b.limit
        rows.append((c.describe() + (f" (limit {lim:.4g})" if isinstance(lim, float)
                                     and not c.check else ""),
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
        atomic_write_text(out / tuned_name,
                          tuned_scenario_text(scenario, best.values, source, out))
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
        "not_tuned": dict(result.skipped),
    }
    atomic_write_text(out / "tune.json", json.dumps(summary, indent=1, default=str) + "\n")
    files.append("tune.json")

    md = [f"# Tuning of `{scenario.name}`", "",
          f"Objective: {td.describe_objective()}, over {td.train} training draws of the plant "
          f"(`[campaign.parameters]`); validated on {td.holdout} held-out draws. CMA-ES, "
          f"{len(result.history)} generations of {len(result.history[0]) if result.history else 0}"
          f" candidates; {result.ran} runs simulated in this call ({result.wall_s:.0f} s).", ""]
    md += [*(f"- **`{k}` {v}.**" for k, v in result.skipped.items()),
           ""] if result.skipped else []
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
                       f"[{p.low:g}, {p.high:g}], {p.scale}"
                       + {"low": " — **at its lower end**", "high": " — **at its upper end**",
                          None: ""}[p.at_bound(best.values[p.path])]) for p in td.parameters],
                     ("field", "baseline", "tuned", "box")) + [""]
        edges = [f"- **At the edge of its box:** {w}." for w in at_bounds(td, best.values)]
        md += [*edges, ""] if edges else []
        md += ["## Held-out draws", "", READING, ""]
        md += _table(_compare(td, result.holdout["baseline"], result.holdout["tuned"]),
                     HEAD) + [""]
        md += ["## Training draws", ""]
        md += _table(_compare(td, result.baseline, best), HEAD) + [""]
        md += ["## Nominal plant", "", "![before and after](nominal.png)", ""]
    md += ["## Convergence", "", "![convergence](convergence.png)", ""]
    atomic_write_text(out / "tune.md", "\n".join(md))
    files.append("tune.md")
    return files
