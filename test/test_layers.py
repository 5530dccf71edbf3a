"""The layer contract: which part of the package may import which (every import statement, also inside
functions, is checked statically). Lower layers never import higher ones:

    cli  >  nodes, fleet  >  byom  >  analysis  >  truth  >  io  >  plants  >  core

`errors` may be imported everywhere; `topics` and `procs` (ROS topic names, process helpers) by nodes and cli.
The core never imports rclpy (test/core/test_core_imports.py checks that at run time).
"""
from __future__ import annotations

import ast
import os

import pytest

PKG = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "clutch_sim_ros")
UTIL = {"errors"}
ALLOWED: dict[str, set[str]] = {
    "core": set(),
    "plants": {"core"},
    "io": {"core", "plants"},
    "truth": {"core", "plants", "io"},
    "analysis": {"core", "plants", "io", "truth"},
    "byom": {"core", "plants", "io", "truth", "analysis"},
    "fleet": {"core", "plants", "io", "truth", "analysis", "byom"},
    "nodes": {"core", "plants", "io", "topics", "procs"},
    "cli": {"core", "plants", "io", "truth", "analysis", "byom", "fleet", "nodes", "topics", "procs", "(root)"},
}


def _imports(path: str, module: list[str]) -> list[tuple[int, str]]:
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    is_pkg = path.endswith("__init__.py")
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = module[: len(module) - node.level + (1 if is_pkg else 0)]
                target = base + (node.module.split(".") if node.module else [])
            else:
                target = (node.module or "").split(".")
            names = [target] if node.module or not node.level else [target + [a.name] for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name.split(".") for a in node.names]
        else:
            continue
        for t in names:
            if t and t[0] == "clutch_sim_ros":
                out.append((node.lineno, t[1] if len(t) > 1 else "(root)"))
    return out


def _modules():
    for dirpath, _, files in os.walk(PKG):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(dirpath, f)
                rel = os.path.relpath(path, os.path.dirname(PKG))[:-3].split(os.sep)
                if rel[-1] == "__init__":
                    rel = rel[:-1]
                yield path, rel


def test_every_layer_is_known():
    layers = {rel[1] for _, rel in _modules() if len(rel) > 1 and os.path.isdir(os.path.join(PKG, rel[1]))}
    assert layers <= set(ALLOWED), f"add the new layer(s) {sorted(layers - set(ALLOWED))} to the contract"


@pytest.mark.parametrize("layer", sorted(ALLOWED))
def test_layer_imports_only_what_it_may(layer):
    bad = []
    for path, rel in _modules():
        if len(rel) < 2 or rel[1] != layer:
            continue
        for line, target in _imports(path, rel):
            if target != layer and target not in ALLOWED[layer] | UTIL:
                bad.append(f"{os.path.relpath(path, PKG)}:{line} imports clutch_sim_ros.{target}")
    assert not bad, "layer contract broken:\n" + "\n".join(bad)


def _calls(path: str) -> set[str]:
    tree = ast.parse(open(path, encoding="utf-8").read(), path)
    return {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}


def test_one_engine_one_fitting_path_one_search_loop():
    """Every diagnosis front end (the plants', the bring-your-own one) fits through analysis.calibrate (the
    only module that imports an optimiser) and searches through analysis.selection.forward_selection."""
    optimiser_users = []
    for path, rel in _modules():
        src = open(path, encoding="utf-8").read()
        if "scipy.optimize" in src and ("least_squares" in src or "minimize" in src or "curve_fit" in src):
            optimiser_users.append("/".join(rel[1:]))
    assert optimiser_users == ["analysis/calibrate"], optimiser_users
    for front_end in ("analysis/diagnose.py", "byom/diagnose.py"):
        assert "forward_selection" in _calls(os.path.join(PKG, front_end)), f"{front_end} has a search loop of its own"
