"""ROS 2 message-definition text for MCAP schemas, as rosbag2 writes it (`ros2msg` encoding).

rosbag2 stores, per schema `pkg/msg/Type`, the type's own .msg text followed by every (transitive)
dependency, each introduced by a line of 80 '=' and `MSG: pkg/Type`. Readers (mcap-ros2-support,
rosbags, Foxglove) rebuild the decoder from that text alone, so it must be complete. The text comes
from the installed interface packages' share dirs (`<prefix>/share/<pkg>/msg/<Type>.msg`); the type hash
(RIHS01) from the `<Type>.json` type description rosidl installs beside it.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys

from ..errors import CodecError

__all__ = ["normalize_type", "msg_definition", "type_hash", "share_dirs", "SEPARATOR"]

SEPARATOR = "=" * 80
PRIMITIVES = frozenset(
    {
        "bool",
        "byte",
        "char",
        "float32",
        "float64",
        "int8",
        "uint8",
        "int16",
        "uint16",
        "int32",
        "uint32",
        "int64",
        "uint64",
        "string",
        "wstring",
    }
)
_TYPE_RE = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")


def normalize_type(type_name: str) -> str:
    """'sensor_msgs/FluidPressure' or 'sensor_msgs/msg/FluidPressure' -> 'sensor_msgs/msg/FluidPressure'."""
    m = _TYPE_RE.match(type_name.strip())
    if not m:
        raise CodecError(f"message type {type_name!r}: expected 'pkg/msg/Type'")
    return f"{m.group(1)}/msg/{m.group(2)}"


def share_dirs() -> list[str]:
    """Interface share dirs to search: AMENT_PREFIX_PATH entries, then the running interpreter's prefix."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    prefixes.append(sys.prefix)
    out: list[str] = []
    for p in prefixes:
        d = os.path.join(p, "share")
        if os.path.isdir(d) and d not in out:
            out.append(d)
    return out


def _find(pkg: str, name: str, ext: str) -> str | None:
    for d in share_dirs():
        f = os.path.join(d, pkg, "msg", f"{name}.{ext}")
        if os.path.isfile(f):
            return f
    return None


@functools.lru_cache(maxsize=None)
def _msg_text(full_type: str) -> str:
    pkg, _, name = full_type.split("/")
    path = _find(pkg, name, "msg")
    if path is None:
        raise CodecError(
            f"message type {full_type}: no {pkg}/msg/{name}.msg under {', '.join(share_dirs()) or '(no share dir)'}"
        )
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def _dependencies(pkg: str, text: str) -> list[str]:
    """Field types of a .msg text that are messages, as 'pkg/msg/Type', in order of appearance."""
    deps: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        ftype = line.split()[0]
        ftype = re.sub(r"\[.*?\]$", "", ftype)  # arrays
        ftype = re.sub(r"<=\d+$", "", ftype)  # bounded strings
        if ftype in PRIMITIVES:
            continue
        if "/" in ftype:
            p, _, n = ftype.rpartition("/")
            p = p.split("/")[0]
        else:
            p, n = pkg, ftype
        full = f"{p}/msg/{n}"
        if full not in deps:
            deps.append(full)
    return deps


@functools.lru_cache(maxsize=None)
def msg_definition(type_name: str) -> str:
    """Full rosbag2-style `ros2msg` schema text of a type, dependencies included (depth-first, each once)."""
    root = normalize_type(type_name)
    order: list[str] = []

    def visit(t: str) -> None:
        pkg = t.split("/")[0]
        for dep in _dependencies(pkg, _msg_text(t)):
            if dep != root and dep not in order:
                order.append(dep)
                visit(dep)

    visit(root)
    parts = [_msg_text(root).rstrip("\n")]
    for dep in order:
        pkg, _, name = dep.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{_msg_text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """RIHS01 type hash from the installed type-description JSON, or '' where rosidl did not install one."""
    full = normalize_type(type_name)
    pkg, _, name = full.split("/")
    path = _find(pkg, name, "json")
    if path is None:
        return ""
    try:
        with open(path, encoding="utf-8") as fh:
            doc = json.load(fh)
        for entry in doc.get("type_hashes", []):
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError):
        return ""
    return ""
