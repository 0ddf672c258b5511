"""The user's acceptance criteria: the [acceptance] table and its refusals, rabc simulate's exit
status, a campaign's pass counts and Wilson interval against a direct count, the store's new
column (and older stores), the HTML report read by a parser, and a tune that keeps only the
candidates whose training draws pass."""

from __future__ import annotations

import base64
import hashlib
import json
import math
import re
import sqlite3
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pytest
from edits import edit

from rabc import campaign as C
from rabc.analysis.acceptance import (
    AcceptanceResult,
    Criterion,
    CriterionResult,
    pass_shares,
    wilson_interval,
)
from rabc.cli import main
from rabc.scenarios import load, loads, packaged

#: The form of the issue, on Example 2 run to 80 s.
ISSUE_FORM = """
[acceptance]
max_abs_error = { max = 2e-4, window = [50, 80] }
saturation_share = { max = 0.05 }
reversals_per_min = { max = 30 }
"""


def short(t_final: float = 2.0, acceptance: str = "") -> str:
    text = edit(packaged("example2").read_text(), "t_final = 80.0", f"t_final = {t_final}")
    return text + acceptance


def test_the_issue_form_is_read_as_three_criteria():
    sc = loads(packaged("example2").read_text() + ISSUE_FORM, "e.toml")
    assert [(c.label, c.limit) for c in sc.acceptance.criteria] == [
        ("max_abs_error over [50, 80] s", "<= 0.0002"), ("saturation_share", "<= 0.05"),
        ("reversals_per_min", "<= 30")]
    assert not loads(packaged("example2").read_text(), "e.toml").acceptance  # none: false


@pytest.mark.parametrize(("table", "pattern"), [
    ("max_abs_eror = { max = 1.0 }",
     r"acceptance\.max_abs_eror: 'max_abs_eror' is not a metric; the metrics are "
     r"max_abs_error, rms_error, .*saturation_share, reversals_per_min, "
     r".*at_bound_share\[<name>\]"),
    ("max_abs_error = { max = 1.0, window = [1, 3] }",
     r"acceptance\.max_abs_error\.window: window = \[1, 3\] lies outside the run \[0, 2\] s"),
    ("max_abs_error = { max = 1.0, window = [1.5, 1] }",
     r"acceptance\.max_abs_error\.window: window = \[1\.5, 1\] lies outside the run"),
    ("iae = { max = inf }", r"acceptance\.iae\.max: must be finite, got inf"),
    ("iae = { min = nan }", r"acceptance\.iae\.min: must be finite, got nan"),
    ("iae = { max = 1.0, min = 2.0 }", r"acceptance\.iae\.max: max = 1 is below min = 2"),
    ("iae = { }", r"acceptance\.iae: a criterion needs max = \(an upper limit\) or min = "),
    ("iae = { max = 1.0, below = 2 }", r"acceptance\.iae\.below: unknown key 'below'"),
    ('iae = "small"', r"acceptance\.iae: must be a table \{ max = \.\.\."),
    ('"at_bound_share[theta_hat[7]]" = { max = 0.5 }',
     r'acceptance."at_bound_share\[theta_hat\[7\]\]": '
     r"'at_bound_share\[theta_hat\[7\]\]' is not a metric of this controller's runs; they have "
     r".*at_bound_share\[theta_hat\[0\]\]"),
])
def test_bad_criteria_are_refused_naming_the_field_and_nothing_is_written(tmp_path, capsys,
                                                                          table, pattern):
    f = tmp_path / "s.toml"
    f.write_text(short(2.0, "\n[acceptance]\n" + table + "\n"))
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert re.search(r"s\.toml:\d+:\d+: " + pattern, err), err
    assert "Traceback" not in err and not out.exists()


def test_criterion_objects_refuse_what_the_table_refuses():
    with pytest.raises(ValueError, match="max = 1 is below min = 2"):
        Criterion("iae", max=1.0, min=2.0)
    with pytest.raises(ValueError, match="max must be a finite number"):
        Criterion("iae", max=float("inf"))
    with pytest.raises(ValueError, match="'iea' is not a metric; the metrics are max_abs_error"):
        Criterion("iea", max=1.0)


def test_a_failed_criterion_exits_1_with_its_name_value_and_limit(tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(short(2.0, "\n[acceptance]\nmax_abs_error = [{ max = 1e-9, window = [1, 2] },"
                            " { max = 1.0 }]\nmax_abs_v = { min = 0.0 }\n"))
    out = tmp_path / "o"
    assert main(["simulate", str(f), "--out", str(out)]) == 1
    cap = capsys.readouterr()
    assert "acceptance NOT MET (2 of 3 criteria hold; FAILS max_abs_error over [1, 2] s" \
        in cap.out
    m = re.search(r"rabc simulate: \[acceptance\] max_abs_error over \[1, 2\] s = ([0-9.e+-]+) "
                  r"\(limit: <= 1e-09\): not as required", cap.err)
    assert m, cap.err
    # the value, against |e| over [1, 2] from signals.csv (every output was written)
    sig = np.genfromtxt(out / "signals.csv", delimiter=",", names=True)
    win = (sig["time"] >= 1 - 1e-12) & (sig["time"] <= 2 + 1e-12)
    assert float(m[1]) == pytest.approx(np.max(np.abs(sig["z1"][win])), rel=1e-3)
    # the same file with limits it meets exits 0 and says so
    f.write_text(short(2.0, "\n[acceptance]\nmax_abs_error = { max = 1.0, window = [1, 2] }\n"))
    assert main(["simulate", str(f), "--out", str(out)]) == 0
    assert "acceptance met (1 of 1 criteria hold)" in capsys.readouterr().out


def test_a_run_that_stops_early_passes_no_criterion_count():
    sc = loads(short(2.0, "\n[acceptance]\niae = { max = 1e9 }\n"), "s.toml")
    res = sc.simulate(certificate=False, max_steps=20).result
    assert not res.success
    acc = sc.acceptance.evaluate(res)
    assert acc.results[0].passed and not acc.passed
    total, each = pass_shares(sc.acceptance, [acc])
    assert (total.passed, each[0].passed) == (0, 0)


def _wilson_by_roots(k: int, n: int, z: float) -> tuple[float, float]:
    """The interval's ends as the roots of (p̂ − p)² = z² p (1 − p) / n."""
    p = k / n
    lo, hi = sorted(np.roots([1 + z * z / n, -(2 * p + z * z / n), p * p]).real)
    return lo, hi


@pytest.mark.parametrize(("k", "n"), [(0, 10), (10, 10), (3, 7), (81, 263), (187, 200),
                                      (1, 1000)])
def test_the_wilson_interval_solves_its_defining_quadratic(k, n):
    z = 1.959963984540054  # the 97.5 % quantile of the standard normal
    lo, hi = wilson_interval(k, n)
    rlo, rhi = _wilson_by_roots(k, n, z)
    assert lo == pytest.approx(max(0.0, rlo), abs=1e-12)
    assert hi == pytest.approx(min(1.0, rhi), abs=1e-12)
    assert lo <= k / n <= hi


def test_the_wilson_interval_at_known_values():
    z2 = 1.959963984540054 ** 2
    assert wilson_interval(0, 10) == (0.0, pytest.approx(z2 / (10 + z2), abs=1e-15))  # 0.2775
    assert wilson_interval(10, 10)[0] == pytest.approx(10 / (10 + z2), abs=1e-15)
    assert wilson_interval(0, 0) == (0.0, 1.0)
    with pytest.raises(ValueError, match="0 <= passed <= n"):
        wilson_interval(5, 4)


CAMPAIGN = """base = "campaign-example2"
name = "accept-campaign"
[simulation]
t_final = 5.0
[campaign]
runs = 10
rank_by = "max_abs_error_3_5"
[metrics]
windows = [[3.0, 5.0]]
[acceptance]
max_abs_error = { max = 9e-4, window = [3, 5] }
max_abs_v = { max = 6.0 }
"""


class _Page(HTMLParser):
    def __init__(self):
        super().__init__()
        self.h2, self.images, self.text, self._tag = [], [], [], None

    def handle_starttag(self, tag, attrs):
        self._tag = tag
        if tag == "img":
            self.images.append(dict(attrs)["src"])

    def handle_endtag(self, tag):
        self._tag = None

    def handle_data(self, data):
        if self._tag == "h2":
            self.h2.append(data)
        self.text.append(data)


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("acc")
    f = tmp / "c.toml"
    f.write_text(CAMPAIGN)
    out = tmp / "out"
    assert main(["campaign", str(f), "--out", str(out), "--workers", "1", "--no-progress"]) == 0
    return f, out


def test_a_campaign_counts_passes_as_a_direct_count_does(campaign, capsys):
    _, out = campaign
    store = C.Store(out, readonly=True)
    rows = store.rows()
    store.close()
    assert len(rows) == 10 and all(r.ok for r in rows)
    # the direct count: the stored metrics (the [metrics] window's column and max |v|),
    # computed by the metrics row, not by the criteria
    win = [r.metrics.column("max_abs_error_3_5") <= 9e-4 for r in rows]
    vmax = [r.metrics.max_abs_v <= 6.0 for r in rows]
    both = sum(a and b for a, b in zip(win, vmax, strict=True))
    assert 0 < both < min(sum(win), sum(vmax)) < 10  # each criterion fails some draws
    for r in rows:
        assert r.acceptance.results[0].value == pytest.approx(
            r.metrics.column("max_abs_error_3_5"), rel=1e-12)
    lo, hi = wilson_interval(both, 10)
    md = (out / "summary.md").read_text()
    assert (f"**{both} of 10 runs pass ({100 * both / 10:.3g} %; 95 % interval "
            f"{100 * lo:.3g} – {100 * hi:.3g} %)**") in md
    assert f"| max_abs_error over [3, 5] s | <= 0.0009 | {sum(win)} of 10 |" in md
    assert f"| max_abs_v | <= 6 | {sum(vmax)} of 10 |" in md
    # the worst runs first: the largest excess over a limit
    worst = re.findall(r"^\| (\d+) \| (yes|no) \|", md.split("furthest from passing")[1], re.M)
    excess = {r.idx: max((r.acceptance.results[0].value - 9e-4) / 9e-4,
                         (r.metrics.max_abs_v - 6.0) / 6.0) for r in rows}
    assert [int(i) for i, _ in worst] == sorted(excess, key=lambda i: -excess[i])
    assert [ok for _, ok in worst].count("yes") == both


def test_the_html_report_is_one_page_with_its_figures_inside(campaign, capsys):
    _, out = campaign
    assert main(["campaign-report", str(out)]) == 0
    assert "report.html" in capsys.readouterr().out
    page = _Page()
    page.feed((out / "report.html").read_text())
    assert page.h2 == ["Acceptance", "The worst runs", "The drawn parameters"]
    text = " ".join(page.text)
    md = (out / "summary.md").read_text()
    share = re.search(r"\*\*(\d+ of 10 runs pass \([^)]*\))\*\*", md)[1]
    assert share in text
    assert len(page.images) == 3  # histograms with limits, the worst runs, the draws
    for src in page.images:
        assert src.startswith("data:image/png;base64,")
        png = base64.b64decode(src.split(",", 1)[1])
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10_000
    assert not re.search(r'(src|href)="(?!data:)', (out / "report.html").read_text())


def _old_store(folder: Path) -> None:
    """A store of the version before [acceptance]: no acceptance column; one row, digested."""
    con = sqlite3.connect(folder / C.STORE_NAME)
    con.executescript("""
        CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
        CREATE TABLE runs (idx INTEGER PRIMARY KEY, status TEXT NOT NULL, kind TEXT,
            drawn TEXT NOT NULL, metrics TEXT, message TEXT, wall_s REAL, worker TEXT,
            attempts INTEGER NOT NULL DEFAULT 1, finished_at REAL, digest TEXT);""")
    vals = [0, "error", "error", json.dumps({"a": 1.0}), None, "refused"]
    digest = hashlib.sha256(json.dumps(vals).encode()).hexdigest()
    con.execute("INSERT INTO runs (idx, status, kind, drawn, metrics, message, digest) "
                "VALUES (?, ?, ?, ?, ?, ?, ?)", (*vals, digest))
    con.commit()
    con.close()


def test_an_older_store_gets_the_acceptance_column_and_keeps_its_rows(tmp_path):
    _old_store(tmp_path)
    ro = C.Store(tmp_path, readonly=True)  # read only: the missing column reads as empty
    assert [r.acceptance for r in ro.rows()] == [None]
    ro.close()
    st = C.Store(tmp_path)
    [old] = st.rows()
    assert old.message == "refused" and old.acceptance is None  # its digest still holds
    crit = Criterion("iae", max=1.0)
    acc = AcceptanceResult((CriterionResult(crit, 0.5, True),))
    st.put(C.RunRecord(1, C.RunStatus.ERROR, {"a": 2.0}, None, "x", "error", acceptance=acc))
    assert st.rows()[1].acceptance == acc
    st.close()
    cols = [r[1] for r in sqlite3.connect(tmp_path / C.STORE_NAME).execute(
        "PRAGMA table_info(runs)")]
    assert cols[-1] == "acceptance"
    # a changed acceptance value is found by the digest
    con = sqlite3.connect(tmp_path / C.STORE_NAME)
    con.execute("UPDATE runs SET acceptance = replace(acceptance, '0.5', '0.6') WHERE idx = 1")
    con.commit()
    con.close()
    st = C.Store(tmp_path)
    assert set(st.statuses()) == {0} and "digest" in st.damaged[1]
    st.close()


def test_the_summary_line_of_a_campaign_names_the_pass_share(campaign):
    f, out = campaign
    summary = C.run_campaign(load(f), out, backend=C.Backend(workers=1), progress=False)
    assert summary.ran == 0
    total = summary.accepted
    assert total is not None and total.n == 10
    assert f"acceptance: {total.line()}" in summary.line()
    assert math.isclose(total.share, total.passed / 10)
