"""Per-plant entry points of the one integrator, with the plant's functions bound at compile time.

The generic entry points (core/integrator.py) take the plant's functions as an address table and call them
indirectly: one compiled, cached integrator for every plant, but no inlining, which costs the wet clutch about
25 % of its simulation time. For a plant whose functions are importable module globals, this module writes a
small generated module that re-uses the integrator's entry-point source unchanged except for one line: the
plant's function values come from its own module (numba dispatchers, resolved at compile time) instead of
from the address table. numba then compiles direct, inlinable calls and caches the result like any file.

The generated file is named by a digest of everything its compiled code depends on (the sources of the core,
of the plant's package and numba's version): numba's own cache only watches the file it compiles, so a change
in a callee gets a new file, never a stale cache. `CLUTCH_SIM_SPECIALISE=0` turns this off (generic path).
"""

from __future__ import annotations

import ast
import hashlib
import importlib
import importlib.util
import inspect
import os
import sys
import tempfile
import threading
import warnings
from types import ModuleType
from typing import Any

from . import integrator as _integrator

__all__ = ["ENTRY_POINTS", "entry_points", "enabled", "cache_dir"]

ENTRY_POINTS = (
    "equilibrate_kernel",
    "simulate_kernel",
    "simulate_batch_kernel",
    "step_kernel",
    "rhs_eval",
    "outputs_eval",
    "derive_eval",
)
FN_NAMES = _integrator.FN_ORDER
_lock = threading.Lock()
_loaded: dict[str, Any] = {}


def enabled() -> bool:
    return os.environ.get("CLUTCH_SIM_SPECIALISE", "1").strip().lower() not in ("0", "false", "no", "off")


def cache_dir() -> str:
    base = os.environ.get("CLUTCH_SIM_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"), "clutch_sim_ros"
    )
    return os.path.join(base, "specialised")


def entry_points(plant_id: str, functions: tuple[Any, ...]) -> Any:
    """The entry points for these plant functions: a generated module, or core.integrator when the functions
    cannot be bound by name (defined in __main__ or inside a function) or specialisation is off."""
    if not enabled():
        return _integrator
    refs = _importable(functions)
    if refs is None:
        return _integrator
    key = _digest(plant_id, refs)
    with _lock:
        if key not in _loaded:
            try:
                _loaded[key] = _load(plant_id, key, refs)
            except OSError as exc:  # no writable cache directory: the generic path still works
                warnings.warn(
                    f"plant {plant_id}: no specialised integrator ({exc}); using the generic one",
                    RuntimeWarning,
                    stacklevel=2,
                )
                _loaded[key] = _integrator
        return _loaded[key]


def _importable(functions) -> list[tuple[str, str]] | None:
    refs = []
    for fn in functions:
        mod_name = getattr(fn, "__module__", None)
        name = getattr(fn, "__name__", None)
        qual = getattr(getattr(fn, "py_func", fn), "__qualname__", "")
        if not mod_name or not name or mod_name == "__main__" or "<locals>" in qual:
            return None
        mod = sys.modules.get(mod_name)
        if mod is None or getattr(mod, name, None) is not fn or not getattr(mod, "__file__", None):
            return None
        refs.append((mod_name, name))
    return refs


def _dependency_files(refs) -> list[str]:
    """The integrator, the plant modules and the project modules their globals come from (one level deep):
    what the generated module's compiled code can contain."""
    files = {os.path.abspath(_integrator.__file__)}
    root = __package__.split(".")[0]
    for mod_name, _ in refs:
        mod = sys.modules[mod_name]
        files.add(os.path.abspath(str(mod.__file__)))
        for value in vars(mod).values():
            dep = value if isinstance(value, ModuleType) else sys.modules.get(getattr(value, "__module__", "") or "")
            path = getattr(dep, "__file__", None)
            if dep is not None and path and dep.__name__.split(".")[0] == root:
                files.add(os.path.abspath(path))
    return sorted(files)


def _digest(plant_id: str, refs) -> str:
    import numba

    h = hashlib.sha256(f"{plant_id}|{numba.__version__}|{sys.version}|{refs}".encode())
    for path in _dependency_files(refs):
        with open(path, "rb") as fh:
            h.update(path.encode() + b"\0" + fh.read())
    return h.hexdigest()[:16]


class _BindPlantFunctions(ast.NodeTransformer):
    """Drop the plant-function parameters of the integrator's functions and the matching call arguments, and
    the entry points' `... = _functions(fa)` line: the names then resolve to the generated module's globals."""

    def __init__(self, dropped: dict[str, list[int]]):
        self.dropped = dropped

    def visit_FunctionDef(self, node: ast.FunctionDef) -> ast.FunctionDef:
        keep = [a for a in node.args.args if a.arg not in FN_NAMES]
        node.args.args = keep
        node.body = [st for st in node.body if not _is_table_unpack(st)]
        self.generic_visit(node)
        return node

    def visit_Call(self, node: ast.Call) -> ast.Call:
        self.generic_visit(node)
        if isinstance(node.func, ast.Name) and node.func.id in self.dropped:
            drop = set(self.dropped[node.func.id])
            node.args = [a for i, a in enumerate(node.args) if i not in drop]
        return node


def _is_table_unpack(st: ast.stmt) -> bool:
    return (
        isinstance(st, ast.Assign)
        and isinstance(st.value, ast.Call)
        and isinstance(st.value.func, ast.Name)
        and st.value.func.id == "_functions"
    )


def _source(plant_id: str, key: str, refs) -> str:
    tree = ast.parse(inspect.getsource(_integrator))
    funcs = [n for n in tree.body if isinstance(n, ast.FunctionDef) and n.decorator_list]
    dropped = {f.name: [i for i, a in enumerate(f.args.args) if a.arg in FN_NAMES] for f in funcs}
    chosen = [f for f in funcs if dropped[f.name] or any(_is_table_unpack(st) for st in f.body)]
    dropped = {k: v for k, v in dropped.items() if v}
    if not any(f.name == e for f in chosen for e in ENTRY_POINTS) or len(chosen) < len(ENTRY_POINTS):
        raise RuntimeError("core.integrator: the entry points no longer unpack `_functions(fa)`")
    binder = _BindPlantFunctions(dropped)
    lines = [
        f"# generated by clutch_sim_ros.core.specialise for plant {plant_id!r} (key {key}); do not edit",
        "# the integrator's functions that call plant functions, with those bound as this module's globals",
        "import clutch_sim_ros.core.integrator as _integrator_module",
        "globals().update({k: v for k, v in vars(_integrator_module).items() if not k.startswith('__')})",
    ]
    for fn_name, (mod, name) in zip(FN_NAMES, refs):
        lines.append(f"from {mod} import {name} as {fn_name}")
    for f in chosen:
        lines += ["", "", ast.unparse(binder.visit(f))]
    return "\n".join(lines) + "\n"


def _load(plant_id: str, key: str, refs) -> ModuleType:
    folder = cache_dir()
    os.makedirs(folder, exist_ok=True)
    # per copy of the package (a source tree and its installed copy live side by side): a copy prunes only
    # its own older files, never another copy's current one
    prefix = f"plant_{plant_id}_{_copy_tag()}_"
    name = prefix + key
    path = os.path.join(folder, name + ".py")
    if not os.path.isfile(path):
        # atomically: other processes (test workers, Dask workers) may generate the same file at once
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".tmp")
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(_source(plant_id, key, refs))
        os.replace(tmp, path)
        _prune(folder, prefix, keep=name)
    mod_name = f"clutch_sim_ros_specialised.{name}"
    spec = importlib.util.spec_from_file_location(mod_name, path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules[mod_name] = mod
    spec.loader.exec_module(mod)
    return mod


def _copy_tag() -> str:
    return hashlib.sha1(os.path.dirname(os.path.abspath(_integrator.__file__)).encode()).hexdigest()[:8]


def _prune(folder: str, prefix: str, keep: str) -> None:
    """Generated files of this plant and package copy with another key belong to older sources."""
    for f in os.listdir(folder):
        if f.startswith(prefix) and f.endswith(".py") and not f.startswith(keep):
            try:
                os.remove(os.path.join(folder, f))
            except OSError:
                pass
