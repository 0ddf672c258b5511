"""The study's report: figures, metrics, the paper's claims checked against a run, choices.

Every number in the report comes from the Results of the run, and every verdict is computed
from those numbers by the checks below; nothing is written in advance.

How the paper's words are read as checks (stated again in each report):

- "A is smaller (better) than B" holds when A is at least :data:`REL_MARGIN` (1 %) below B,
  so that a difference at the level of the integrator's tolerance is not counted.
- "much larger" / "rather large" holds when the value is at least :data:`MUCH_LARGER` (10)
  times the other's.
- "the steady-state error is dominated by ρ1" holds when AVSC's max |e| over the last 10 s
  stays within ``[0.5 ρ1, 2 ρ1]`` at the paper's ρ1 and at every re-run value of ρ1.
- A transient is max |e| over [0, 10] s; a steady state (final error) is max |e| over
  [70, 80] s, the window of the paper's Fig. 3.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from .._io import atomic_write_text
from ..analysis.outcome import Outcome
from ..design.law import design_label
from ..simulation.result import Result
from .common import WINDOWS

__all__ = [
    "MUCH_LARGER",
    "REL_MARGIN",
    "Claim",
    "ClaimCheck",
    "figure_facts",
    "paper_claims",
    "render_report",
    "resolved_choices",
    "write_report",
]

#: A value counts as smaller than another only when it is at least this fraction below it.
REL_MARGIN = 0.01
#: "Much larger" means at least this factor.
MUCH_LARGER = 10.0

Runs = Mapping[int, Mapping[str, Outcome]]


@dataclass(frozen=True)
class ClaimCheck:
    """One comparison: what is compared, the numbers, and whether it holds."""

    text: str
    numbers: Mapping[str, float]
    holds: bool
    detail: str = ""


@dataclass(frozen=True)
class Claim:
    """A statement of the paper and the checks that bear on it.

    Examples
    --------
    >>> c = Claim("x", "§IV", "A beats B", (ClaimCheck("A < B", {"A": 1.0, "B": 2.0}, True),))
    >>> c.verdict
    'reproduced'
    """

    key: str
    where: str
    statement: str
    checks: tuple[ClaimCheck, ...]
    notes: tuple[str, ...] = ()
    missing: tuple[str, ...] = ()
    """Evidence the claim needs that was not computed (runs that were not made)."""

    @property
    def holds(self) -> bool:
        return not self.missing and bool(self.checks) and all(c.holds for c in self.checks)

    @property
    def verdict(self) -> str:
        if self.missing:
            return "not checked"
        return "reproduced" if self.holds else "not reproduced"


def _less(a: float, b: float) -> bool:
    return a < (1.0 - REL_MARGIN) * b


def _name(c: str) -> str:
    return design_label(c)


def _smallest(res: Mapping[str, Result], best: str, others: Sequence[str],
              metric: Callable[[Result], float], what: str) -> ClaimCheck:
    vals = {_name(c): metric(res[c]) for c in [best, *others]}
    b = vals[_name(best)]
    fails = [c for c in others if not _less(b, vals[_name(c)])]
    detail = ("; ".join(f"not smaller than {_name(c)}: {_name(best)}/{_name(c)} = "
                        f"{b / vals[_name(c)]:.4g}" for c in fails))
    return ClaimCheck(f"{what}: {_name(best)} smaller than " + ", ".join(map(_name, others)),
                      vals, not fails, detail)


def _much_larger(res: Mapping[str, Result], big: str, others: Sequence[str],
                 metric: Callable[[Result], float], what: str) -> ClaimCheck:
    vals = {_name(c): metric(res[c]) for c in [big, *others]}
    g = vals[_name(big)]
    fails = [c for c in others if not g >= MUCH_LARGER * vals[_name(c)]]
    detail = "; ".join(f"{_name(big)}/{_name(c)} = {g / vals[_name(c)]:.4g}" for c in fails)
    return ClaimCheck(f"{what}: {_name(big)} at least {MUCH_LARGER:g}× each of "
                      + ", ".join(map(_name, others)), vals, not fails, detail)


def _within(r: Result, bound: float, t0=None, t1=None, what: str = "") -> ClaimCheck:
    val = r.max_abs_error(t0, t1)
    return ClaimCheck(f"{what}: {_name(r.controller)} max |e| ≤ {bound:g}",
                      {_name(r.controller): val}, bool(val <= bound))


def _results(runs: Runs, ex: int) -> dict[str, Result]:
    return {c: o.result for c, o in runs.get(ex, {}).items()}


def _has(runs: Runs, ex: int, names: Iterable[str]) -> bool:
    return ex in runs and all(n in runs[ex] for n in names)


def _missing(runs: Runs, ex: int, names: Sequence[str]) -> tuple[str, ...]:
    """The evidence ``(example, controllers)`` that ``runs`` lacks, in words."""
    if _has(runs, ex, names):
        return ()
    return (f"Example {ex} ({', '.join(map(_name, names))}) was not run",)


def _transient(r: Result) -> float:
    return r.max_abs_error(0.0, 10.0)


def _steady(r: Result) -> float:
    return r.max_abs_error(70.0, 80.0)


def paper_claims(runs: Runs, avsc_sweep: Mapping[float, Result] | None = None) -> list[Claim]:
    """The claims of the paper's §IV, each checked against the runs.

    ``runs`` maps example → controller name → Outcome; ``avsc_sweep`` maps further values of
    ρ1 to AVSC runs of Example 1. Every claim is listed; one whose runs were not made is
    "not checked" (:attr:`Claim.missing` says which), never reproduced from part of its
    evidence.
    """
    ex1, ex2 = _results(runs, 1), _results(runs, 2)
    four = ("rabc", "rac", "abc", "avsc")
    claims: list[Claim] = []

    where, text = ("§IV Example 1, Figs. 2 and 3", "The proposed RABC controller achieves the "
                   "best tracking performance in both transient and steady state.")
    miss = _missing(runs, 1, four)
    others = ["rac", "abc", "avsc"]
    claims.append(Claim("rabc_best", where, text, () if miss else (
        _smallest(ex1, "rabc", others, _transient, "transient, max |e| over [0, 10] s"),
        _smallest(ex1, "rabc", others, _steady, "steady state, max |e| over [70, 80] s")),
        missing=miss))

    where, text = ("§IV Example 1, Figs. 2 and 3", "Without the robust feedback term to "
                   "attenuate the effect of the disturbance, the ABC controller has larger "
                   "tracking error than that of RABC.")
    miss = _missing(runs, 1, ("rabc", "abc"))
    if miss:
        claims.append(Claim("abc_worse", where, text, (), missing=miss))
    else:
        ratio = _transient(ex1["abc"]) / _transient(ex1["rabc"])
        claims.append(Claim(
            "abc_worse", where, text,
            (_smallest(ex1, "rabc", ["abc"], lambda r: r.iae(),
                       "whole run, integral of |e| (IAE)"),
             _smallest(ex1, "rabc", ["abc"], _steady, "steady state, max |e| over [70, 80] s")),
            notes=(f"In the transient the two are alike: max |e| over [0, 10] s of ABC is "
                   f"{ratio:.6f} × RABC's (while δ(t) is large the robust term is small).",)))

    where, text = ("§IV Example 1, Fig. 3", "The AVSC controller can only guarantee uniformly "
                   "bounded tracking performance and the steady state tracking error is "
                   "dominated by the selecting of ρ1.")
    miss = _missing(runs, 1, ("avsc",))
    checks = []
    if not miss:
        rho0 = float(ex1["avsc"].params["rho1"][0])
        sweep = {rho0: ex1["avsc"], **dict(avsc_sweep or {})}
        for rho in sorted(sweep):
            r = sweep[rho]
            e = _steady(r)
            checks.append(ClaimCheck(
                f"ρ1 = {rho:.3g}{' (paper)' if rho == rho0 else ''}: "
                "0.5 ≤ max |e| over [70, 80] s / ρ1 ≤ 2",
                {"max |e| [70, 80]": e, "ratio to ρ1": e / rho},
                bool(r.success and 0.5 <= e / rho <= 2.0)))
    claims.append(Claim("avsc_rho1", where, text, tuple(checks), missing=miss,
                        notes=() if miss else ("AVSC is re-run from the same built loop with "
                                               "only ρ1 changed.",)))

    # one claim about both examples: each part is checked where its runs exist, and the
    # claim is not checked unless both were run
    miss = _missing(runs, 1, four) + _missing(runs, 2, ("rac", "rabc", "rabc1"))
    rac_checks = []
    if _has(runs, 1, four):
        rac_checks.append(_much_larger(ex1, "rac", ["rabc", "abc", "avsc"], _transient,
                                       "Example 1 transient, max |e| over [0, 10] s"))
    if _has(runs, 2, ("rac", "rabc", "rabc1")):
        rac_checks.append(_much_larger(ex2, "rac", ["rabc", "rabc1"],
                                       lambda r: r.max_abs_error(),
                                       "Example 2, max |e| over the whole run"))
        peak = ex2["rac"].max_abs_error()
        rac_checks.append(ClaimCheck(
            "Example 2: RAC peak error within [0.3, 1.5] (Fig. 6: ≈ 0.7)", {"RAC": peak},
            bool(0.3 <= peak <= 1.5)))
    claims.append(Claim(
        "rac_transient", "§IV Example 1 (Fig. 2) and Example 2 (Fig. 6)",
        "The transient tracking error of RAC is rather large because of lacking model "
        "compensation (Example 1); the tracking error of RAC is much larger than that of "
        "the other two controllers (Example 2).", tuple(rac_checks), missing=miss))

    where, text = ("§IV Example 2, Fig. 7", "The proposed RABC controller outperforms the "
                   "RABC1 controller in terms of transient and final tracking errors.")
    miss = _missing(runs, 2, ("rabc", "rabc1"))
    claims.append(Claim("rabc_vs_rabc1", where, text, () if miss else (
        _smallest(ex2, "rabc", ["rabc1"], _transient, "transient, max |e| over [0, 10] s"),
        _smallest(ex2, "rabc", ["rabc1"], _steady, "final, max |e| over [70, 80] s")),
        missing=miss))
    return claims


def figure_facts(runs: Runs) -> list[Claim]:
    """What the paper's figures show in numbers (axis ranges), checked against the runs
    ("not checked" where the runs were not made)."""
    ex1, ex2 = _results(runs, 1), _results(runs, 2)
    four = ("rabc", "rac", "abc", "avsc")
    facts: list[Claim] = []
    miss = _missing(runs, 1, four)
    facts.append(Claim(
        "fig3", "Fig. 3", "Over the last 10 s all four errors are within ±1·10⁻³.",
        () if miss else tuple(_within(ex1[c], 1e-3, 70.0, 80.0, "[70, 80] s") for c in four),
        missing=miss))
    miss = _missing(runs, 2, ("rac",))
    checks = ()
    if not miss:
        e_min = float(ex2["rac"].error.min())
        checks = (ClaimCheck("whole run: RAC min e ≥ −0.1", {"RAC": e_min},
                             bool(e_min >= -0.1)),
                  _within(ex2["rac"], 2e-3, 50.0, 80.0, "[50, 80] s"))
    facts.append(Claim(
        "fig6", "Fig. 6", "RAC's error runs between about −0.1 and 0.7 (the axis range) and "
        "stays within about ±2·10⁻³ over 50–80 s (inset).", checks, missing=miss))
    miss = _missing(runs, 2, ("rabc", "rabc1"))
    facts.append(Claim(
        "fig7", "Fig. 7", "RABC and RABC1 stay within ±1.5·10⁻³; over 50–80 s (inset) the "
        "errors are on a 10⁻⁵ scale (read as max |e| < 10⁻⁴).",
        () if miss else tuple(
            [_within(ex2[c], 1.5e-3, None, None, "whole run") for c in ("rabc", "rabc1")]
            + [_within(ex2[c], 1e-4, 50.0, 80.0, "[50, 80] s") for c in ("rabc", "rabc1")]),
        missing=miss))
    return facts


@dataclass(frozen=True)
class Choice:
    """A choice the implementation makes where the paper is silent or unreadable."""

    topic: str
    text: str
    runs: frozenset = field(default_factory=frozenset)  # (example, controller); empty = all


_ALL = frozenset()
_RABC_FAMILY = frozenset({(1, "rabc"), (1, "abc"), (2, "rabc"), (2, "rabc1")})
_RAC = frozenset({(1, "rac"), (2, "rac")})

#: The choices marked [resolved] in rabc's account of the design (docs/theory.md).
RESOLVED = (
    Choice("§3 Known entries of the dead-zone",
           "Only the unknown entries are estimated, θ_d = A η + a. Example 1: known slopes "
           "m_r = m_l = 1 and a symmetric breakpoint η = b_r, so the inverse is "
           "v = u_d/m + b̂ tanh(u_d/ε) and the regressor −m(Φ_r − Φ_l); Example 2: known "
           "slopes, η = [m_r b_r, m_l b_l].",
           frozenset({(1, "rabc"), (1, "abc"), (1, "avsc"), (2, "rabc")})),
    Choice("§4 Smooth projection",
           "θ̂ = π(ϑ) and Θ̂ = π(κ) with π(s) = max + ε g((s − max)/ε) outside the box (mirror "
           "image below), g(r) = tanh(r + r³/3 + … + r^{2K+1}/(2K+1)).", _RABC_FAMILY),
    Choice("§7 Initial plant state", "x(0) = 0 in both examples (the paper gives none).",
           _ALL),
    Choice("§7 Projection widths", "Projection margins ε_i = 0.1 for every projected "
           "estimate (the paper gives none).", _RABC_FAMILY),
    Choice("§7 Example 1 AVSC",
           "(63)–(65) read as ū = −(l1+1)(|z|−ρ1) sg(z) − â φ(x) − D̂ sg(z) + ẏ_d, u_d = ū/b, "
           "v = DI(u_d); â̇ = Γ_a φ (|z|−ρ1) f1 sg(z), θ̂̇_d = Γ_b (Φ_l − Φ_r)(|z|−ρ1) f1 sg(z), "
           "D̂̇ = Γ_d (|z|−ρ1) f1; sg(z) = z³/((ρ1² − z²)² + |z|³) inside the band (C¹ at "
           "|z| = ρ1); the source's D̂ law also shows sg(z), read without it (sg(z)² = 1 where "
           "f1 = 1). Initial estimates â(0) = 0.5, θ̂_d(0) = 0, D̂(0) = 0.5.",
           frozenset({(1, "avsc")})),
    Choice("§7 RAC (60)–(62), (67)–(68)",
           "v = −α s − β̂² s f² / (β̂ f s tanh(s/σ) + σ), β̂̇ = |s| f: the fraction bars and "
           "the place of α are unreadable in the source; this is the form that fits the cited "
           "stability argument, and factors of ½ the original may have are left out.", _RAC),
    Choice("§7 Example 2 RABC",
           "c1 = 1 and ks1 = 1 (not given); γ = diag{15, 7} read as the rates of Θ̂1 and Θ̂2; "
           "both Θ boxes are [0, 60].", frozenset({(2, "rabc"), (2, "rabc1")})),
)

#: [resolved] choices that exist but that no run of the paper's study uses.
RESOLVED_UNUSED = (
    "§3 Slope estimates kept in a box by projection: both examples have known slopes.",
    "§6 Tuning functions for n ≥ 3 (ρ_i): both examples have n ≤ 2, where the design is "
    "the paper's.",
    "§6 Smooth Θ̂ laws for n ≥ 3: both examples have n ≤ 2.",
)

#: Choices of this implementation beyond those of docs/theory.md.
IMPLEMENTATION = (
    Choice("AVSC inverse width", "The paper gives no ε for AVSC; RABC's ε = 0.01 of the same "
           "example is used (the same smooth inverse as RABC's).", frozenset({(1, "avsc")})),
    Choice("AVSC estimates", "â, θ̂_d and D̂ are not projected (the paper's AVSC has no "
           "projection).", frozenset({(1, "avsc")})),
    Choice("RAC bounding function",
           "f = ‖φ_n(x, t)‖² + h_z z1² (+ z2² for n = 2) + h: φ(x)² in Example 1 (62), "
           "x2² in Example 2 (68), where φ_2 = −x2.", _RAC),
    Choice("RAC adaptation rate", "β̂̇ = |s| f has no rate in the paper; none is added.",
           _RAC),
    Choice("Error measure", "max |e| is taken on the 0.01 s output grid.", _ALL),
)


def resolved_choices(runs: Runs, choices: Sequence[Choice] = RESOLVED) -> list[Choice]:
    """The choices that at least one of ``runs`` depends on."""
    present = {(ex, c) for ex, res in runs.items() for c in res}
    return [ch for ch in choices if not ch.runs or ch.runs & present]


def _fmt(x: float) -> str:
    return f"{x:.3e}" if isinstance(x, float) else str(x)


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return str(text).replace("|", "\\|")


_METRIC_COLUMNS = (
    ("max |e|", "max_abs_error"),
    ("max |e| 0–10 s", "max_abs_error_0_10"),
    ("max |e| 50–80 s", "max_abs_error_50_80"),
    ("max |e| 70–80 s", "max_abs_error_70_80"),
    ("IAE", "iae"),
    ("max |v|", "max_abs_v"),
    ("TV(v)", "tv_v"),
    ("steps", "nsteps"),
)

_CAPTIONS = {
    "fig1.png": "Fig. 1 — the desired trajectory y_d.",
    "fig2.png": "Fig. 2 — Example 1: tracking errors of RABC, RAC, ABC and AVSC.",
    "fig3.png": "Fig. 3 — Example 1: the four tracking errors over the last 10 s.",
    "fig4.png": "Fig. 4 — Example 1: RABC's estimates.",
    "fig5.png": "Fig. 5 — Example 1: RABC's command v.",
    "fig6.png": "Fig. 6 — Example 2: RAC's tracking error (inset 50–80 s).",
    "fig7.png": "Fig. 7 — Example 2: RABC against RABC1 (inset 50–80 s).",
    "fig8.png": "Fig. 8 — Example 2: RABC's estimates.",
    "fig9.png": "Fig. 9 — Example 2: RABC's command v.",
    "certificate_example1.png": "Example 1, RABC: the Lyapunov function V(t) against the "
                                "bounds (57) and (58) of Theorem 1.",
    "certificate_example2.png": "Example 2, RABC: the Lyapunov function V(t) against the "
                                "bounds (57) and (58) of Theorem 1.",
}


def _certificate_md(all_runs: Sequence[tuple[str, Outcome]]) -> list[str]:
    rows = [(ex, o.result, o.certificate) for ex, o in all_runs if o.certificate is not None]
    if not rows:
        return []
    lines = ["## Lyapunov certificate (Theorem 1)", "",
             "For each run the true values are known, so V_n of (54) and its derivative (from "
             "the chain rule on the closed loop) are evaluated along the run and checked "
             "against the pointwise bound (57) and the cumulative bound (58); see "
             "`docs/certificate.md`.", "",
             "| example | controller | certificate | worst margin (57) | at t (s) | "
             "growth used (58) | assumption violations |",
             "|---|---|---|---|---|---|---|"]
    for ex, r, c in rows:
        if not c.applies:
            lines.append(f"| {ex} | {_name(r.controller)} | n/a | | | | |")
            continue
        lines.append(f"| {ex} | {_name(r.controller)} | "
                     f"{'holds' if c.ok else 'FAILS'} | {_fmt(c.worst_margin)} | "
                     f"{c.worst_time:g} | {_fmt(c.peak_growth_58)} | "
                     f"{_cell('; '.join(c.violations)) or 'none'} |")
    lines.append("")
    return lines


def _claim_md(c: Claim) -> list[str]:
    lines = [f"### {c.where}: **{c.verdict}**", "", f"> {c.statement}", ""]
    if c.missing:
        lines += [f"Not checked: {'; '.join(c.missing)}."
                  + (" The part that could be checked:" if c.checks else ""), ""]
    if not c.checks:
        return lines
    lines += ["| check | numbers | holds |", "|---|---|---|"]
    for ch in c.checks:
        nums = ", ".join(f"{k} = {_fmt(v)}" for k, v in ch.numbers.items())
        held = "yes" if ch.holds else "no" + (f" ({ch.detail})" if ch.detail else "")
        lines.append(f"| {_cell(ch.text)} | {_cell(nums)} | {_cell(held)} |")
    lines.append("")
    lines += [f"{n}" for n in c.notes]
    if c.notes:
        lines.append("")
    return lines


def render_report(runs: Runs, figures: Mapping[int, Sequence[str]] | None = None,
                  avsc_sweep: Mapping[float, Result] | None = None,
                  wall_s: float | None = None) -> str:
    """The report as Markdown text (see :func:`write_report`)."""
    labelled = [(f"example{ex}", o) for ex, res in runs.items() for o in res.values()]
    all_runs = [o.result for _, o in labelled]
    lines = ["# Reproduction of the comparative study (§IV)", "",
             "Deng, Yao and Ma, *Robust adaptive asymptotic tracking control of a class of "
             "nonlinear systems with unknown input dead-zone*, J. Franklin Inst., 2015.", ""]
    if all_runs:
        o = all_runs[0].options
        lines.append(f"{len(all_runs)} runs of {all_runs[0].time[-1]:g} s, CVODES (BDF) with "
                     f"rtol = {o.rtol:g}, atol = {o.atol:g}, output grid {o.dt:g} s, the "
                     "paper's parameters.")
    failed = [(ex, o.result) for ex, o in labelled if not o.success]
    if failed:
        lines.append("")
        lines += [f"- **{ex} {_name(r.controller)} failed:** {r.message}" for ex, r in failed]
    if wall_s is not None:
        lines.append(f"Simulation and figures took {wall_s:.1f} s.")
    lines.append("")

    claims = paper_claims(runs, avsc_sweep)
    facts = figure_facts(runs)
    lines += ["## Summary", "",
              "Every check of this report: the claims of §IV, then what the paper's figures "
              "show (their axis ranges).", "", "| where | claim | verdict |", "|---|---|---|"]
    lines += [f"| {_cell(c.where)} | {_cell(c.statement)} | {c.verdict} |"
              for c in claims + facts]
    lines.append("")

    figs = [f for ex in sorted(figures or {}) for f in (figures or {})[ex]]
    if figs:
        lines += ["## Figures", ""]
        for f in figs:
            cap = _CAPTIONS.get(f, f)
            lines += [f"![{cap}]({f})", "", cap, ""]

    lines += ["## Metrics", "", "Also in `metrics.csv`. TV(v) is the total variation of the "
              "command on the output grid (a chattering index); steps are CVODES steps.", "",
              "| example | controller | " + " | ".join(_cell(h) for h, _ in _METRIC_COLUMNS)
              + " |",
              "|---|---|" + "---|" * len(_METRIC_COLUMNS)]
    for ex, o in labelled:
        m = o.metrics(WINDOWS)
        lines.append(f"| {ex} | {_name(o.result.controller)} | "
                     + " | ".join(_fmt(m.column(k)) for _, k in _METRIC_COLUMNS) + " |")
    lines.append("")

    lines += _certificate_md(labelled)

    lines += ["## Claims of the paper", "",
              "Each claim of §IV, the numbers of this run that bear on it and the verdict "
              "computed from them. A claim is reproduced when every one of its checks holds. "
              f"\"Smaller\" means at least {REL_MARGIN:.0%} smaller; \"much larger\" / "
              f"\"rather large\" means at least {MUCH_LARGER:g} times; a transient is max |e| "
              "over [0, 10] s and a steady state max |e| over [70, 80] s.", ""]
    for c in claims:
        lines += _claim_md(c)

    lines += ["## What the paper's figures show", "",
              "The axis ranges of the paper's figures, read as bounds, against this run.", ""]
    for c in facts:
        lines += _claim_md(c)

    lines += ["## Choices this run depends on", "",
              "### Marked [resolved] in rabc's account of the design (docs/theory.md)", ""]
    lines += [f"- **{ch.topic}.** {ch.text}" for ch in resolved_choices(runs)]
    lines += ["", "Marked [resolved] there but not used by this run:", ""]
    lines += [f"- {t}" for t in RESOLVED_UNUSED]
    lines += ["", "### Made by this implementation where the paper is silent", ""]
    lines += [f"- **{ch.topic}.** {ch.text}" for ch in resolved_choices(runs, IMPLEMENTATION)]
    lines.append("")
    return "\n".join(lines)


def write_report(path, runs: Runs, figures: Mapping[int, Sequence[str]] | None = None,
                 avsc_sweep: Mapping[float, Result] | None = None,
                 wall_s: float | None = None) -> None:
    """Write :func:`render_report` to ``path`` atomically."""
    atomic_write_text(Path(path), render_report(runs, figures, avsc_sweep, wall_s))
