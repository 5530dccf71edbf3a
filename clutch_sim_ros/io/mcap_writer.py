"""A rosbag2-compatible MCAP writer (what `ros2 bag record -s mcap` produces), over the `mcap` library.

Why not just `mcap.writer.Writer`: rosbag2 tools and `rosbags` need the ros2 conventions on top of it —
profile `ros2`, schema `pkg/msg/Type` in `ros2msg` encoding with the full definition text (io/ros2msg.py),
`cdr` messages, channel metadata `offered_qos_profiles` (the YAML rosbag2 writes) and `topic_type_hash`,
and for the directory form a `metadata.yaml` whose QoS matches the channels exactly (rosbags silently
matches no connection otherwise). Crash safety: chunks are closed after `chunk_duration_s` of wall time
or `chunk_size` bytes, whichever first, and flushed (+fsync) to disk, so a SIGKILL loses at most the chunk
being filled; `clutch-sim recover` (io/mcap_recover.py) rebuilds a valid file from the complete chunks.

    with BagWriter("run.mcap") as bag:            # or BagWriter("run_dir") for a rosbag2 directory
        ch = bag.add_channel("/bench/pressure", "sensor_msgs/msg/FluidPressure", qos_profiles=[SENSOR_QOS])
        bag.write(ch, cdr_bytes, log_time_ns)
"""

from __future__ import annotations

import os
import shutil
import threading
import time
from types import SimpleNamespace
from typing import Any, Mapping, Sequence

import yaml
from mcap.writer import CompressionType, IndexType, Writer

from ..errors import CodecError
from .ros2msg import msg_definition, normalize_type, type_hash

__all__ = [
    "BagWriter",
    "qos_dict",
    "qos_yaml",
    "RELIABLE_QOS",
    "SENSOR_QOS",
    "LIBRARY",
    "ROS_DISTRO",
    "is_directory_target",
    "mcap_path_in_dir",
    "bag_metadata",
]

LIBRARY = "clutch_sim_ros/0.1.0 (mcap-python)"
ROS_DISTRO = "kilted"
_INF = {"sec": 9223372036, "nsec": 854775807}  # rosbag2's "infinite" duration


def qos_dict(
    reliability: str = "reliable", durability: str = "volatile", history: str = "keep_last", depth: int = 10
) -> dict[str, Any]:
    """One offered QoS profile in rosbag2's metadata v9 YAML layout."""
    return {
        "history": history,
        "depth": int(depth),
        "reliability": reliability,
        "durability": durability,
        "deadline": dict(_INF),
        "lifespan": dict(_INF),
        "liveliness": "automatic",
        "liveliness_lease_duration": dict(_INF),
        "avoid_ros_namespace_conventions": False,
    }


RELIABLE_QOS = qos_dict("reliable", depth=10)
SENSOR_QOS = qos_dict("best_effort", depth=5)


def qos_yaml(profiles: Sequence[Mapping[str, Any]]) -> str:
    """The exact string put into channel metadata (and parsed back identically from metadata.yaml)."""
    return yaml.safe_dump([dict(p) for p in profiles], default_flow_style=False, sort_keys=False)


def is_directory_target(out: str) -> bool:
    """`X.mcap` is a single file; anything else is a rosbag2 directory."""
    return not out.lower().endswith(".mcap")


def mcap_path_in_dir(directory: str) -> str:
    base = os.path.basename(os.path.normpath(directory)) or "bag"
    return os.path.join(directory, f"{base}_0.mcap")


class _Topic:
    __slots__ = ("channel_id", "topic", "type", "qos", "qos_list", "hash", "count")

    def __init__(self, channel_id: int, topic: str, type_name: str, qos_list: list[dict[str, Any]], thash: str):
        self.channel_id, self.topic, self.type, self.hash, self.count = channel_id, topic, type_name, thash, 0
        self.qos_list = qos_list
        self.qos = qos_yaml(qos_list)


class BagWriter:
    """rosbag2-style MCAP writer: a `.mcap` file, or a rosbag2 directory with `metadata.yaml`.

    `atomic=True` writes to a temporary name and renames on close (no partial output on error; used by
    `convert`); the recorder uses `atomic=False` so a killed run leaves a recoverable file in place.
    `wall_clock_chunks=False` closes chunks by log time and size only, so a conversion's bytes do not
    depend on how fast the machine was (the bundled bags are compared byte for byte).
    """

    def __init__(
        self,
        out: str,
        *,
        chunk_duration_s: float = 1.0,
        chunk_size: int = 1 << 20,
        compression: str = "zstd",
        fsync: bool = True,
        atomic: bool = False,
        overwrite: bool = False,
        wall_clock_chunks: bool = True,
    ):
        if not (0.0 < chunk_duration_s <= 3600.0):
            raise CodecError(f"{out}: chunk duration must be within (0, 3600] s, got {chunk_duration_s}")
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE}.get(compression)
        if comp is None:
            raise CodecError(f"{out}: unknown compression {compression!r} (zstd, lz4, none)")
        self.out = out
        self.directory = is_directory_target(out)
        self.atomic = atomic
        self._tmp_root = f"{out.rstrip(os.sep)}.tmp{os.getpid()}" if atomic else None
        root = self._tmp_root or out
        if self.directory:
            if os.path.exists(out) and not overwrite and (not os.path.isdir(out) or os.listdir(out)):
                raise CodecError(f"{out}: output directory exists and is not empty")
            os.makedirs(root, exist_ok=True)
            self.final_file = mcap_path_in_dir(out)
            self.file_path = os.path.join(root, os.path.basename(self.final_file))
        else:
            if os.path.isdir(out):
                raise CodecError(f"{out}: is a directory, expected a .mcap file name")
            if os.path.exists(out) and not overwrite:
                raise CodecError(f"{out}: output file exists (will not overwrite)")
            parent = os.path.dirname(os.path.abspath(out))
            if not os.path.isdir(parent):
                raise CodecError(f"{out}: directory {parent} does not exist")
            self.file_path = root
            self.final_file = out
        self._fh = open(self.file_path, "wb")
        self._writer = Writer(
            self._fh,
            chunk_size=chunk_size,
            compression=comp,
            index_types=IndexType.ALL,
            repeat_channels=True,
            repeat_schemas=True,
            use_chunking=True,
            use_statistics=True,
            use_summary_offsets=True,
            enable_crcs=True,
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        self._fsync = fsync
        self._fsync_wanted = threading.Event()
        self._fsync_thread: threading.Thread | None = None
        if fsync:  # fsync off the writing thread: a slow disk must not stall the recorder's executor
            self._fsync_thread = threading.Thread(target=self._fsync_loop, name="mcap-fsync", daemon=True)
            self._fsync_thread.start()
        self._chunk_ns = int(chunk_duration_s * 1e9)
        self._wall = wall_clock_chunks  # live recording: bound the crash loss in wall time too
        self._chunk_open_wall: int | None = None  # monotonic ns when the current chunk got its first message
        self._chunk_first_log: int = 0
        self._schemas: dict[str, int] = {}
        self._topics: dict[int, _Topic] = {}
        self._by_name: dict[str, int] = {}
        self._t_min: int | None = None
        self._t_max: int = 0
        self._closed = False
        self.chunks_flushed = 0

    # -- set-up --------------------------------------------------------------------------------------
    def add_channel(
        self,
        topic: str,
        msg_type: str,
        qos_profiles: Sequence[Mapping[str, Any]] | None = None,
        *,
        schema_data: bytes | None = None,
        schema_encoding: str = "ros2msg",
        type_hash_str: str | None = None,
    ) -> int:
        """Register a topic (once); returns its channel id. QoS defaults to reliable/volatile depth 10.

        `schema_data` (with `schema_encoding`) copies a schema verbatim (recover) instead of building it
        from the installed .msg files.
        """
        if topic in self._by_name:
            return self._by_name[topic]
        full = normalize_type(msg_type)
        sid = self._schemas.get(full)
        if sid is None:
            data = schema_data if schema_data is not None else msg_definition(full).encode("utf-8")
            sid = self._writer.register_schema(name=full, encoding=schema_encoding, data=data)
            self._schemas[full] = sid
        qos_list = [dict(p) for p in (qos_profiles if qos_profiles is not None else [RELIABLE_QOS])]
        qos = qos_yaml(qos_list)
        thash = type_hash(full) if type_hash_str is None else type_hash_str
        meta = {"offered_qos_profiles": qos}
        if thash:
            meta["topic_type_hash"] = thash
        cid = self._writer.register_channel(topic=topic, message_encoding="cdr", schema_id=sid, metadata=meta)
        self._topics[cid] = _Topic(cid, topic, full, qos_list, thash)
        self._by_name[topic] = cid
        return cid

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """An MCAP metadata record (string map), e.g. a CSV log's `# key: value` lines."""
        self._writer.add_metadata(name, {str(k): str(v) for k, v in data.items()})

    # -- data ----------------------------------------------------------------------------------------
    def write(
        self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int | None = None, sequence: int = 0
    ) -> None:
        """Append one serialized (CDR) message; closes the chunk first if it already spans the chunk duration."""
        now = time.monotonic_ns() if self._wall else 0
        if self._chunk_open_wall is None:
            self._chunk_open_wall, self._chunk_first_log = now, log_time_ns
        elif now - self._chunk_open_wall >= self._chunk_ns or log_time_ns - self._chunk_first_log >= self._chunk_ns:
            self._flush_chunk()
            self._chunk_open_wall, self._chunk_first_log = now, log_time_ns
        self._writer.add_message(
            channel_id=channel_id,
            log_time=log_time_ns,
            data=data,
            publish_time=log_time_ns if publish_time_ns is None else publish_time_ns,
            sequence=sequence,
        )
        self._topics[channel_id].count += 1
        if self._t_min is None or log_time_ns < self._t_min:
            self._t_min = log_time_ns
        if log_time_ns > self._t_max:
            self._t_max = log_time_ns

    def tick(self) -> None:
        """Close the open chunk if it is older than the chunk duration (call it from a timer when idle)."""
        if (
            self._wall
            and self._chunk_open_wall is not None
            and time.monotonic_ns() - self._chunk_open_wall >= self._chunk_ns
        ):
            self._flush_chunk()
            self._chunk_open_wall = None

    def _flush_chunk(self) -> None:
        self._writer.flush()  # finishes the chunk + its message indexes and flushes the stream to the OS
        if self._fsync:
            self._fsync_wanted.set()
        self.chunks_flushed += 1

    def _fsync_loop(self) -> None:
        fd = self._fh.fileno()
        while True:
            self._fsync_wanted.wait()
            self._fsync_wanted.clear()
            if self._closed:
                return
            try:
                os.fsync(fd)
            except OSError:  # closed under us at shutdown; close() does the last fsync itself
                return

    def _stop_fsync_thread(self) -> None:
        if self._fsync_thread is not None:
            self._closed = True
            self._fsync_wanted.set()
            self._fsync_thread.join(timeout=30)
            self._fsync_thread = None

    # -- end -----------------------------------------------------------------------------------------
    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    def counts(self) -> dict[str, int]:
        return {t.topic: t.count for t in self._topics.values()}

    def close(self) -> None:
        """Finish the file (summary, footer), write metadata.yaml for a directory, and rename if atomic."""
        if self._closed:
            return
        info = bag_metadata(
            os.path.basename(self.final_file),
            list(self._topics.values()),
            self._t_min or 0,
            max(0, self._t_max - (self._t_min or 0)),
        )
        self._writer.add_metadata(
            "rosbag2",
            {
                "serialized_metadata": yaml.safe_dump(info, default_flow_style=False, sort_keys=False).strip(),
                "ros_distro": ROS_DISTRO,
            },
        )
        self._writer.finish()
        self._fh.flush()
        self._stop_fsync_thread()
        if self._fsync:
            os.fsync(self._fh.fileno())
        self._fh.close()
        self._closed = True
        root = self._tmp_root or self.out
        if self.directory:
            text = yaml.safe_dump({"rosbag2_bagfile_information": info}, default_flow_style=False, sort_keys=False)
            tmp = os.path.join(root, "metadata.yaml.tmp")
            with open(tmp, "w", encoding="utf-8") as fh:
                fh.write(text)
            os.replace(tmp, os.path.join(root, "metadata.yaml"))
        if self._tmp_root:
            if self.directory and os.path.isdir(self.out):
                os.rmdir(self.out)  # empty (checked at open)
            os.replace(self._tmp_root, self.out)

    def abort(self) -> None:
        """Drop everything written (atomic mode: nothing appears at the target)."""
        if not self._closed:
            self._stop_fsync_thread()
            try:
                self._fh.close()
            finally:
                self._closed = True
        if self._tmp_root and os.path.exists(self._tmp_root):
            if os.path.isdir(self._tmp_root):
                shutil.rmtree(self._tmp_root, ignore_errors=True)
            else:
                os.unlink(self._tmp_root)

    def __enter__(self) -> "BagWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        elif self.atomic:
            self.abort()
        else:
            self.close()


def bag_metadata(
    file_name: str, topics: Sequence[_Topic | SimpleNamespace], start_ns: int, duration_ns: int
) -> dict[str, Any]:
    """rosbag2 `rosbag2_bagfile_information` (metadata v9) for one MCAP file."""
    count = sum(t.count for t in topics)
    return {
        "version": 9,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": int(duration_ns)},
        "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
        "message_count": int(count),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.topic,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.qos_list,
                    "type_description_hash": t.hash,
                },
                "message_count": int(t.count),
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": int(start_ns)},
                "duration": {"nanoseconds": int(duration_ns)},
                "message_count": int(count),
            }
        ],
        "custom_data": None,
        "ros_distro": ROS_DISTRO,
    }
