"""The comparative study of §IV: the paper's qualitative claims, and what `rabc reproduce` writes.

The study is run once for the module (every loop simulated once, the paper's parameters); the
tests read its Results. Where a claim of the paper does not hold, the test asserts what is
observed instead and says so.
"""

from __future__ import annotations

import csv
import dataclasses

import pytest

from rabc import Outcome, plots
from rabc.cli import main
from rabc.study.report import paper_claims, render_report, resolved_choices
from rabc.study.reproduce import RHO1_FACTORS, reproduce


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    return reproduce(tmp_path_factory.mktemp("study"))


@pytest.fixture(scope="module")
def ex1(study):
    return {c: o.result for c, o in study.runs[1].items()}


@pytest.fixture(scope="module")
def ex2(study):
    return {c: o.result for c, o in study.runs[2].items()}


def test_every_run_succeeds_and_is_certified_where_it_applies(study):
    assert [(ex, c) for ex, res in study.runs.items() for c in res] == [
        (1, "rabc"), (1, "rac"), (1, "abc"), (1, "avsc"),
        (2, "rabc"), (2, "rac"), (2, "rabc1")]
    for res in study.runs.values():
        for c, run in res.items():
            r = run.result
            assert r.success, r.message
            assert r.time[-1] == pytest.approx(80.0)
            assert run.certificate.applies == (c == "rabc")
            assert run.certificate.ok is (True if c == "rabc" else None)


# -- the paper's qualitative steady-state claims ----------------------------------------------
def test_ex1_rabc_has_the_smallest_error_over_the_last_10_s(ex1):
    e = {c: r.max_abs_error(70, 80) for c, r in ex1.items()}
    assert min(e, key=e.get) == "rabc", e
    assert e["rabc"] < e["abc"], e


def test_ex1_rac_has_the_largest_error_over_the_whole_run(ex1):
    e = {c: r.max_abs_error() for c, r in ex1.items()}
    assert max(e, key=e.get) == "rac", e


@pytest.mark.parametrize("window", [(None, None), (50.0, 80.0)], ids=["whole", "50-80"])
def test_ex2_errors_are_ordered_rabc_rabc1_rac(ex2, window):
    e = {c: r.max_abs_error(*window) for c, r in ex2.items()}
    assert e["rabc"] < e["rabc1"] < e["rac"], e


def test_ex2_rac_peak_error_is_near_the_papers(ex2):
    """Fig. 6 of the paper shows a peak of about 0.7."""
    assert 0.3 <= ex2["rac"].max_abs_error() <= 1.5


def test_ex1_avsc_steady_state_error_is_set_by_rho1(study, ex1):
    """The paper: AVSC's steady-state error 'is dominated by the selecting of ρ1'."""
    rho0 = ex1["avsc"].params["rho1"][0]
    runs = {rho0: ex1["avsc"], **study.avsc_sweep}
    assert sorted(runs) == sorted([rho0] + [rho0 * f for f in RHO1_FACTORS])
    for rho, r in runs.items():
        assert 0.5 <= r.max_abs_error(70, 80) / rho <= 2.0


# -- what does not reproduce, documented ------------------------------------------------------
def test_ex1_transient_rabc_is_not_the_best_observed(study, ex1):
    """Not reproduced: the paper says RABC is best 'in both transient and steady state'.

    With the paper's parameters AVSC has the smaller transient (max |e| over [0, 10] s): its
    D̂(0) = 0.5 acts at once, while RABC's robust term is negligible while δ(t) ≈ 5000, and
    ABC's transient equals RABC's. The report says "not reproduced" for this claim.
    """
    tr = {c: r.max_abs_error(0, 10) for c, r in ex1.items()}
    assert tr["avsc"] < tr["rabc"]
    assert tr["abc"] == pytest.approx(tr["rabc"], rel=1e-4)
    verdicts = {c.key: c.verdict for c in study.claims()}
    assert verdicts["rabc_best"] == "not reproduced"
    assert (study.out / "report.md").read_text().count("not reproduced") >= 1


def test_ex2_rac_steady_state_is_larger_than_the_papers_figure(ex2):
    """Not reproduced: Fig. 6's inset shows RAC within about ±2·10⁻³ over 50–80 s.

    This run's RAC stays above that (≈ 1.4·10⁻²); the ordering RABC < RABC1 < RAC holds.
    """
    assert ex2["rac"].max_abs_error(50, 80) > 2e-3


# -- outputs -----------------------------------------------------------------------------------
def test_reproduce_writes_nine_figures_metrics_and_report(study):
    out = study.out
    for k in range(1, 10):
        png = out / f"fig{k}.png"
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    with open(out / "metrics.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 7
    for col in ("max_abs_error_0_10", "tv_v", "max_abs_v", "nsteps"):
        assert all(row[col] != "" for row in rows)
    assert {(r["example"], r["controller"]) for r in rows} == {
        ("example1", c) for c in ("rabc", "rac", "abc", "avsc")} | {
        ("example2", c) for c in ("rabc", "rac", "rabc1")}
    text = (out / "report.md").read_text()
    assert "## Claims of the paper" in text and "## Metrics" in text
    for k in range(1, 10):
        assert f"(fig{k}.png)" in text
    for claim in study.claims():
        assert claim.statement in text
        assert f"**{claim.verdict}**" in text
    assert "[resolved]" in text and "(63)–(65)" in text


def test_claims_cover_the_paper_and_verdicts_follow_the_numbers(study, ex2):
    claims = {c.key: c for c in study.claims()}
    assert set(claims) == {"rabc_best", "abc_worse", "avsc_rho1", "rac_transient",
                           "rabc_vs_rabc1"}
    assert claims["rabc_vs_rabc1"].holds == (
        ex2["rabc"].max_abs_error(0, 10) < 0.99 * ex2["rabc1"].max_abs_error(0, 10)
        and ex2["rabc"].max_abs_error(70, 80) < 0.99 * ex2["rabc1"].max_abs_error(70, 80))
    # make RABC's error 100 times larger: the verdict must turn
    r = ex2["rabc"]
    worse = dataclasses.replace(r, signals={**r.signals, "z1": 100 * r.signals["z1"]})
    runs = {1: study.runs[1], 2: {**study.runs[2], "rabc": Outcome(worse)}}
    flipped = {c.key: c for c in paper_claims(runs, study.avsc_sweep)}
    assert flipped["rabc_vs_rabc1"].verdict == "not reproduced"
    assert claims["rabc_vs_rabc1"].verdict == "reproduced"


def test_report_lists_only_the_choices_its_runs_depend_on(study):
    only2 = {2: study.runs[2]}
    topics = [c.topic for c in resolved_choices(only2)]
    assert not any("AVSC" in t for t in topics)
    assert any("Example 2 RABC" in t for t in topics)
    assert any("AVSC" in c.topic for c in resolved_choices(study.runs))
    text = render_report(only2)
    assert "AVSC" not in text.split("## Choices this run depends on")[1].split("###")[1]


def test_plot_functions_take_results_and_reject_nothing_to_draw(ex1):
    fig = plots.fig_error_panels(list(ex1.values()))
    assert len([a for a in fig.axes if a.get_visible()]) == 4
    fig = plots.fig_error_zoom(ex1["rac"], zoom=(50, 80))
    assert len(fig.axes) == 2 and fig.axes[1].get_xlim() == (50, 80)
    with pytest.raises(ValueError, match="at least one Result"):
        plots.fig_error_panels([])


def test_every_check_is_in_the_summary_table_and_on_the_terminal(study, tmp_path, capsys):
    checks = study.checks()
    assert {c.key for c in checks} >= {"fig3", "fig6", "fig7", "rabc_best"}
    text = (study.out / "report.md").read_text()
    summary = text.split("## Summary")[1].split("\n## ")[0]
    for c in checks:
        assert f"| {c.statement.replace('|', chr(92) + '|')} | {c.verdict} |" in summary, c.key
    assert main(["reproduce", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    for c in checks:
        assert f"{c.verdict:15s} {c.where}: {c.statement}" in out, c.key


def test_a_claim_whose_evidence_was_not_computed_is_not_checked(study):
    only2 = {2: study.runs[2]}
    claims = {c.key: c for c in paper_claims(only2)}
    # about both examples: checked from Example 2 alone it must not read as reproduced
    assert claims["rac_transient"].verdict == "not checked"
    assert claims["rac_transient"].missing == ("Example 1 (RABC, RAC, ABC, AVSC) was not run",)
    assert claims["rac_transient"].checks  # the part that could be checked is still shown
    for key in ("rabc_best", "abc_worse", "avsc_rho1"):
        assert claims[key].verdict == "not checked" and not claims[key].holds
    assert claims["rabc_vs_rabc1"].verdict in ("reproduced", "not reproduced")
    text = render_report(only2)
    assert "Not checked: Example 1 (RABC, RAC, ABC, AVSC) was not run." in text
    assert text.count("| not checked |") == 5  # four claims and Fig. 3


def test_cli_reproduce_one_example(tmp_path, capsys):
    assert main(["reproduce", "--example", "2", "--out", str(tmp_path)]) == 0
    out = capsys.readouterr().out
    assert "reproduced" in out and "report.md" in out
    assert "not checked     §IV Example 1 (Fig. 2) and Example 2 (Fig. 6)" in out
    assert sorted(p.name for p in tmp_path.glob("fig*.png")) == [f"fig{k}.png"
                                                                 for k in (6, 7, 8, 9)]
    assert (tmp_path / "report.md").exists()
    blocker = tmp_path / "file"
    blocker.write_text("x")
    assert main(["reproduce", "--example", "2", "--out", str(blocker)]) == 2
    assert "not a folder" in capsys.readouterr().err



def test_estimates_are_logged_under_their_names(ex1, ex2):
    """Figs. 4 and 8 draw θ̂, η̂ and Θ̂ of RABC from these signals."""
    for nm in ("theta_hat[0]", "eta_hat[0]", "Theta_hat[0]"):
        assert nm in ex1["rabc"].signals
    for nm in ("eta_hat[1]", "Theta_hat[1]"):
        assert nm in ex2["rabc"].signals
    assert ex1["rabc"]["eta_hat[0]"][-1] == pytest.approx(1.0, abs=0.1)  # b_r = 1


# -- the figures read as the paper's --------------------------------------------------------
@pytest.fixture(scope="module")
def figures(study):
    from rabc.study.reproduce import FIGURES

    out = {}
    for ex, res in study.runs.items():
        out.update(FIGURES[ex](res))
    for fig in out.values():
        fig.canvas.draw()  # lay out, so that offset texts and labels are final
    return out


def test_fig3_separates_errors_that_differ_by_orders_of_magnitude(figures, ex1):
    _lin, log = figures["fig3.png"].axes
    assert log.get_yscale() == "log" and log.get_ylabel() == "$|e|$ (log scale)"
    steady = {c: ex1[c].max_abs_error(70, 80) for c in ("rabc", "abc", "avsc")}
    assert max(steady.values()) / min(steady.values()) > 5  # they differ that much ...
    lo, hi = log.get_ylim()
    assert lo < min(steady.values()) / 10 and hi > ex1["rac"].max_abs_error(70, 80)  # ... shown


def test_no_offset_text_and_units_or_symbols_on_every_axis(figures):
    for name, fig in figures.items():
        for ax in fig.axes:
            if not ax.get_visible():
                continue
            assert ax.yaxis.get_offset_text().get_text() == "", (name, ax.get_ylabel())
            assert ax.get_ylabel(), name
        assert fig.axes[-1].get_xlabel() == "time (s)", name


def test_zoomed_windows_hide_no_data(figures):
    for name in ("fig6.png", "fig7.png"):
        fig = figures[name]
        assert all(not ax.child_axes for ax in fig.axes), name  # no inset over the data
        assert fig.axes[1].get_xlim() == (50.0, 80.0)


def test_estimates_carry_1_based_paper_names(figures):
    labels = [ax.get_ylabel() for ax in figures["fig8.png"].axes]
    assert labels == [r"$\hat\eta_1$ = $\widehat{m_r b_r}$", r"$\hat\eta_2$ = $\widehat{m_l b_l}$",
                      r"$\hat\theta_1$ = $\hat\sigma$", r"$\hat\Theta_1$", r"$\hat\Theta_2$"]
    assert [ax.get_ylabel() for ax in figures["fig4.png"].axes] == [
        r"$\hat\eta_1$ = $\hat b_r$", r"$\hat\theta_1$ = $\hat a$", r"$\hat\Theta_1$"]


def test_cli_reproduce_certify_adds_the_certification_cases(tmp_path, capsys):
    # --certify runs the certification cases after the study and writes certification.csv;
    # the study's metrics.csv is the same as without it
    plain = tmp_path / "plain"
    assert main(["reproduce", "--example", "2", "--out", str(plain)]) == 0
    out = tmp_path / "certify"
    assert main(["reproduce", "--example", "2", "--certify", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert text.count("certification ") == 2 and "wrote " + str(out / "certification.csv") in text
    assert (out / "metrics.csv").read_bytes() == (plain / "metrics.csv").read_bytes()
    assert not (plain / "certification.csv").exists()
    with open(out / "certification.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["controller"] for r in rows] == ["rabc", "cf_rabc"]
    assert all(r["certificate_ok"] == "True" for r in rows)
