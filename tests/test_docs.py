"""The documentation's code blocks are all visible to the docs test (root ``conftest.py``).

Sybil runs fenced ``python`` and ``sh`` blocks; a block it cannot see (an indented block, a
fence without a language, a language nobody runs) would escape the check silently.
"""

import re
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
#: fenced languages: run (python, sh), written to a file (toml file=/patch=), or shown as they are
#: (output, C declarations, TOML excerpts that the text explains)
LANGUAGES = {"python", "sh", "toml", "text", "c"}
FENCE = re.compile(r"^```(.*)$")


def blocks(path: Path):
    """(line number, info string) of each fenced block, and the indented code lines outside."""
    fenced, indented, inside, prev_blank = [], [], False, True
    for no, line in enumerate(path.read_text().splitlines(), 1):
        m = FENCE.match(line)
        if m:
            if not inside:
                fenced.append((no, m.group(1).strip()))
            inside = not inside
        elif not inside and prev_blank and line.startswith("    ") and line.strip():
            indented.append(no)
        prev_blank = not line.strip()
    assert not inside, f"{path.name}: unclosed fence"
    return fenced, indented


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.name)
def test_every_code_block_is_fenced_with_a_known_language(path):
    fenced, indented = blocks(path)
    assert not indented, f"{path.name}: indented code block at lines {indented}"
    for no, info in fenced:
        assert info.split(" ")[0] in LANGUAGES, f"{path.name}:{no}: fence {info!r}"


def test_sybil_collects_every_block_it_should_run():
    """One collected example per python/sh block, toml file=/patch= block and skip directive."""
    expected = {}
    for path in DOCS:
        fenced, _ = blocks(path)
        runs = [i for _, i in fenced if i.split(" ")[0] in ("python", "sh")
                or re.match(r"toml (file|patch)=", i)]
        expected[path.name] = len(runs) + path.read_text().count("<!-- skip:")
    proc = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q",
                           "-p", "no:cacheprovider", *map(str, DOCS)],
                          cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    got = {}
    for line in proc.stdout.splitlines():
        m = re.match(r"(?:docs/)?([\w.-]+\.md)::line:\d+,column:\d+$", line)
        if m:
            got[m.group(1)] = got.get(m.group(1), 0) + 1
    assert got == {k: v for k, v in expected.items() if v}, proc.stdout


def test_the_campaign_file_shown_is_the_shipped_one():
    from importlib.resources import files

    doc = (ROOT / "docs" / "campaigns.md").read_text()
    shown = re.search(r"```toml\n(base = .*?)```", doc, re.S).group(1)
    shipped = files("rabc.scenarios").joinpath("campaign-example2.toml").read_text()
    assert tomllib.loads(shown) == tomllib.loads(shipped)


def test_the_sampled_data_settings_shown_are_accepted():
    from rabc.scenarios import loads

    doc = (ROOT / "docs" / "sampled-data.md").read_text()
    shown = re.search(r"```toml\n(\[simulation\].*?)```", doc, re.S).group(1)
    sc = loads('base = "example2.toml"\n' + shown, "shown.toml")
    assert sc.sampled.Ts == 1e-3 and sc.sampled.saturation == 20.0 and sc.sampled.seed == 1
