"""io/ has no import circle: each module imports alone in a fresh interpreter, and a walk of the import
statements finds no cycle among io modules, no io -> nodes/analysis/cli edge and no package import hidden
inside a function."""
from __future__ import annotations

import ast
import glob
import os
import subprocess
import sys

import pytest

from ..mcap.helpers import REPO, env

IO_DIR = os.path.join(REPO, "clutch_sim_ros", "io")
MODULES = sorted(os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(IO_DIR, "*.py"))
                 if not p.endswith("__init__.py"))


def _package_imports(path: str) -> list[tuple[str, bool]]:
    """(absolute clutch_sim_ros module, at module level?) for every import statement of the file."""
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    top = set(map(id, tree.body))
    out = []
    for node in ast.walk(tree):
        names: list[str] = []
        if isinstance(node, ast.ImportFrom):
            if node.level:  # relative to clutch_sim_ros.io
                base = ["clutch_sim_ros", "io"][: 2 - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            names = [mod] + [f"{mod}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        for name in names:
            if name.startswith("clutch_sim_ros"):
                out.append((name, id(node) in top))
    return out


def _io_graph() -> dict[str, set[str]]:
    graph = {}
    for mod in MODULES:
        deps = set()
        for name, _ in _package_imports(os.path.join(IO_DIR, f"{mod}.py")):
            parts = name.split(".")
            if parts[:2] == ["clutch_sim_ros", "io"] and len(parts) > 2 and parts[2] in MODULES:
                deps.add(parts[2])
        graph[mod] = deps - {mod}
    return graph


def test_io_module_list_is_what_the_walk_sees():
    assert {"benchlog", "csv_log", "parquet_log", "logdata", "mcap_log", "mcap_file", "mcap_recover"} <= set(MODULES)
    graph = _io_graph()
    assert "mcap_log" in graph["benchlog"] and "csv_log" in graph["benchlog"]  # the walk does see edges


def test_io_imports_have_no_cycle():
    graph = _io_graph()
    state: dict[str, int] = {}

    def visit(mod: str, stack: list[str]) -> None:
        state[mod] = 1
        for dep in sorted(graph[mod]):
            if state.get(dep) == 1:
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(dep):] + [mod, dep]))
            if dep not in state:
                visit(dep, stack + [mod])
        state[mod] = 2

    for mod in MODULES:
        if mod not in state:
            visit(mod, [])
    assert "benchlog" not in set().union(*graph.values()), "benchlog is the dispatch on top: no io module imports it"


def test_io_never_imports_nodes_analysis_cli_and_no_function_level_package_imports():
    for mod in MODULES:
        for name, at_top in _package_imports(os.path.join(IO_DIR, f"{mod}.py")):
            assert name.split(".")[1:2] in (["io"], ["errors"]), f"io/{mod}.py imports {name}"
            assert at_top, f"io/{mod}.py imports {name} inside a function (hides an import order problem)"


@pytest.mark.parametrize("mod", MODULES)
def test_io_module_imports_alone_in_a_fresh_interpreter(mod):
    r = subprocess.run([sys.executable, "-c", f"import clutch_sim_ros.io.{mod}"], cwd=REPO, env=env(),
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
