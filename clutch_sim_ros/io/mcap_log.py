"""Bench logs as MCAP (rosbag2 layout): `read_bench_mcap` (what `read_log` dispatches `.mcap` / bag dirs to)
and `write_bench_mcap` (a BenchLog -> MCAP).

The topic <-> column mapping is config/mcap_mapping.yaml (documented there and in docs/mcap.md). A bench
log written here has one message per sample per column, all with log_time = sample time [ns], so reading
it back returns the very same float64 values (CDR carries IEEE doubles; times survive as ns for any time
with <= 9 decimals). A live recording (the `recorder`) has each topic at its own receive times: its
columns are put on the time grid of the current-command topic by linear interpolation, and time is
counted from the first current-command message (`time_origin_ns` in the metadata).
"""

from __future__ import annotations

import importlib
import os
import re
import sys
from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from ..errors import CodecError, ConfigError
from .csv_log import write_csv_exact
from .logdata import REQUIRED, BenchLog
from .mcap_file import MCAP_MAGIC, find_mcap_file, open_checked
from .mcap_recover import scan
from .mcap_writer import RELIABLE_QOS, SENSOR_QOS, BagWriter

__all__ = [
    "read_bench_mcap",
    "write_bench_mcap",
    "write_csv_exact",
    "load_mapping",
    "TopicMapping",
    "ColumnMap",
    "default_mapping_path",
    "find_mcap_file",
    "open_checked",
    "MCAP_MAGIC",
]

_TOPIC_RE = re.compile(r"^/[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*$")


@dataclass(frozen=True)
class ColumnMap:
    column: str
    topics: tuple[str, ...]
    type: str
    field: str
    index: int | None = None


@dataclass(frozen=True)
class TopicMapping:
    """The parsed config/mcap_mapping.yaml."""

    columns: dict[str, ColumnMap]
    extra_prefix: str
    metadata_record: str
    info_record: str
    time_column: str
    source: str

    def for_write(self, column: str) -> tuple[str, str, str]:
        """(topic, type, field) a column is written to (array-packed mappings go to the extra topic)."""
        cm = self.columns.get(column)
        if cm is not None and cm.index is None:
            return cm.topics[0], cm.type, cm.field
        topic = self.extra_prefix + column
        if not _TOPIC_RE.match(topic):
            raise CodecError(f"column '{column}': cannot be carried as ROS topic {topic!r} (invalid topic name)")
        return topic, "std_msgs/msg/Float64", "data"


def default_mapping_path() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, "..", "..", "config", "mcap_mapping.yaml")]
    try:
        from ament_index_python.packages import get_package_share_directory

        candidates.append(os.path.join(get_package_share_directory("clutch_sim_ros"), "config", "mcap_mapping.yaml"))
    except Exception:  # noqa: BLE001 - no ament index: source tree only
        pass
    candidates.append(os.path.join(sys.prefix, "share", "clutch_sim_ros", "config", "mcap_mapping.yaml"))
    for c in candidates:
        if os.path.isfile(c):
            return os.path.normpath(c)
    raise ConfigError(
        "mcap_mapping.yaml not found (looked in " + ", ".join(os.path.normpath(c) for c in candidates) + ")"
    )


_MAPPING_CACHE: dict[str, TopicMapping] = {}


def load_mapping(path: str | None = None) -> TopicMapping:
    """Parse and check the mapping YAML; every defect is a ConfigError naming the key."""
    path = path or default_mapping_path()
    if path in _MAPPING_CACHE:
        return _MAPPING_CACHE[path]
    try:
        with open(path, encoding="utf-8") as fh:
            doc = yaml.safe_load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(doc, dict):
        raise ConfigError(f"{path}: expected a mapping at top level")
    known = {"version", "time_column", "metadata_record", "info_record", "extra_prefix", "columns"}
    for key in doc:
        if key not in known:
            raise ConfigError(f"{path}: unknown key '{key}' (known: {', '.join(sorted(known))})")
    cols: dict[str, ColumnMap] = {}
    for name, ent in (doc.get("columns") or {}).items():
        where = f"{path}: columns.{name}"
        if not isinstance(ent, dict):
            raise ConfigError(f"{where}: expected a mapping")
        for key in ent:
            if key not in ("topics", "type", "field", "index"):
                raise ConfigError(f"{where}: unknown key '{key}' (known: topics, type, field, index)")
        topics = ent.get("topics")
        if isinstance(topics, str):
            topics = [topics]
        if not topics or not all(isinstance(t, str) and _TOPIC_RE.match(t) for t in topics):
            raise ConfigError(f"{where}.topics: expected a list of absolute ROS topic names, got {topics!r}")
        for key in ("type", "field"):
            if not isinstance(ent.get(key), str):
                raise ConfigError(f"{where}.{key}: missing or not a string")
        idx = ent.get("index")
        if idx is not None and (not isinstance(idx, int) or idx < 0):
            raise ConfigError(f"{where}.index: expected a non-negative integer, got {idx!r}")
        cols[str(name)] = ColumnMap(str(name), tuple(topics), ent["type"], ent["field"], idx)
    m = TopicMapping(
        cols,
        str(doc.get("extra_prefix", "/bench/column/")),
        str(doc.get("metadata_record", "bench_log")),
        str(doc.get("info_record", "clutch_sim_bench_log")),
        str(doc.get("time_column", "time_s")),
        path,
    )
    _MAPPING_CACHE[path] = m
    return m


# ---------------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------------
def _field_value(msg: Any, field: str, index: int | None) -> float:
    val = getattr(msg, field)
    if index is not None:
        val = val[index]
    return float(val)


def read_bench_mcap(path: str, required: tuple[str, ...] = REQUIRED, mapping: str | None = None) -> BenchLog:
    """Read a bench log from a ros2-profile MCAP file or rosbag2 directory; CodecError names the place."""
    mp = load_mapping(mapping)
    if not os.path.exists(path):
        raise CodecError(f"{path}: no such file or directory")
    fpath = find_mcap_file(path)
    metadata: dict[str, str] = {}
    info: dict[str, str] = {}
    per_topic: dict[str, tuple[list[int], list[Any]]] = {}
    with open_checked(fpath) as fh:
        try:
            reader = make_reader(fh, validate_crcs=True, decoder_factories=[DecoderFactory()])
            header = reader.get_header()
            if header.profile != "ros2":
                raise CodecError(
                    f"{fpath}: MCAP profile is {header.profile!r}, expected 'ros2' (not a ROS 2 recording)"
                )
            summary = reader.get_summary()
            if summary is None:
                raise CodecError(
                    f"{fpath}: MCAP has no summary section (unindexed); rewrite it with `clutch-sim recover`"
                )
            wanted_topics = _wanted_topics(mp, [c.topic for c in summary.channels.values()])
            for ch in summary.channels.values():
                if ch.topic in wanted_topics and ch.message_encoding != "cdr":
                    raise CodecError(
                        f"{fpath}: topic {ch.topic}: message encoding {ch.message_encoding!r}, expected 'cdr'"
                    )
            for rec in reader.iter_metadata():
                if rec.name == mp.metadata_record:
                    metadata.update(rec.metadata)
                elif rec.name == mp.info_record:
                    info.update(rec.metadata)
            count = 0
            for schema, channel, message, decoded in reader.iter_decoded_messages(
                topics=sorted(wanted_topics), log_time_order=False
            ):
                count += 1
                times, msgs = per_topic.setdefault(channel.topic, ([], []))
                times.append(message.log_time)
                msgs.append(decoded)
        except CodecError:
            raise
        except Exception as exc:  # noqa: BLE001 - the mcap/cdr stack raises assorted types on garbage
            raise CodecError(f"{fpath}: corrupt MCAP{_where_corrupt(fpath)} ({type(exc).__name__}: {exc})") from None
    return _assemble(path, fpath, mp, per_topic, metadata, info, required)


def _where_corrupt(fpath: str) -> str:
    """Name the first damaged chunk (byte offset) for the error line, if a record walk finds one."""
    try:
        rep = scan(fpath)
    except Exception:  # noqa: BLE001 - best effort only
        return ""
    if rep.bad_chunk_offsets:
        return f": chunk at byte {rep.bad_chunk_offsets[0]} fails its CRC/decompression"
    return ""


def _wanted_topics(mp: TopicMapping, present: Sequence[str]) -> set[str]:
    out: set[str] = set()
    for cm in mp.columns.values():
        for t in cm.topics:
            if t in present:
                out.add(t)
                break
    out.update(t for t in present if t.startswith(mp.extra_prefix))
    return out


def _assemble(
    path: str,
    fpath: str,
    mp: TopicMapping,
    per_topic: dict[str, tuple[list[int], list[Any]]],
    metadata: dict[str, str],
    info: dict[str, str],
    required: tuple[str, ...],
) -> BenchLog:
    # raw (times_ns, values) per column
    raw: dict[str, tuple[np.ndarray, np.ndarray, str]] = {}
    for col, cm in mp.columns.items():
        topic = next((t for t in cm.topics if t in per_topic), None)
        if topic is None:
            continue
        times, msgs = per_topic[topic]
        try:
            vals = np.array([_field_value(m, cm.field, cm.index) for m in msgs], dtype=np.float64)
        except (AttributeError, IndexError, TypeError) as exc:
            raise CodecError(
                f"{fpath}: topic {topic}: cannot take {cm.field}"
                f"{'' if cm.index is None else f'[{cm.index}]'} for column '{col}' ({exc})"
            ) from None
        raw[col] = (np.array(times, dtype=np.int64), vals, topic)
    for topic, (times, msgs) in per_topic.items():
        if topic.startswith(mp.extra_prefix):
            col = topic[len(mp.extra_prefix) :]
            if col in raw:
                continue
            try:
                vals = np.array([float(m.data) for m in msgs], dtype=np.float64)
            except (AttributeError, TypeError) as exc:
                raise CodecError(f"{fpath}: topic {topic}: expected std_msgs/msg/Float64 ({exc})") from None
            raw[col] = (np.array(times, dtype=np.int64), vals, topic)
    time_col = mp.time_column
    # the time grid: the first required signal, else (any plant's log written here) its first column
    order = [c for c in info.get("columns", "").split(",") if c and c != time_col]
    base_col = next((c for c in required if c != time_col), None) or next(
        (c for c in order if c in raw), "current_cmd_A"
    )
    for req in required:
        if req != time_col and req not in raw:
            req_cm = mp.columns.get(req)
            where = " or ".join(req_cm.topics) if req_cm else mp.extra_prefix + req
            raise CodecError(
                f"{fpath}: missing required column '{req}' (no messages on {where}; "
                f"topics present: {', '.join(sorted(per_topic)) or 'none'})"
            )
    if base_col not in raw:
        raise CodecError(f"{fpath}: no time base: column '{base_col}' has no messages")
    # checks: finite values, increasing time per topic
    for col, (tns, vals, topic) in raw.items():
        if tns.size < 2:
            raise CodecError(f"{fpath}: topic {topic}: needs at least 2 messages for column '{col}', has {tns.size}")
        bad = ~np.isfinite(vals)
        if bad.any():
            k = int(np.argmax(bad))
            raise CodecError(f"{fpath}: topic {topic}: message {k} (log_time {tns[k]} ns): column '{col}' is {vals[k]}")
        dt = np.diff(tns)
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0)) + 1
            raise CodecError(
                f"{fpath}: topic {topic}: message {k}: time does not increase ({tns[k]} ns after {tns[k - 1]} ns)"
            )
    grid_ns = raw[base_col][0]
    exact = info.get("time_base") == "log_time"
    origin = 0 if exact else int(grid_ns[0])
    t = (grid_ns - origin) / 1e9 if exact else (grid_ns - origin).astype(np.float64) / 1e9
    columns: dict[str, np.ndarray] = {time_col: t}
    names = order + sorted(c for c in raw if c not in order)
    for col in names:
        if col not in raw:
            continue
        tns, vals, topic = raw[col]
        if tns.shape == grid_ns.shape and np.array_equal(tns, grid_ns):
            columns[col] = vals
        else:
            ref = grid_ns[0]  # relative ns: absolute epoch ns (~1.7e18) would lose 256 ns in float64
            columns[col] = np.interp((grid_ns - ref).astype(np.float64), (tns - ref).astype(np.float64), vals)
    if not exact:
        metadata.setdefault("time_origin_ns", str(origin))
    return BenchLog(path, columns, metadata)


# ---------------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------------
def _msg_class(type_name: str):
    pkg, _, name = type_name.split("/")
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), name)
    except (ImportError, AttributeError):
        raise CodecError(f"message type {type_name}: Python interface package {pkg} not installed") from None


def _time_ns(path: str, t: np.ndarray) -> np.ndarray:
    if t.size and (not np.all(np.isfinite(t)) or t[0] < 0):
        raise CodecError(f"{path}: column 'time_s' must be finite and >= 0 to be an MCAP log time (first {t[0]!r} s)")
    ns = np.rint(t * 1e9).astype(np.int64)
    d = np.diff(ns)
    if np.any(d <= 0):
        k = int(np.argmax(d <= 0)) + 1
        raise CodecError(f"{path}: sample {k}: time {t[k]!r} s does not increase at ns resolution after {t[k - 1]!r} s")
    return ns


def write_bench_mcap(log: BenchLog, out: str, mapping: str | None = None, *, overwrite: bool = False) -> dict[str, int]:
    """Write a BenchLog as a ros2 MCAP file (or rosbag2 directory); atomic: no output on error.

    Returns the message count per topic.
    """
    from rclpy.serialization import serialize_message  # rclpy loads the ROS client library: only when writing

    mp = load_mapping(mapping)
    time_col = mp.time_column
    if time_col not in log.columns:
        raise CodecError(f"{log.path}: no '{time_col}' column")
    tns = _time_ns(log.path, np.asarray(log.columns[time_col], dtype=np.float64))
    plan = []
    used_topics: dict[str, str] = {}
    for col, vals in log.columns.items():
        if col == time_col:
            continue
        topic, mtype, field = mp.for_write(col)
        if topic in used_topics:
            raise CodecError(f"{log.path}: columns '{used_topics[topic]}' and '{col}' both map to {topic}")
        used_topics[topic] = col
        vals = np.asarray(vals, dtype=np.float64)
        if not np.all(np.isfinite(vals)):
            k = int(np.argmax(~np.isfinite(vals)))
            raise CodecError(f"{log.path}: sample {k}: column '{col}' is {vals[k]}")
        plan.append((col, topic, mtype, field, vals))
    counts: dict[str, int] = {}
    bag = BagWriter(out, atomic=True, overwrite=overwrite, fsync=False, wall_clock_chunks=False)
    try:
        chans = []
        for col, topic, mtype, field, vals in plan:
            qos = SENSOR_QOS if mtype.endswith("FluidPressure") else RELIABLE_QOS
            chans.append((bag.add_channel(topic, mtype, [qos]), _msg_class(mtype), mtype, field, vals, topic))
        if log.metadata:
            bag.add_metadata(mp.metadata_record, log.metadata)
        bag.add_metadata(
            mp.info_record,
            {"time_base": "log_time", "columns": ",".join(log.columns), "source": os.path.basename(log.path)},
        )
        stamped = [hasattr(cls(), "header") for _, cls, *_ in chans]
        for k in range(tns.size):
            t = int(tns[k])
            for (cid, cls, mtype, field, vals, topic), has_header in zip(chans, stamped):
                msg = cls()
                setattr(msg, field, float(vals[k]))
                if has_header:
                    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
                bag.write(cid, serialize_message(msg), t)
        counts = bag.counts()
        bag.close()
    except BaseException:
        bag.abort()
        raise
    return counts
