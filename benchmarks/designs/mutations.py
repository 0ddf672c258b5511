"""Faults a developer could make in RABC and CF-RABC, judged by the certificate alone.

    python -m benchmarks.designs.mutations           # every fault, the certification cases
    python -m benchmarks.designs.mutations --quick   # three faults, 2 s runs

Each fault is one textual change of the design's module (``rabc/design/rabc.py`` or
``cfrabc.py``), applied to a copy of its source that is executed as a fresh module beside the
shipped one: the shipped code is never edited. The mutant's specification, with the
certification cases' fields (:mod:`rabc.study.certification`), is synthesised for their
third-order plant and run for :data:`~rabc.study.certification.T_FINAL` s; the certificate
(:func:`rabc.certify`) alone judges it: a fault is caught when the certificate fails. The
table says how (an identity of the proof, a bound, an assumption, the run stopping), the
tracking error against the unmutated run's, and the test of the suite that catches the fault.
Every fault also fails ``tests/test_certificate.py::test_certificate_catches_fault`` (the
certificate on the same case) and the independent re-derivation test named in its row (the
law's formulas against NumPy and finite differences, without the certificate). The unmutated
designs are run first and must hold; their certificate's cost is measured against their run's
in the same process.
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import sys
import time
import types
from dataclasses import dataclass
from pathlib import Path

__all__ = ["FAULTS", "Fault", "markdown", "mutant_spec", "run"]


@dataclass(frozen=True)
class Fault:
    """One textual change of a design's source: ``old`` (occurring exactly once) by ``new``."""

    design: str  # "rabc" or "cf_rabc"
    name: str
    old: str
    new: str

    @property
    def test(self) -> str:
        """The re-derivation test that catches it (besides the certificate's)."""
        return TESTS[(self.design, self.name)]


_R, _C = "rabc", "cf_rabc"
#: The faults, RABC's then CF-RABC's.
FAULTS = (
    Fault(_R, "θ̂ law: sign flipped", "vt_dot = [Gam[m] * tau[m] for m in range(p)]",
          "vt_dot = [-Gam[m] * tau[m] for m in range(p)]"),
    Fault(_R, "Θ̂ law (|z| steps): sign flipped", 'kappa_dot.append(pr["gamma"][i] * c[i] * '
          "ca.fabs(zi))", 'kappa_dot.append(-pr["gamma"][i] * c[i] * ca.fabs(zi))'),
    Fault(_R, "η̂ law: sign flipped", 'eta_dot = [c[n - 1] * pr["M"][j]',
          'eta_dot = [-c[n - 1] * pr["M"][j]'),
    Fault(_R, "η̂ law: rate halved", 'eta_dot = [c[n - 1] * pr["M"][j]',
          'eta_dot = [c[n - 1] * 0.5 * pr["M"][j]'),
    Fault(_R, "tuning correction ρ_i: z index off by one",
          "rho += c[kk] * z[kk] * dot(dalpha_dvt[kk], Gw)",
          "rho += c[kk] * z[kk - 1] * dot(dalpha_dvt[kk], Gw)"),
    Fault(_R, "tuning correction ρ_i: left out", "if spec.tuning_correction:", "if False:"),
    Fault(_R, "robust term α_is2 dropped",
          "a_i -= ks * zi * Th**2 / (ks * zi * ca.tanh(zi / dl) * Th + dl)",
          "a_i -= 0 * ks * zi * Th**2 / (ks * zi * ca.tanh(zi / dl) * Th + dl)"),
    Fault(_R, "gain k_i halved", "- k[i] * zi + rho", "- 0.5 * k[i] * zi + rho"),
    Fault(_R, "regressor w_i: wrong index in the mixing",
          "wi = [phi[i][m] - dot(g_x, [phi[j][m] for j in range(i)])",
          "wi = [phi[i][m] - dot(g_x, [phi[i][m] for j in range(i)])"),
    Fault(_R, "smooth Θ̂ law on the wrong steps", "smooth = i <= n - 3", "smooth = i < n - 3"),
    Fault(_R, "dead-zone inverse: slopes swapped", "v = smooth_inverse(u_d, thd_hat, eps)",
          "v = smooth_inverse(u_d, [thd_hat[2], thd_hat[1], thd_hat[0], thd_hat[3]], eps)"),
    Fault(_R, "θ̂ projection: box reversed",
          'theta_hat = [project(vt[j], pr["theta_min"][j], pr["theta_max"][j]',
          'theta_hat = [project(vt[j], pr["theta_max"][j], pr["theta_min"][j]'),
    Fault(_R, "α̇_{i−1}: ∂α/∂t left out", "adot_c = g_t + dot(g_r, r[1:i + 2])",
          "adot_c = dot(g_r, r[1:i + 2])"),
    Fault(_R, "α̇_{i−1}: the Θ̂ rates left out", "adot_c += dot(g_ka, kappa_dot[:i])",
          "adot_c += 0 * dot(g_ka, kappa_dot[:i])"),
    Fault(_C, "command filter: ω in place of ω²", "- om[i] ** 2 * (xc[i + 1] - alpha0[i]))",
          "- om[i] * (xc[i + 1] - alpha0[i]))"),
    Fault(_C, "command filter: damping halved", "xcd_dot.append(-2 * ze[i] * om[i] * xcd",
          "xcd_dot.append(-ze[i] * om[i] * xcd"),
    Fault(_C, "compensating signal: filter error left out",
          "+ g[i] * (xc[i + 1] - alpha0[i]))", "+ 0 * g[i] * (xc[i + 1] - alpha0[i]))"),
    Fault(_C, "compensating signal: sign of ξ_{i+1}",
          "comp_dot.append(-k[i] * comp[i] + g[i] * comp[i + 1]",
          "comp_dot.append(-k[i] * comp[i] - g[i] * comp[i + 1]"),
    Fault(_C, "compensating signal: gain halved", "comp_dot.append(-k[i] * comp[i]",
          "comp_dot.append(-0.5 * k[i] * comp[i]"),
    Fault(_C, "θ̂ law: sign flipped", 'vt_dot0 = [pr["Gamma"][m] * sum(',
          'vt_dot0 = [-pr["Gamma"][m] * sum('),
    Fault(_C, "θ̂ law: driven by z̃ instead of z̄", "c[i] * phi[i][m] * zb[i] for i in range(n)",
          "c[i] * phi[i][m] * z[i] for i in range(n)"),
    Fault(_C, "Θ̂ law: driven by z̃ instead of z̄",
          'ka_dot0 = [pr["gamma"][i] * c[i] * ca.fabs(zb[i])',
          'ka_dot0 = [pr["gamma"][i] * c[i] * ca.fabs(z[i])'),
    Fault(_C, "η̂ law: sign flipped", 'eta_dot0 = [c[n - 1] * pr["M"][j]',
          'eta_dot0 = [-c[n - 1] * pr["M"][j]'),
    Fault(_C, "cross-term cancellation left out", "a -= c[i - 1] / c[i] * g[i - 1] * zb[i - 1]",
          "a -= 0 * c[i - 1] / c[i] * g[i - 1] * zb[i - 1]"),
    Fault(_C, "gain k_i halved", "- k[i] * z[i]\n", "- 0.5 * k[i] * z[i]\n"),
    Fault(_C, "robust term on z̃ instead of z̄",
          "a -= ks * zb[i] * Th**2 / (ks * zb[i] * ca.tanh(zb[i] / dl) * Th + dl)",
          "a -= ks * z[i] * Th**2 / (ks * z[i] * ca.tanh(z[i] / dl) * Th + dl)"),
    Fault(_C, "regressor: wrong index", "a = xcd[i] - dot(theta_hat, phi[i])",
          "a = xcd[i] - dot(theta_hat, phi[max(i - 1, 0)])"),
)


#: For each fault, an independent test of the suite that fails with it (the law's formulas
#: re-derived in NumPy and by finite differences; measured by running those tests on each
#: mutant).
TESTS = {
    ('rabc', 'θ̂ law: sign flipped'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'Θ̂ law (|z| steps): sign flipped'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'η̂ law: sign flipped'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'η̂ law: rate halved'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'tuning correction ρ_i: z index off by one'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'tuning correction ρ_i: left out'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'robust term α_is2 dropped'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'gain k_i halved'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'regressor w_i: wrong index in the mixing'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'smooth Θ̂ law on the wrong steps'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'dead-zone inverse: slopes swapped'):
        "test_synthesis.py::test_inverse_and_projections_match_the_design",
    ('rabc', 'θ̂ projection: box reversed'):
        "test_synthesis.py::test_inverse_and_projections_match_the_design",
    ('rabc', 'α̇_{i−1}: ∂α/∂t left out'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('rabc', 'α̇_{i−1}: the Θ̂ rates left out'):
        "test_synthesis.py::test_virtual_controls_match_finite_difference_recursion",
    ('cf_rabc', 'command filter: ω in place of ω²'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'command filter: damping halved'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'compensating signal: filter error left out'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'compensating signal: sign of ξ_{i+1}'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'compensating signal: gain halved'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'θ̂ law: sign flipped'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'θ̂ law: driven by z̃ instead of z̄'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'Θ̂ law: driven by z̃ instead of z̄'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'η̂ law: sign flipped'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'cross-term cancellation left out'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'gain k_i halved'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'robust term on z̃ instead of z̄'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
    ('cf_rabc', 'regressor: wrong index'):
        "test_cfrabc_derivation.py::test_filters_and_compensating_signals_match_the_design",
}

#: the faults of the smoke run
QUICK = (0, 7, 14)

_MODULES = {_R: ("rabc.design.rabc", "RABC"), _C: ("rabc.design.cfrabc", "CFRABC")}


def mutant_spec(fault: Fault, **fields):
    """The design's specification class from a copy of its module with ``fault`` applied,
    built with ``fields``."""
    modname, cls = _MODULES[fault.design]
    spec = importlib.util.find_spec(modname)
    source = Path(spec.origin).read_text(encoding="utf-8")
    if source.count(fault.old) != 1:
        raise ValueError(f"fault {fault.name!r}: its text occurs {source.count(fault.old)} "
                         f"times in {modname}, not once")
    mod = types.ModuleType(f"{modname}_mutant")
    mod.__package__ = modname.rpartition(".")[0]
    mod.__file__ = spec.origin
    sys.modules[mod.__name__] = mod  # dataclasses resolve annotations through sys.modules
    try:
        exec(compile(source.replace(fault.old, fault.new), spec.origin, "exec"), mod.__dict__)
    finally:
        sys.modules.pop(mod.__name__, None)
    return getattr(mod, cls)(**fields)


def _judge(loop, t_final: float, opts) -> dict:
    from rabc.analysis.certificate import certify

    t0 = time.perf_counter()
    try:
        res = loop.simulate(t_final, options=opts)
    except Exception as exc:  # a mutant may break the integrator
        return {"caught": True, "how": f"the run raised {type(exc).__name__}", "run_s": 0.0,
                "cert_s": 0.0, "max_abs_error": float("nan"), "message": str(exc)[:200]}
    t_run = time.perf_counter() - t0
    t0 = time.perf_counter()
    cert = certify(loop, res)
    t_cert = time.perf_counter() - t0
    how = []
    if cert.identity_failures:
        how.append("identity: " + "; ".join(f.split(" differs")[0]
                                             for f in cert.identity_failures))
    if cert.bound_failures:
        how.append("bound")
    if cert.violations:
        how.append("assumption")
    if not res.success:
        how.append("run stopped")
    return {"caught": not cert.ok, "how": ", ".join(how) or "—", "run_s": t_run,
            "cert_s": t_cert, "max_abs_error": float(res.max_abs_error(t_final / 2, t_final)),
            "message": cert.message[:300]}


def run(options: dict | None = None) -> dict:
    """Every fault (``options["quick"]``: three, 2 s runs) on the certification cases."""
    from rabc.simulation.options import SimOptions
    from rabc.study import certification as C

    from ..speed.certificate_cost import measure

    quick = bool((options or {}).get("quick"))
    t_final = 2.0 if quick else C.T_FINAL
    opts = SimOptions(compiled=False)  # one compiled library per mutant would cost more
    fields = {nm: C.controllers()[nm] for nm in C.CONTROLLERS}
    base = {}
    for nm in C.CONTROLLERS:
        loop = C.loop_for(nm)
        _judge(loop, 0.1, opts)  # build the certificate's functions once
        base[nm] = _judge(loop, t_final, opts)
    faults = [FAULTS[i] for i in QUICK] if quick else list(FAULTS)
    rows = []
    for f in faults:
        spec = mutant_spec(f, **{k: getattr(fields[f.design], k)
                                 for k in fields[f.design].__dataclass_fields__})
        r = _judge(C.loop_for(f.design, spec), t_final, opts)
        r.update(design=f.design, fault=f.name, test=f.test,
                 error_ratio=r["max_abs_error"] / base[f.design]["max_abs_error"])
        rows.append(r)
        print(f"{f.design:8s} {f.name:50s} caught={r['caught']} ({r['how']})", file=sys.stderr)
    caught = sum(r["caught"] for r in rows)
    # the cost of the unmutated certificates: interleaved pairs, the median ratio (one pair
    # per design above is too noisy to quote)
    repeats = 3 if quick else 5
    costs = {nm: measure(C.loop_for(nm), t_final, opts, repeats) for nm in C.CONTROLLERS}
    paper = {} if quick else _paper_cost(repeats)
    cost = {nm: v["ratio"]["median"] for nm, v in costs.items()}
    cost.update({f"example{ex}_rabc": v["ratio"]["median"] for ex, v in paper.items()})
    return {"t_final": t_final, "baseline": base, "faults": rows, "paper": paper,
            "cost": costs,
            "summary": {"mutation_faults": len(rows), "mutation_caught": caught,
                        "mutation_caught_share": caught / len(rows),
                        "certificate_cost_ratio": cost}}


def _paper_cost(repeats: int = 5) -> dict:
    """The certificate's cost against the run's on the paper's Examples 1 and 2 (RABC, 80 s,
    their scenario's settings, compiled as by default; interleaved pairs)."""
    from rabc.study import example1, example2

    from ..speed.certificate_cost import measure

    return {ex: measure(mod.loop("rabc"), mod.T_FINAL, mod.scenario().options, repeats)
            for ex, mod in ((1, example1), (2, example2))}


def _cost(v: dict) -> str:
    q = v["ratio"]
    return (f"{q['median']:.2f}× the run's (median of {q['n']} pairs, range {q['min']:.2f}–"
            f"{q['max']:.2f}; {v['certificate_s']['median']:.3f} s against "
            f"{v['run_s']['median']:.3f} s)")


def markdown(r: dict) -> str:
    s = r["summary"]
    lines = ["## Faults judged by the certificate alone (`benchmarks/designs/mutations.py`)", "",
             f"Each fault is one textual change of a copy of the design's module; the mutant "
             f"runs the certification cases (`rabc.study.certification`: third order, "
             f"asymmetric dead-zone, started off the reference) for {r['t_final']:g} s and "
             f"the certificate alone judges it. Caught: **{s['mutation_caught']} of "
             f"{s['mutation_faults']}** ({s['mutation_caught_share']:.0%}).", "",
             "Unmutated: " + "; ".join(
                 f"{nm}: certificate {'fails' if b['caught'] else 'holds'}, its cost "
                 f"{_cost(r['cost'][nm])}, interpreted"
                 for nm, b in r["baseline"].items())
             + "".join(f"; the paper's Example {ex} (RABC, 80 s, compiled): its cost "
                       f"{_cost(v)}, certificate "
                       f"{'holds' if v['certificate_ok'] else 'fails'}"
                       for ex, v in r.get("paper", {}).items()), "",
             "| design | fault | certificate | how | max \\|e\\| (second half) / unmutated "
             "| re-derivation test that catches it |", "|---|---|---|---|---|---|"]
    for x in r["faults"]:
        ratio = "run stopped" if x["error_ratio"] != x["error_ratio"] else f"{x['error_ratio']:.3g}"
        lines.append(f"| {x['design']} | {_cell(x['fault'])} | "
                     f"{'fails' if x['caught'] else 'holds'} | {_cell(x['how'])} | {ratio} | "
                     f"`{x['test']}` |")
    return "\n".join(lines) + "\n"


def _cell(text: str) -> str:
    """``text`` for a Markdown table cell (its bars escaped)."""
    return text.replace("|", "\\|")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", help="write the result here")
    a = ap.parse_args(argv)
    r = run({"quick": a.quick})
    if a.json:
        Path(a.json).write_text(json.dumps(r, indent=1, default=float), encoding="utf-8")
    print(markdown(r))
    return 0


if __name__ == "__main__":
    sys.exit(main())
