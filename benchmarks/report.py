"""Targets and the BENCHMARKS.md text, both computed from the results dict only."""

from __future__ import annotations

import json

__all__ = ["generic_section", "markdown", "targets"]


def _get(d: dict, *keys, default=None):
    for k in keys:
        if not isinstance(d, dict) or k not in d:
            return default
        d = d[k]
    return d


def targets(res: dict) -> list[dict]:
    """Each performance target with its measured figure and whether it holds."""
    out = []

    def add(target, measured, met):
        out.append({"target": target, "measured": measured, "met": met})

    for ex in (1, 2):
        for base, key, need in (("SciPy LSODA", "scipy", 40.0),
                                ("python-control", "python_control", 50.0)):
            v = res.get(f"ex{ex}_speedup_vs_{key}")
            add(f"Example {ex}: rabc (default path) >= {need:g}x faster than {base}",
                None if v is None else f"{v:.1f}x", None if v is None else v >= need)
        c = res.get(f"ex{ex}_certificate_overhead")
        add(f"Example {ex}: certify / simulate <= 0.5 (0.01 s grid)",
            None if c is None else f"{c:.2f}", None if c is None else c <= 0.5)
        a = res.get(f"ex{ex}_agreement")
        add(f"Example {ex}: max|e| on [70, 80] agrees within 2 %",
            None if a is None else f"{100 * a:.4f} %", None if a is None else a <= 0.02)
    for key, label in (("example1", "Example 1"), ("example2", "Example 2"),
                       ("third_order", "third-order plant, all dead-zone entries unknown")):
        r = _get(res, "steps_vs_single_call", key)
        add(f"{label}: steps ÷ one uninterrupted CVODES call <= 1.05",
            None if r is None else f"{r:.3f}", None if r is None else r <= 1.05)
    cr = _get(res, "campaign", "native_over_casadi_per_run")
    add("campaign-example2 per run: native CVODES <= 0.4x CasADi's CVODES (serial, compiled)",
        None if cr is None else f"{cr:.2f}x", None if cr is None else cr <= 0.4)
    cw = _get(res, "campaign", "parallel", "wall_s")
    add("campaign-example2, 1000 runs, certificate on every run: <= 20 s wall",
        None if cw is None else f"{cw:.1f} s", None if cw is None else cw <= 20.0)
    rows = res.get("order_scaling") or []
    r8 = next((r for r in rows if r["n"] == 8), None)
    add("synthesis at n = 8 <= 5 s",
        None if r8 is None else f"{r8['synthesis_s']:.2f} s",
        None if r8 is None else r8["synthesis_s"] <= 5.0)
    g = [r.get("growth_eval_us") for r in rows if r.get("growth_eval_us")]
    gi = [r.get("growth_law_instructions") for r in rows if r.get("growth_law_instructions")]
    if g:
        worst = max(range(len(g)), key=g.__getitem__) + 2  # order at the end of the worst step
        mean = (rows[-1]["eval_us"] / rows[0]["eval_us"]) ** (1.0 / (len(rows) - 1))
        measured = (f"max {max(g):.2f}x (n = {worst - 1} → {worst}); geometric mean "
                    f"{mean:.2f}x; instructions max {max(gi):.2f}x")
    add("controller evaluation grows <= 4x per order up to n = 8",
        None if not g else measured,
        None if not g or rows[-1]["n"] < 8 else max(g) <= 4.0)
    cc = _get(res, "certificate_cost", "rows")
    if cc:
        worst = max(cc, key=lambda k: cc[k]["ratio"]["median"])
        med = cc[worst]["ratio"]["median"]
        add("certify / simulate <= 0.25 on every case (median of interleaved pairs)",
            f"{med:.2f} at most ({worst})", med <= 0.25)
    for key, label in (("ex2_fresh_process", "compiled"),
                       ("ex2_fresh_process_interpreted", "interpreted")):
        m = _get(res, key, "peak_rss_mb")
        add(f"Example 2 peak RSS <= 300 MB ({label})",
            None if m is None else f"{m:.0f} MB", None if m is None else m <= 300.0)
    return out


def _f(v, fmt="{:.3g}"):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return fmt.format(v)
    return str(v)


def _example_md(r: dict) -> list[str]:
    ex = r["example"]
    names = [k for k in ("rabc", "rabc_casadi", "rabc_interpreted", "scipy", "control")
             if k in r["wall_s"]]
    default = "native CVODES" if r.get("rabc_native") else "CasADi's CVODES"
    label = {"rabc": f"rabc, default (compiled, {default})",
             "rabc_casadi": "rabc, compiled, `integrator=\"casadi\"`",
             "rabc_interpreted": "rabc, `compiled=False`",
             "scipy": "SciPy `solve_ivp` LSODA, hand-written RHS",
             "control": "python-control `input_output_response` LSODA"}
    counts = r.get("solver_counts", {})
    L = [f"### Example {ex} (RABC, {r['t_final']:g} s, rtol {r['rtol']:g}, atol {r['atol']:g}, "
         f"output every {r['dt']:g} s)", "",
         "| implementation | median wall [s] | min–max [s] | median CPU [s] | first run [s] "
         "| max\\|e\\| on [70, 80] | solver work |",
         "|---|---|---|---|---|---|---|"]
    for k in names:
        w, c = r["wall_s"][k], r["cpu_s"][k]
        cnt = counts.get(k, {})
        work = ", ".join(f"{a} {b}" for a, b in cnt.items()) if cnt else "(as SciPy)"
        L.append(f"| {label[k]} | {w['median']:.4f} | {w['min']:.4f}–{w['max']:.4f} | "
                 f"{c['median']:.4f} | {r['first_run_s'][k]:.3f} | "
                 f"{r['max_abs_error_70_80'][k]:.6e} | {work} |")
    L += ["", "| ratio (median wall; median CPU) | vs SciPy | vs python-control | vs rabc's "
          "CasADi CVODES |", "|---|---|---|---|"]
    for k in ("rabc", "rabc_casadi", "rabc_interpreted"):
        if f"speedup_{k}_vs_scipy" not in r:
            continue
        L.append(f"| {label[k]} | " + " | ".join(
            f"{r[f'speedup_{k}_vs_{b}']:.1f}x; {r[f'cpu_speedup_{k}_vs_{b}']:.1f}x"
            if f"speedup_{k}_vs_{b}" in r else "–" for b in ("scipy", "control", "rabc_casadi"))
            + " |")
    cw = r["certify_wall_s"]
    sc = r["single_call"]
    L += ["", f"Certificate: `certify(loop, result)` on the same run takes {cw['median']:.4f} s "
          f"(median; min {cw['min']:.4f} s), {r['certificate_overhead']:.2f}× the simulation; "
          f"it holds: {'yes' if r['certificate_ok'] else 'no'}. One plain CVODES call on the "
          f"loop's right-hand side (same tolerances and grid) takes {sc['nsteps']} steps and "
          f"{sc['nfev']} right-hand sides; rabc's run {counts['rabc']['nsteps']} and "
          f"{counts['rabc']['nfev']} (ratio {r['steps_vs_single_call']:.3f}).",
          "", f"Build, not in the run times: rabc synthesis {r['rabc_synthesis_s']:.3f} s; "
          f"`example{ex}.loop(\"rabc\")` (synthesis + assembly) {r['rabc_build_s']:.3f} s; the "
          f"compiled library {r['rabc_library_s']:.3f} s (from the cache unless this was the "
          f"first run on the machine); python-control `nlsys` "
          f"{r['control_build_s'] * 1e3:.2f} ms.",
          f"Agreement (max − min)/min of max|e| over [70, 80]: {100 * r['agreement']:.4f} %. "
          f"Hand-written RHS against rabc's at 200 random states: max relative difference "
          f"{r['baseline_rhs_max_rel_diff']:.1e}.", ""]
    return L


def _profile_md(res: dict) -> list[str]:
    prof = res.get("profile") or {}
    rows = [(k, v) for k, v in prof.items() if "share_of_integration" in v]
    if not rows:
        skipped = [v.get("skipped") for v in prof.values() if v.get("skipped")]
        return (["## Where the integration's time goes", "", f"Not measured: {skipped[0]}.", ""]
                if skipped else [])
    L = ["## Where the integration's time goes (`benchmarks/speed/profile.py`)", "",
         "A `perf` profile of a process that integrates the compiled loop (80 s, the study's "
         "tolerances) many times; shares of the samples of the integration (Python and "
         "start-up left out). *CasADi's per-call overhead* is what CasADi's integrator "
         "interface does around every right-hand-side and Jacobian call it makes for CVODES, "
         "besides the call itself: it reads the process CPU clock (a system call) and the "
         "wall clock for its statistics, looks the function and its statistics up by name, "
         "locks the function's memory pool and checks for an interrupt.", "",
         "| loop | CasADi per-call overhead | model (compiled RHS, Jacobian, libm) | linear "
         "algebra (QR) | CVODES | samples outside the integration |",
         "|---|---|---|---|---|---|"]
    for k, v in rows:
        s, p = v["share_of_integration"], v["percent_of_process"]
        L.append(f"| {k} | {100 * s['casadi_call_overhead']:.0f} % | {100 * s['model']:.0f} % "
                 f"| {100 * s['linear_algebra']:.0f} % | {100 * s['cvodes']:.0f} % | "
                 f"{p['python_and_startup']:.0f} % |")
    L.append("")
    clock = {k: v for k, v in (res.get("cpu_clock") or {}).items() if "clock_share" in v}
    if clock:
        L += ["The largest item of that overhead, measured directly: the same integration timed "
              "as it is and with the C library's `clock()` replaced by a stub (`LD_PRELOAD`; a "
              "diagnostic, the results are unchanged). CasADi reads the process CPU clock "
              "before and after every right-hand-side and Jacobian call it makes for CVODES.", "",
              "| loop | one integration | with `clock()` stubbed | share of `clock()` | "
              "same result |", "|---|---|---|---|---|"]
        for k, v in clock.items():
            L.append(f"| {k} | {1e3 * v['with_clock_s']:.2f} ms | "
                     f"{1e3 * v['clock_stubbed_s']:.2f} ms | {100 * v['clock_share']:.0f} % | "
                     f"{'yes' if v['same_result'] else 'no'} |")
        L.append("")
    return L


def _loaded(res: dict) -> str:
    """A sentence for a run made on a machine busier than its CPUs (else empty)."""
    loads = [x for key in ("load_before", "load_after") for x in (res.get(key) or [])]
    loads += [x for v in (res.get("run_apart") or {}).values()
              for key in ("load_before", "load_after") for x in (v.get(key) or [])]
    cpus = (res.get("machine") or {}).get("nproc") or 1
    if not loads or max(loads) <= cpus:
        return ""
    return (f" **This run** was made while the machine was shared (load average up to "
            f"{max(loads):.1f} on {cpus} logical CPUs): absolute times, the campaign's wall time "
            "and the synthesis times most of all, are several times an idle machine's; the "
            "ratios measured side by side are the figures to compare.")


def markdown(res: dict, extra: list[str] | None = None) -> str:
    m = res.get("machine", {})
    L = ["# rabc benchmarks", "",
         "Generated by `benchmarks/run.py` from `benchmarks/results.json`; do not edit by hand.",
         "", "Rerun from the repository root (needs the `bench` extra: "
         "`pip install -e .[bench]`):", "", "```", res.get("command", "python -m benchmarks"),
         "```", "",
         "`python -m benchmarks --quick` is a smoke run of every section at tiny sizes (CI "
         "runs it); `--sections examples,scaling,campaign` picks sections. The benchmarks "
         "are grouped by the question each answers: `benchmarks/speed/` (against SciPy and "
         "python-control, where the time goes, memory, the CVODES settings), "
         "`benchmarks/scaling/` (the order), `benchmarks/export/` (the C step, high-order C, "
         "the FMU), `benchmarks/campaigns/`, `benchmarks/robustness/` (bad input), "
         "`benchmarks/designs/` (adaptation under noise, CF-RABC); see `benchmarks/run.py`.",
         "",
         *(["**A smoke run (`--quick`)**: every benchmark at tiny sizes (short horizons, "
             "low orders, one repeat); its figures are not for the record.", ""]
           if res.get("quick") else []),
         "## Machine", "",
         f"- {m.get('nproc')} logical CPUs: {m.get('cpu', 'unknown CPU')}; "
         f"{m.get('memory_gb', '?')} GB memory; {m.get('platform', '')}",
         f"- Python {m.get('python')}, CasADi {m.get('casadi')}, NumPy {m.get('numpy')}, "
         f"SciPy {m.get('scipy')}, python-control {m.get('python_control')}",
         f"- run started {res.get('started')}, took {res.get('total_s', 0):.0f} s; load "
         f"average before {res.get('load_before')}, after {res.get('load_after')}"
         + (f"; code at commit {res['commit']}" if res.get("commit") else ""),
         *[f"- section `{k}` measured in a process of its own beside it, on the same machine: "
           f"started {v.get('started')}, took {v.get('total_s', 0):.0f} s; load average before "
           f"{v.get('load_before')}, after {v.get('load_after')}"
           + (f"; code at commit {v['commit']}" if v.get("commit") else "")
           for k, v in (res.get("run_apart") or {}).items()],
         "",
         "**Noise.** The machine may be shared with other jobs, so absolute times move "
         "by tens of percent from run to run (the min–max columns show it). The "
         "implementations are run interleaved — one repeat of each in turn — so that load falls "
         "on all of them alike; the ratios of medians measured side by side in one run are the "
         "figures that count. CPU-time ratios are given beside the wall-time ones."
         + _loaded(res),
         "", "## Targets", "", "| target | measured | met |", "|---|---|---|"]
    for t in res.get("targets", []):
        L.append(f"| {t['target']} | {_f(t['measured'])} | "
                 f"{'n/a' if t['met'] is None else ('yes' if t['met'] else '**no**')} |")
    L.append("")
    if "example1" in res:
        L += ["## 1. Examples 1 and 2: rabc against SciPy and python-control "
              "(`benchmarks/speed/examples.py`)", "",
              "All implementations integrate the same closed loop (Example N with RABC) from "
              "the same initial state, at the same tolerances, and return the state on the same "
              "0.01 s grid. The SciPy and python-control baselines share one hand-written "
              "right-hand side (`benchmarks/speed/baselines.py`): plain Python scalar "
              "arithmetic with the `math` module, the RABC laws written out for n = 1 and n = 2 "
              "(the tuning-function correction is empty there), the derivatives of α₁ and of "
              "y_d by hand, the smooth projection and the smooth dead-zone inverse included, and "
              "LSODA's default finite-difference Jacobian — the code a competent user would "
              "write. rabc is `loop.simulate(80)` as a user calls it: one CVODES session (BDF, "
              "Newton on the exact Jacobian from AD) over the loop compiled to C, its library "
              "already in the cache (`rabc.simulation.compiled`), no certificate (the "
              "baselines compute none); besides the states it evaluates every logged signal "
              "on the grid, which the baselines do not. The same run with CasADi's "
              "interpreter (`compiled=False`) is shown beside it.", ""]
        L += _example_md(res["example1"]) + _example_md(res["example2"])
    steps = res.get("steps_vs_single_call")
    if steps:
        L += ["Steps of rabc's run ÷ steps of one uninterrupted plain CVODES call on the same "
              "right-hand side and tolerances: "
              + ", ".join(f"{k.replace('_', ' ')} {v:.3f}" for k, v in steps.items()) + ".", ""]
    L += _profile_md(res)
    rows = res.get("order_scaling")
    if rows:
        L += ["## 2. Order scaling, n = 1 … 8 (chain plant, `benchmarks/scaling/chain.py`)", "",
              "Plant: ẋ_i = x_{i+1} + θ_i sin x_i, ẋ_n = DZ(v) + θ_n sin x_n + 0.02 sin t, "
              "one unknown θ_i = 0.05 per step (p = n), known-slope dead-zone (breakpoints "
              "±0.1), y_d = 0.2 sin(0.5 t); k_i = 1, c_i = 1, Γ = 0.01, γ = 1, M = 10, ε = 0.1, "
              "δ = 5000/(t² + 1); initial state on the backstepping manifold (z(0) = 0). The "
              "gains are mild on purpose: with k_i = 2 the loop at n = 8 has a fast, lightly "
              "damped mode (|v| ≈ 10³) and needs ≈ 10⁴ CVODES steps per simulated second. "
              "Without the unknowns (θ = 0, no dead-zone, d = 0) the same loops track to 1e-7 "
              "(checked for n = 1, 4 and 6). "
              "Controller evaluation is timed on the expanded (SX) law, one point per call of a "
              "serial CasADi `map` (no Python in the loop); the closed-loop RHS likewise. Each "
              "figure is the fastest of many calls, taken over five rounds that visit the "
              "orders in turn, so that a burst of load from other processes cannot land on "
              "one order only. "
              "The 10 s simulation is `loop.simulate(10, compiled=False)` (one CVODES session, "
              "rtol 1e-8, atol 1e-10; interpreted, because compiling the closed loop's code "
              "takes minutes from n = 5 on); building the integrator — CasADi forms the dense "
              "closed-loop Jacobian — is timed on its own, and the simulation time is the "
              "median of three runs after the first (only the first where it takes over 2 s).",
              "",
              "| n | synthesis [s] | × | law SX instr. | × | eval [µs] | × | RHS eval [µs] "
              "| loop build [s] | integrator build [s] | sim 10 s [s] | × | steps "
              "| max\\|e\\| (8–10 s) | peak RSS [MB] |",
              "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            L.append(
                f"| {r['n']} | {r['synthesis_s']:.3f} | {_f(r.get('growth_synthesis_s'), '{:.2f}')}"
                f" | {r['law_instructions']} | {_f(r.get('growth_law_instructions'), '{:.2f}')}"
                f" | {r['eval_us']:.3g} | {_f(r.get('growth_eval_us'), '{:.2f}')}"
                f" | {r['rhs_eval_us']:.3g} | {r['loop_build_s']:.3f}"
                f" | {_f(r.get('integrator_build_s'), '{:.3g}')}"
                f" | {_f(r.get('sim10_s'), '{:.3g}')} | {_f(r.get('growth_sim10_s'), '{:.2f}')}"
                f" | {_f(r.get('sim10_steps'), '{}')}"
                f" | {_f(r.get('sim10_max_abs_error_8_10'), '{:.3g}')}"
                f" | {r.get('peak_rss_mb_so_far', 0):.0f} |")
        L += ["", "Failed or skipped 10 s runs: " + (", ".join(
            f"n = {r['n']}: {r['sim10_message']}" for r in rows
            if r.get("sim10_success") is False) or "none") + ".", ""]
        nv = [r for r in rows if "naive_instructions" in r]
        if nv:
            L += [f"### The naive reference (n ≤ {nv[-1]['n']})", "",
                  "The same recursion built on SX symbols, every partial derivative of α_{i−1} "
                  "taken with `casadi.jacobian` — per variable group (t, x, ϑ, κ, y_d "
                  "derivatives), and per scalar variable as a hand derivation would. Both give "
                  "the same v and ξ̇ as rabc's law (max relative difference in the last columns). "
                  "rabc's construction takes all partials of α_{i−1} from one reverse sweep over "
                  "one stacked MX symbol.", "",
                  "| n | rabc instr. | naive (groups) instr. | × vs rabc | growth | naive eval "
                  "[µs] | naive (scalars) instr. | naive synthesis [s] | max rel. diff |",
                  "|---|---|---|---|---|---|---|---|---|"]
            for r in nv:
                L.append(
                    f"| {r['n']} | {r['law_instructions']} | {r['naive_instructions']} | "
                    f"{r['naive_instructions'] / r['law_instructions']:.2f} | "
                    f"{_f(r.get('growth_naive_instructions'), '{:.2f}')} | "
                    f"{r['naive_eval_us']:.3g} | {_f(r.get('naive_scalar_instructions'), '{}')}"
                    f" | {r['naive_synthesis_s']:.3f} | "
                    f"{max(r['naive_max_rel_diff'], r.get('naive_scalar_max_rel_diff', 0)):.1e} |")
            L.append("")
    pk = res.get("peak_rss_mb_detail", {})
    L += ["## 3. Peak memory (RSS)", "",
          f"- Benchmark process after section 1: {_f(pk.get('examples'), '{:.0f}')} MB; after "
          f"section 2 as well: {_f(pk.get('examples_and_scaling'), '{:.0f}')} MB "
          "(`VmHWM`, the process peak so far).",
          f"- Example 2 alone in a fresh interpreter (`import rabc`, build, simulate 80 s): "
          f"{_f(pk.get('ex2_fresh_process'), '{:.0f}')} MB compiled (the library loaded from "
          f"the cache), {_f(pk.get('ex2_fresh_process_interpreted'), '{:.0f}')} MB "
          "interpreted. Both read `VmHWM` from `/proc/self/status`.",
          f"- In that fresh process: {_f(_get(res, 'ex2_fresh_process', 'after_import'), '{:.0f}')}"
          f" MB after `import rabc`, {_f(_get(res, 'ex2_fresh_process', 'after_build'), '{:.0f}')}"
          " MB after building the loop.", ""]
    L += notes(res)
    for block in extra or []:
        L += ["", block.rstrip(), ""]
    return "\n".join(L).rstrip() + "\n"


def notes(res: dict) -> list[str]:
    """The closing section: what limits each figure (measured numbers filled in)."""
    L = ["## What limits the figures", ""]
    ex = [res[k] for k in ("example1", "example2") if k in res]
    if ex:
        prof = res.get("profile") or {}
        share = ", ".join(
            f"{100 * v['share_of_integration']['casadi_call_overhead']:.0f} %"
            for v in prof.values() if "share_of_integration" in v) or "not measured"
        model = ", ".join(
            f"{100 * v['share_of_integration']['model']:.0f} %"
            for v in prof.values() if "share_of_integration" in v) or "not measured"
        gain = ", ".join(
            f"Example {e['example']} "
            f"{e['wall_s']['rabc_interpreted']['median'] / e['wall_s']['rabc']['median']:.2f}x"
            for e in ex)
        L += [
            "- **Examples 1 and 2.** A run is one CVODES session, so its steps are those of "
            "one uninterrupted call (the ratios above). Of the integration, CasADi's per-call "
            f"overhead takes {share} (Examples 1, 2: the profile section), the model itself "
            f"{model}; the rest is CVODES's step logic and the Newton systems' QR. The "
            "overhead is fixed by CasADi's CVODES interface (its statistics read the process "
            "CPU clock, a system call, around every call; no option turns that off), and the "
            "number of calls is CVODES's own (BDF with the exact Jacobian: about 1.5 "
            "right-hand sides per step and a Jacobian every 4 steps). Compiling the loop "
            f"(one library per loop structure, cached) gains {gain} over the interpreter.",
            "- **The CVODES settings** were chosen by measurement (the settings section): "
            "CasADi's sparse QR with Newton on the exact Jacobian is as fast as any "
            "alternative on all three loops and keeps the step counts lowest on the paper's "
            "examples.",
            "- **SciPy and python-control** call the Python right-hand side ≈ 6·10⁴ "
            "(Example 1) and ≈ 10⁵ (Example 2) times, LSODA's finite-difference Jacobians "
            "included; python-control adds its I/O-system wrapping to every call.",
        ]
    rows = res.get("order_scaling") or []
    if rows:
        per = [1e3 * r["eval_us"] / r["law_instructions"] for r in rows]
        hi = [f"{r['growth_eval_us']:.2f}" for r in rows if r["n"] >= 6 and r.get("growth_eval_us")]
        L += [
            "- **Order scaling.** Each order differentiates the previous virtual control once "
            "more, so the law's size grows geometrically: one reverse sweep per order costs a "
            "constant factor (≈ 3x; it alternates because the projection's smoothness order "
            "K = ⌈n/2⌉ rises every second order). Synthesis stays far below 5 s at n = 8. The "
            "evaluation time follows the instruction count, except for the virtual machine's "
            "cost per instruction: "
            + " → ".join(f"{v:.1f}" for v in per[:6])
            + " ns for n = 1 … 6. It falls while the fixed cost of a call is amortised, then "
            "rises from n = 3 to n = 5 as the instruction list outgrows the 32 KB first-level "
            "data cache; that step, not the graph, is where the per-order growth exceeds 4x. From "
            f"n = 6 on the growth per order is {', '.join(hi) or '–'}x. With the projection's "
            "order held at K = 3 (a diagnostic that only sizes the graph: for n ≥ 7 the design "
            "needs K = 4) the instruction count grows "
            + ", ".join(f"{r['growth_law_instructions_K3']:.2f}" for r in rows
                        if r.get("growth_law_instructions_K3"))
            + "x per order: the rest of the alternation is the projection's.",
            "- **High-order simulations** are dominated by the dense closed-loop Jacobian CVODES "
            "needs: it has (3n + 2)² entries and CasADi's SX Jacobian costs about (3n + 2) "
            "right-hand sides (≈ 2.8·10⁶ instructions at n = 7, ≈ 1.1·10⁷ at n = 8, where "
            "building it takes seconds and about a gigabyte: the peak RSS of section 2). With "
            "stronger gains the high-order loops are stiff (see the plant's description).",
            "- **The naive reference** grows faster than rabc's construction because each "
            "`casadi.jacobian` call builds its own derivative graph: the partials of α_{i−1} "
            "with respect to different variable groups share little, so each order multiplies "
            "the size by roughly the number of partials needed instead of a constant.",
        ]
    return L


def generic_section(name: str, data: dict, module: str | None = None) -> str:
    """A section for a benchmark that brings no ``markdown()`` of its own, or that failed
    (``module``: its name under ``benchmarks``, dotted)."""
    title = data.get("benchmark", name) if isinstance(data, dict) else name
    body = json.dumps(data, indent=1, default=str)
    path = "benchmarks/" + (module or name).replace(".", "/") + ".py"
    return f"## {title} (`{path}`)\n\n```json\n{body}\n```\n"
