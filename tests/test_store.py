"""A campaign store that can be trusted: every row checked against its digest when it is read
(a changed digit is found, named, run again on resume and never summarised), damaged rows
named by store and row, a full disk named with what was kept, one campaign at a time per
store, and claims that agree under concurrency."""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import subprocess
import sys
import threading
from pathlib import Path

import pytest

import rabc
from rabc import campaign as C
from rabc.cli import main


def campaign_file(tmp_path: Path, runs: int = 3, t_final: float = 1.0) -> Path:
    f = tmp_path / "c.toml"
    f.write_text(f'base = "example2.toml"\nname = "small"\n[simulation]\nt_final = {t_final}\n'
                 f"[campaign]\nruns = {runs}\nseed = 3\ndt = 0.05\n"
                 '[campaign.parameters]\n'
                 '"plant.deadzone.br" = { dist = "uniform", low = 3.5, high = 6.5 }\n')
    return f


def run(f: Path, out: Path, *extra: str) -> int:
    return main(["campaign", str(f), "--out", str(out), "--workers", "1", "--no-progress",
                 "--no-compile", *extra])


def sql(out: Path, query: str, args=()):
    con = sqlite3.connect(out / C.STORE_NAME)
    try:
        with con:
            return con.execute(query, args).fetchall()
    finally:
        con.close()


@pytest.fixture()
def finished(tmp_path, capsys):
    f, out = campaign_file(tmp_path), tmp_path / "out"
    assert run(f, out) == 0
    capsys.readouterr()
    return f, out


def assert_refused(capsys, *parts):
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err and "internal error" not in cap.err, cap.err
    for p in parts:
        assert p in cap.err, cap.err
    return cap


def test_a_changed_digit_is_found_named_and_run_again(finished, capsys):
    f, out = finished
    (metrics,) = sql(out, "SELECT metrics FROM runs WHERE idx = 1")[0]
    i = next(k for k, ch in enumerate(metrics) if ch in "123456789")
    changed = metrics[:i] + str(int(metrics[i]) % 9 + 1) + metrics[i + 1:]
    sql(out, "UPDATE runs SET metrics = ? WHERE idx = 1", (changed,))
    before = (out / "summary.md").read_text()
    # the report refuses the store, naming it and the row; the summary is not rewritten
    assert main(["campaign-report", str(out)]) == 2
    assert_refused(capsys, str(out / C.STORE_NAME), "the row of run 1 is damaged",
                   "does not match its digest")
    assert (out / "summary.md").read_text() == before
    # a resumed campaign runs it again, says so, and the store is sound again
    assert run(f, out) == 0
    err = capsys.readouterr().err
    assert "the row of run 1 is damaged" in err and "it is run again" in err
    attempts = dict(sql(out, "SELECT idx, attempts FROM runs"))
    assert attempts == {0: 1, 1: 2, 2: 1}
    assert sql(out, "SELECT metrics FROM runs WHERE idx = 1")[0][0] == metrics
    assert main(["campaign-report", str(out)]) == 0


def test_a_metrics_column_that_is_not_utf8_names_store_row_and_column(finished, capsys):
    _, out = finished
    sql(out, "UPDATE runs SET metrics = CAST(X'7B22FF22' AS TEXT) WHERE idx = 2")
    assert main(["campaign-report", str(out)]) == 2
    assert_refused(capsys, str(out / C.STORE_NAME), "the row of run 2 is damaged",
                   "its metrics column is not UTF-8 text")


def test_a_row_of_malformed_json_names_store_and_row(finished, capsys):
    _, out = finished
    # a row without a digest (as written before digests existed) is read unchecked; its JSON
    # is still checked
    sql(out, "UPDATE runs SET metrics = '{\"rms_error\": 0.1', digest = NULL WHERE idx = 0")
    assert main(["campaign-report", str(out)]) == 2
    assert_refused(capsys, str(out / C.STORE_NAME), "the row of run 0 is damaged",
                   "its drawn or metrics column is not JSON")


def test_a_full_disk_names_the_store_and_what_was_kept(tmp_path, capsys, monkeypatch):
    f, out = campaign_file(tmp_path, runs=40), tmp_path / "out"
    claim = C.Store.claim

    def claim_then_fill(self, *args):
        claim(self, *args)
        # the file may not grow past its size now, plus two pages: a full disk, soon
        pages = self.db.execute("PRAGMA page_count").fetchone()[0]
        self.db.execute(f"PRAGMA max_page_count = {pages + 2}")

    monkeypatch.setattr(C.Store, "claim", claim_then_fill)
    assert run(f, out) == 2
    cap = assert_refused(capsys, f"cannot write to {out / C.STORE_NAME}: database or disk is "
                                 "full; the ")
    kept = int(cap.err.split("; the ")[1].split()[0])
    assert 0 < kept < 40 and "runs recorded before are kept in it" in cap.err
    monkeypatch.setattr(C.Store, "claim", claim)
    assert len(sql(out, "SELECT idx FROM runs")) == kept  # nothing half-written
    assert run(f, out) == 0  # with space again, it resumes
    assert len(sql(out, "SELECT idx FROM runs")) == 40


def test_concurrent_claims_agree(tmp_path):
    errors = []
    definition = {"campaign": {"runs": 3}}
    start = threading.Barrier(200)  # every claim at once (a read-then-insert claim races)

    def claim():
        try:
            s = C.Store(tmp_path)
            try:
                start.wait()
                s.claim("f" * 64, definition)
            finally:
                s.close()
        except Exception as exc:
            errors.append(exc)

    threads = [threading.Thread(target=claim) for _ in range(200)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert errors == []
    meta = sql(tmp_path, "SELECT key, value FROM meta")
    assert sorted(k for k, _ in meta) == ["created", "definition", "fingerprint"]


def test_a_second_campaign_on_one_store_is_refused_while_the_first_runs(tmp_path, capsys):
    first = C.Store(tmp_path, lock=True)
    try:
        with pytest.raises(rabc.ParameterError, match=r"another campaign is running on .*"
                                                      rf"\(process {os.getpid()}\)"):
            C.Store(tmp_path, lock=True)
        C.Store(tmp_path, readonly=True).close()  # reading is never refused
    finally:
        first.close()
    C.Store(tmp_path, lock=True).close()  # released by close


def test_two_campaigns_at_once_on_one_folder_compute_every_run_once(tmp_path):
    n = 12
    f, out = campaign_file(tmp_path, runs=n, t_final=4.0), tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(Path(rabc.__file__).parents[1])}
    cmd = [sys.executable, "-m", "rabc", "campaign", str(f), "--out", str(out), "--workers",
           "1", "--no-progress", "--no-compile"]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True) for _ in range(2)]
    results = [(p.wait(timeout=300), p.stdout.read(), p.stderr.read()) for p in procs]
    for p in procs:
        p.stdout.close()
        p.stderr.close()
    codes = sorted(c for c, _, _ in results)
    for code, _, err in results:
        assert "Traceback" not in err, err
        if code == 2:
            assert "another campaign is running on" in err, err
    assert codes in ([0, 0], [0, 2]), results
    attempts = sql(out, "SELECT idx, attempts FROM runs")
    assert sorted(i for i, _ in attempts) == list(range(n))
    assert all(a == 1 for _, a in attempts), attempts  # no run computed twice


def metrics_row(rms: float) -> rabc.Metrics:
    return rabc.Metrics(True, "success", 1.0, 0.1, rms, 0.1, 0.01, 2.0, 3.0, 4.0, 100)


def test_a_store_written_before_digests_is_read_and_upgraded(tmp_path):
    db = tmp_path / C.STORE_NAME
    con = sqlite3.connect(db)
    con.executescript("""
        CREATE TABLE meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
        CREATE TABLE runs (idx INTEGER PRIMARY KEY, status TEXT NOT NULL, drawn TEXT NOT NULL,
            metrics TEXT, message TEXT, wall_s REAL, worker TEXT,
            attempts INTEGER NOT NULL DEFAULT 1, finished_at REAL);
    """)
    con.execute("INSERT INTO runs VALUES (0, 'ok', '{\"a\": 1.0}', ?, '', 0.1, 'w', 1, 0)",
                (json.dumps(metrics_row(0.5).to_json()),))
    con.commit()
    con.close()
    store = C.Store(tmp_path, readonly=True)
    assert store.rows()[0].metrics == metrics_row(0.5)
    store.close()
    store = C.Store(tmp_path)  # adds the kind and digest columns
    store.put(C.RunRecord(1, C.RunStatus.OK, {"a": 2.0}, metrics_row(0.25)))
    rows = store.rows()
    store.close()
    assert [r.metrics.rms_error for r in rows] == [0.5, 0.25]
    (digest,) = sql(tmp_path, "SELECT digest FROM runs WHERE idx = 1")[0]
    vals = [1, "ok", "", json.dumps({"a": 2.0}), json.dumps(metrics_row(0.25).to_json()), ""]
    assert digest == hashlib.sha256(json.dumps(vals).encode()).hexdigest()


def test_a_row_that_is_no_run_record_is_left_out_when_asked(tmp_path):
    """A tune store of an older version kept partial metrics ({"certificate_ok": true}) for
    its nominal runs: such a row is named and run again, not read as a record."""
    store = C.Store(tmp_path)
    store.put(C.RunRecord(0, C.RunStatus.OK, {"a": 1.0}, metrics_row(0.5)))
    store.close()
    sql(tmp_path, "INSERT INTO runs (idx, status, drawn, metrics) VALUES (1, 'ok', '{}', "
                  "'{\"certificate_ok\": true}')")
    store = C.Store(tmp_path)
    try:
        with pytest.raises(ValueError, match=r"the row of run 1 is damaged .*not a run record"):
            store.rows()
        assert [r.idx for r in store.rows(skip_damaged=True)] == [0]
        assert list(store.damaged) == [1] and "KeyError" in store.damaged[1]
    finally:
        store.close()
