"""``rabc check FILE``: validate a scenario file and say what it would run, running nothing.

The file is read and checked as ``rabc simulate`` reads it (every table: ``[campaign]`` and
``[tune]`` too), its controller is synthesised (so that an expression that cannot be built is
found now) and the gain condition (53) is evaluated; nothing is simulated (but two output
steps, where an ``[acceptance]`` criterion names an estimate or a parameter: they tell which
the controller has) and nothing is written.
"""

from __future__ import annotations

import argparse

from ..campaign import campaign_def
from ..design.law import design_label
from ..design.rates import rate_check
from ..scenarios.defaults import describe_sizes
from ..scenarios.runner import check_acceptance_metrics
from ..tuning.definition import tune_def
from ._exit import exit_statuses
from ._limits import add_t_final_argument, with_t_final
from .simulate import build_loop, default_out, load_scenario

__all__ = ["add_parser", "describe", "run"]


def add_parser(sub) -> argparse.ArgumentParser:
    p = sub.add_parser(
        "check", help="validate a scenario file and print what it would run",
        epilog=exit_statuses("the file is valid (a gain condition (53) that does not hold is "
                             "reported, as rabc simulate would)"),
        description="Read and check a scenario file (every table, [campaign] and [tune] too), "
                    "synthesise its controller and print what rabc simulate, rabc campaign "
                    "and rabc tune would run with it. Nothing is simulated or written.")
    p.add_argument("file", metavar="FILE", help="scenario file, or the name of a shipped one")
    add_t_final_argument(p)
    return p


def describe(scenario, law, reference=None) -> list[str]:
    """What each command would run with ``scenario``, its synthesised ``law`` and its
    ``reference`` (built when not given), one line per item, and the sizes the controller
    uses."""
    lines = [f"{scenario.name}: a valid scenario ({' ← '.join(scenario.sources)})"]
    if scenario.description:
        lines.append(f"  {scenario.description}")
    theta = ", ".join(scenario.theta_names) or "none"
    lines.append(f"plant: order {scenario.order}, states {', '.join(scenario.states)}; "
                 f"unknown parameters θ: {theta}")
    ref = reference or scenario.reference()
    lines.append(f"reference: y_d(t) = {ref.text}")
    gc = law.gain_condition()
    lines.append(f"controller: {design_label(scenario.controller_type)}; gain condition (53): "
                 + ("not part of this design" if gc is None else
                    f"holds (λ_min(Λ) = {gc.lambda_min:.4g})" if gc.ok else
                    "does NOT hold: " + gc.message().split(": ", 1)[1]))
    o = scenario.options
    run = (f"continuous time to t_final = {scenario.t_final:g} s, CVODES rtol = {o.rtol:g}, "
           f"atol = {o.atol:g}, output every {o.dt:g} s, at most {o.max_steps} steps")
    s = scenario.sampled
    if s is not None:
        run = (f"sampled data to t_final = {scenario.t_final:g} s: the controller every "
               f"Ts = {s.Ts:g} s ({s.method}) with a zero-order hold, the plant by "
               f"{s.plant_integrator}")
        extras = [f"{k} {v:g}" if isinstance(v, float) else f"{k} {v}"
                  for k, v in (("noise", s.noise), ("quantisation", s.quantisation),
                               ("saturation |v| <=", s.saturation),
                               ("rate limit |dv/dt| <=", s.rate_limit))
                  if v not in (None, 0.0)]
        run += "".join(f", {e}" for e in extras) + (", one-sample delay" if s.delay else "")
        m, est = scenario.measurement, scenario.estimator
        if m is not None:
            run += (", sensors on " + ", ".join(
                f"{nm} (σ = {sd:g}" + (f", resolution {q:g})" if q else ")")
                for nm, sd, q in zip(m.outputs, m.noise, m.quantisation, strict=True)))
        if est.active:
            lumped = est.lumped_state(m is None or m.every_state(scenario.states))
            run += (f", the law reads the {'EKF' if est.type == 'ekf' else 'high-gain observer'}"
                    f"'s estimate" + (" (with the lumped input state)" if lumped else "")
                    + " (no certificate applies)")
    lines.append(f"rabc simulate: {run}; writes to {default_out(scenario, s)}")
    if s is not None:
        fit = rate_check(law, s.Ts, scenario.t_final)
        lines.append(f"rates against Ts = {s.Ts:g} s: "
                     + ("every gain, robust gain and filter frequency fits" if not fit else
                        f"{len(fit)} do not fit"))
        lines += [f"  {ln}" for ln in fit]
    lines += ["sizes the controller uses (unit; where each comes from):",
              *(f"  {ln}" for ln in describe_sizes(scenario, law))]
    if scenario.acceptance:
        lines.append("acceptance: " + "; ".join(f"{c.label} {c.limit}"
                                                for c in scenario.acceptance.criteria))
    if scenario.campaign is not None:
        cd = campaign_def(scenario)
        lines.append(f"rabc campaign: {cd.total} runs drawing {', '.join(cd.parameters)} "
                     f"(seed {cd.seed})")
    if scenario.tune is not None:
        td = tune_def(scenario)
        lines.append(f"rabc tune: {len(td.parameters)} controller fields "
                     f"({', '.join(p.path for p in td.parameters)}), "
                     f"{td.generations} generations on {td.train} training draws, validated "
                     f"on {td.holdout}; objective: {td.describe_objective()}; "
                     f"{len(td.constraints)} constraints")
    return lines


def run(args) -> int:
    scenario = with_t_final(load_scenario(args.file), args.t_final)
    loop = build_loop(scenario, "check")
    check_acceptance_metrics(scenario, loop)
    print("\n".join(describe(scenario, loop.law, loop.reference)))
    return 0
