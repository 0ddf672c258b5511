"""Test session settings, and the documentation as tests.

- The suite runs on every core (pytest-xdist, ``-n auto --dist loadfile`` in pyproject.toml:
  the tests of one file, and the blocks of one document, stay in one worker and in order).
  ``-n 0`` runs it in one process.
- Compiled libraries go to a folder of this session (removed at exit), shared by its workers,
  so that tests neither depend on nor fill the user's cache. Compilation itself stays on: it
  is the default path.
- Matplotlib draws without a GUI.
- Every fenced ``python`` and ``sh`` block of ``README.md`` and ``docs/*.md`` runs (Sybil), in
  a working folder of its own file (so that no file depends on what another wrote, nor on the
  order the files run in), in the order of the file: Python blocks of one file share their
  names; ``sh`` blocks run in bash with this environment's ``bin`` first on ``PATH``. A
  ``toml file=NAME`` block is written to ``NAME`` there, and a ``toml patch=NAME`` block
  replaces the lines of ``NAME`` whose keys it sets, as a reader following the text would.
  ``<!-- skip: next "why" -->`` before a block skips it (the install commands, which CI runs
  itself).
"""

import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from sybil import Region, Sybil
from sybil.parsers.markdown import CodeBlockParser, PythonCodeBlockParser, SkipParser
from sybil.parsers.markdown.lexers import RawFencedCodeBlockLexer

ROOT = Path(__file__).resolve().parent
collect_ignore = ["src/rabc/__main__.py", "docs/sampled_figures.py", "docs/cf_figures.py",
                  "docs/estimation_figures.py"]

if "PYTEST_XDIST_WORKER" in os.environ:  # a worker of ``-n``: the session's folder, shared
    os.environ["RABC_CACHE_DIR"] = os.environ["RABC_TEST_CACHE_DIR"]
else:
    _CACHE = tempfile.TemporaryDirectory(prefix="rabc-test-cache-")
    os.environ["RABC_CACHE_DIR"] = os.environ["RABC_TEST_CACHE_DIR"] = _CACHE.name
os.environ.setdefault("MPLBACKEND", "Agg")


#: The working folders of the documentation's snippets, one per file (removed at exit).
_DOCS = tempfile.TemporaryDirectory(prefix="rabc-test-docs-")


def _folder(example) -> Path:
    return example.namespace["__dir__"]


def _enter(namespace: dict) -> None:
    namespace["__cwd__"] = os.getcwd()
    namespace["__dir__"] = Path(tempfile.mkdtemp(dir=_DOCS.name))
    os.chdir(namespace["__dir__"])


def _leave(namespace: dict) -> None:
    os.chdir(namespace["__cwd__"])


def _run_shell(example) -> str | None:
    env = dict(os.environ, PATH=os.path.dirname(sys.executable) + os.pathsep
               + os.environ.get("PATH", ""))
    proc = subprocess.run(["bash", "-euo", "pipefail", "-c", example.parsed],
                          cwd=_folder(example), env=env, capture_output=True,
                          text=True, timeout=1200)
    if proc.returncode != 0:
        return (f"exit status {proc.returncode}\n--- stdout\n{proc.stdout}\n"
                f"--- stderr\n{proc.stderr}")
    return None


class FileBlockParser:
    """``toml file=NAME`` and ``toml patch=NAME`` fenced blocks (see the module docstring)."""

    lexer = RawFencedCodeBlockLexer(
        info_pattern=re.compile(r"toml (?P<action>file|patch)=(?P<name>[\w.-]+)$\n", re.M))

    def __call__(self, document):
        for region in self.lexer(document):
            lx = region.lexemes
            yield Region(region.start, region.end, (lx["action"], lx["name"], str(lx["source"])),
                         self.evaluate)

    @staticmethod
    def evaluate(example) -> str | None:
        action, name, text = example.parsed
        path = _folder(example) / name
        if action == "file":
            path.write_text(text)
            return None
        lines = path.read_text().splitlines(keepends=True)
        for new in text.splitlines(keepends=True):
            key = new.split("=", 1)[0].strip()
            hits = [i for i, ln in enumerate(lines) if ln.split("=", 1)[0].strip() == key]
            if len(hits) != 1:
                return f"{name}: key {key!r} found {len(hits)} times, expected once"
            lines[hits[0]] = new
        path.write_text("".join(lines))
        return None


_collect_doc = Sybil(
    parsers=[PythonCodeBlockParser(), CodeBlockParser("sh", _run_shell), FileBlockParser(),
             SkipParser()],
    patterns=["*.md"],
    setup=_enter,
    teardown=_leave,
).pytest()


def pytest_collect_file(file_path: Path, parent):
    if file_path.parent in (ROOT, ROOT / "docs"):  # not the templates' README.md
        return _collect_doc(file_path, parent)
    return None
