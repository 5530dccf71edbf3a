"""Logs -> diagnosis sets: one set per value of a metadata key (`# unit: SN...` by default).

The driver reads only each log's metadata (the `# key: value` header of a CSV; other formats through
read_log), never its samples: the samples are read where the set is diagnosed. A log whose metadata cannot
be read, or lacks the key, becomes a set of its own that carries the error, so it gets its own result row.
"""
from __future__ import annotations

import glob
import os
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

from ..errors import ClutchSimError, CodecError
from ..io.benchlog import read_log

__all__ = ["LOG_SUFFIXES", "LogSet", "expand_inputs", "group_logs", "read_metadata"]

LOG_SUFFIXES = (".csv", ".mcap", ".parquet")


@dataclass(frozen=True)
class LogSet:
    """The logs diagnosed together: sorted by file name, so the held-out (last) log never depends on the order
    the files were found in."""

    key: str                       # the group key's value (a unit serial, a rig, ...)
    paths: tuple[str, ...]
    meta: dict[str, str] = field(default_factory=dict)   # unit / rig / date / test over the set's logs
    error: str | None = None       # the set cannot be diagnosed (unreadable metadata)


def expand_inputs(inputs: Sequence[str]) -> list[str]:
    """Directories (searched recursively for logs), glob patterns and files -> sorted absolute paths."""
    found: set[str] = set()
    for item in inputs:
        if os.path.isdir(item) and not _is_rosbag_dir(item):
            for root, _dirs, files in os.walk(item):
                found.update(os.path.join(root, f) for f in files if f.lower().endswith(LOG_SUFFIXES))
        elif any(c in item for c in "*?["):
            found.update(p for p in glob.glob(item, recursive=True) if os.path.isfile(p) or _is_rosbag_dir(p))
        elif os.path.exists(item):
            found.add(item)
        else:
            raise CodecError(f"{item}: no such file or directory")
    if not found:
        raise CodecError(f"no bench logs ({', '.join(LOG_SUFFIXES)}) found in {', '.join(inputs)}")
    return sorted(os.path.abspath(p) for p in found)


def _is_rosbag_dir(path: str) -> bool:
    return os.path.isdir(path) and os.path.isfile(os.path.join(path, "metadata.yaml"))


def read_metadata(path: str) -> dict[str, str]:
    """A log's metadata: the leading `# key: value` lines of a CSV (its samples are not parsed here),
    otherwise what read_log reports."""
    if not path.lower().endswith(".csv"):
        return dict(read_log(path).metadata)
    meta: dict[str, str] = {}
    try:
        with open(path, encoding="utf-8-sig") as fh:
            for line in fh:
                text = line.strip()
                if not text:
                    continue
                if not text.startswith("#"):
                    break
                key, sep, val = text[1:].partition(":")
                if sep and key.strip():
                    meta[key.strip()] = val.strip()
    except UnicodeDecodeError as exc:
        raise CodecError(f"{path}: not a text CSV file ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise CodecError(f"{path}: cannot read ({exc.strerror})") from None
    return meta


def _set_meta(metas: Iterable[dict[str, str]]) -> dict[str, str]:
    out = {}
    metas = list(metas)
    for k in ("unit", "rig", "date", "test"):
        vals = sorted({m[k] for m in metas if k in m})
        if vals:
            out[k] = ",".join(vals)
    return out


def group_logs(paths: Sequence[str], key: str = "unit") -> list[LogSet]:
    """Group logs by the metadata `key`; sets sorted by key, logs within a set by file name."""
    groups: dict[str, list[tuple[str, dict[str, str]]]] = {}
    bad: list[LogSet] = []
    for p in paths:
        try:
            meta = read_metadata(p)
        except ClutchSimError as exc:
            bad.append(LogSet(f"?{os.path.basename(p)}", (p,), {}, str(exc)))
            continue
        if key not in meta or not meta[key]:
            bad.append(LogSet(f"?{os.path.basename(p)}", (p,), _set_meta([meta]),
                              f"{p}: no '# {key}: ...' metadata line, so it belongs to no set"))
            continue
        groups.setdefault(meta[key], []).append((p, meta))
    sets = []
    for k, members in groups.items():
        members.sort(key=lambda m: (os.path.basename(m[0]), m[0]))
        sets.append(LogSet(k, tuple(m[0] for m in members), _set_meta(m[1] for m in members)))
    return sorted(sets + bad, key=lambda s: s.key)
