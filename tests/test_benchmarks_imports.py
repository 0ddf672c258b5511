"""The benchmarks stand on their own: no module under ``benchmarks/`` imports from ``tests/``
(nor loads a file from there by path), so that ``python -m benchmarks`` runs on a checkout
without the test suite's helpers on the path."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / "benchmarks"
#: what ``import X`` would find in tests/ (the package itself and its modules, by name)
TEST_MODULES = {"tests"} | {p.stem for p in (ROOT / "tests").glob("*.py")}


def _docstrings(tree: ast.AST) -> set[int]:
    """ids of the string nodes that are docstrings (they may name tests/ files freely)."""
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                out.add(id(body[0].value))
    return out


def uses_of_tests(source: str) -> list[str]:
    """Each import of a module of ``tests/`` in ``source``, and each string that is the
    ``tests`` folder as a path component (``ROOT / "tests"``, ``"tests/x.py"``)."""
    tree = ast.parse(source)
    docs = _docstrings(tree)
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [f"line {node.lineno}: import {a.name}" for a in node.names
                      if a.name.split(".")[0] in TEST_MODULES]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            if node.module.split(".")[0] in TEST_MODULES:
                found.append(f"line {node.lineno}: from {node.module} import …")
        elif (isinstance(node, ast.Constant) and isinstance(node.value, str)
              and id(node) not in docs):
            parts = node.value.replace("\\", "/").split("/")
            if "tests" in parts:
                found.append(f"line {node.lineno}: path {node.value!r}")
    return found


def modules() -> list[Path]:
    return sorted(BENCHMARKS.rglob("*.py"))


def test_the_scan_finds_imports_from_tests():
    """The scan itself: each way a benchmark once reached into tests/ is caught, and a
    docstring that names a test file is not."""
    bad = {
        "from edits import edit\n": 1,
        "import tests.test_catalogue\n": 1,
        "from tests.hold import x\n": 1,
        "import importlib.util\nspec = importlib.util.spec_from_file_location(\n"
        "    'catalogue', ROOT / 'tests' / 'test_catalogue.py')\n": 1,
        "open('tests/test_catalogue.py')\n": 1,
        '"""Checked by tests/test_catalogue.py."""\nfrom .catalogue import CASES\n': 0,
        "from rabc.tests_like import x\nimport numpy\n": 0,
    }
    for source, count in bad.items():
        assert len(uses_of_tests(source)) == count, source


def test_there_are_benchmarks_to_scan():
    names = {p.relative_to(BENCHMARKS).as_posix() for p in modules()}
    assert {"run.py", "robustness/refusals.py", "robustness/catalogue.py"} <= names


@pytest.mark.parametrize("path", modules(), ids=lambda p: p.relative_to(ROOT).as_posix())
def test_no_benchmark_imports_from_tests(path):
    assert uses_of_tests(path.read_text()) == []


def test_every_benchmark_with_a_run_is_a_section_of_the_smoke_run():
    """``python -m benchmarks --quick`` (CI) runs every section of ``SECTIONS``: each of those
    modules has ``run``, and no module with a ``run`` of its own is left out of it."""
    from benchmarks.run import SECTIONS

    runs = set()
    for path in modules():
        tree = ast.parse(path.read_text())
        if any(isinstance(n, ast.FunctionDef) and n.name == "run" for n in tree.body):
            runs.add(".".join(path.relative_to(BENCHMARKS).with_suffix("").parts))
    assert runs == set(SECTIONS.values())
