"""The package's shape: layers, no import cycles (function-level imports included), small
modules, no public name shadowing a submodule, and no Matplotlib backend chosen on import."""

import ast
import json
import pkgutil
import subprocess
import sys
from pathlib import Path

import pytest

import rabc

SRC = Path(rabc.__file__).parent

#: Each layer may import only the layers before it (and itself).
LAYERS = [
    {"errors", "_validate", "_io"},
    {"plots"},
    {"model"},
    {"design"},
    {"estimation"},
    {"simulation"},
    {"analysis"},
    {"scenarios"},
    {"campaign"},
    {"tuning"},
    {"deploy"},
    {"study"},
    {"cli", "commands", "__init__", "__main__"},
]
MAX_LINES = 600


def _modules() -> dict[str, Path]:
    out = {}
    for path in SRC.rglob("*.py"):
        rel = path.relative_to(SRC.parent).with_suffix("")
        parts = list(rel.parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def _resolve(module: str, node: ast.ImportFrom | ast.Import, is_pkg: bool) -> list[str]:
    """The rabc modules an import statement loads (submodules where it names them)."""
    if isinstance(node, ast.Import):
        return [a.name for a in node.names if a.name.split(".")[0] == "rabc"]
    if node.level == 0:
        base = node.module or ""
        if base.split(".")[0] != "rabc":
            return []
    else:
        parts = module.split(".")
        if not is_pkg:
            parts = parts[:-1]
        parts = parts[:len(parts) - (node.level - 1)]
        base = ".".join(parts + ([node.module] if node.module else []))
    # names that are submodules load those; any other name is an attribute of ``base``
    subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in MODULES]
    attrs = [a for a in node.names if f"{base}.{a.name}" not in MODULES]
    return subs + ([base] if attrs else [])


def _graph() -> dict[str, set[str]]:
    g: dict[str, set[str]] = {}
    for mod, path in MODULES.items():
        tree = ast.parse(path.read_text())
        deps: set[str] = set()
        for node in ast.walk(tree):  # every import, at any depth
            if isinstance(node, (ast.Import, ast.ImportFrom)):
                deps.update(d for d in _resolve(mod, node, path.name == "__init__.py")
                            if d in MODULES and d != mod)
        g[mod] = deps
    return g


GRAPH = _graph()


def _layer(mod: str) -> int:
    parts = mod.split(".")
    top = parts[1] if len(parts) > 1 else "__init__"
    for k, names in enumerate(LAYERS):
        if top in names:
            return k
    raise AssertionError(f"module {mod} is in no layer; add its package to LAYERS")


def test_the_walk_sees_function_level_imports():
    # closedloop imports its neighbours at module level; the walk also finds nested imports
    src = "def f():\n    from .continuous import simulate\n"
    node = next(n for n in ast.walk(ast.parse(src)) if isinstance(n, ast.ImportFrom))
    assert _resolve("rabc.simulation.closedloop", node, False) == [
        "rabc.simulation.continuous"]
    assert "rabc.simulation.continuous" in GRAPH["rabc.simulation.closedloop"]


def test_no_import_cycles():
    index, low, on_stack, stack, cycles = {}, {}, set(), [], []
    counter = [0]

    def strongconnect(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in GRAPH[v]:
            if w not in index:
                strongconnect(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in GRAPH:
        if v not in index:
            strongconnect(v)
    assert not cycles, f"import cycles: {cycles}"


def test_layers_import_only_the_layers_before_them():
    bad = [(a, b) for a, deps in GRAPH.items() for b in deps if _layer(b) > _layer(a)]
    assert not bad, "imports from a later layer: " + "; ".join(f"{a} -> {b}" for a, b in bad)


@pytest.mark.parametrize("mod", sorted(MODULES))
def test_module_size(mod):
    lines = len(MODULES[mod].read_text().splitlines())
    assert lines <= MAX_LINES, f"{mod} has {lines} lines (limit {MAX_LINES}): split it"


def test_no_public_name_shadows_a_submodule():
    for mod, path in MODULES.items():
        if path.name != "__init__.py":
            continue
        pkg = sys.modules.get(mod) or __import__(mod, fromlist=["_"])
        subs = {m.name for m in pkgutil.iter_modules([str(path.parent)])}
        clash = sorted(nm for nm in set(getattr(pkg, "__all__", [])) & subs
                       if getattr(pkg, nm) is not sys.modules.get(f"{mod}.{nm}"))
        assert not clash, f"{mod} exports {clash}, which hide its submodules of those names"


def test_public_api_is_explicit_and_importable():
    assert sorted(rabc.__all__) == sorted(set(rabc.__all__))
    for name in rabc.__all__:
        assert getattr(rabc, name) is not None, name


def test_import_selects_no_matplotlib_backend():
    code = ("import json, sys, rabc, rabc.plots, rabc.study.reproduce\n"
            "import matplotlib\n"
            "print(json.dumps({'pyplot': 'matplotlib.pyplot' in sys.modules,\n"
            "                  'backend': matplotlib.rcParams._get_backend_or_none()}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, env={"PATH": "", "MPLBACKEND": ""})
    assert json.loads(out.stdout) == {"pyplot": False, "backend": None}


def test_import_and_the_command_line_do_not_import_matplotlib():
    # figures import it when they are drawn (it is most of the start-up time otherwise)
    code = ("import json, sys, rabc, rabc.cli\n"
            "rabc.cli.build_parser()\n"
            "import rabc.plots\n"
            "before = 'matplotlib' in sys.modules\n"
            "rabc.plots.fig_result\n"
            "print(json.dumps([before, 'matplotlib' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True)
    assert json.loads(out.stdout) == [False, True]


def test_every_required_dependency_is_used_by_the_package():
    """A required dependency is one ``src/`` imports; the others belong in an extra."""
    import re
    import tomllib

    deps = tomllib.loads((SRC.parents[1] / "pyproject.toml").read_text())["project"]
    names = {re.split(r"[<>=!~\[ ;]", d, maxsplit=1)[0].lower() for d in deps["dependencies"]}
    imported = set()
    for path in MODULES.values():
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                imported |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                imported.add(node.module.split(".")[0])
    assert names and names <= imported, sorted(names - imported)
