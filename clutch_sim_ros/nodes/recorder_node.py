"""`recorder`: subscribe to topics and write a rosbag2-compatible MCAP (io/mcap_writer.py). A thin adapter.

Like `ros2 bag record`: a topic is subscribed once a publisher of it is seen in the graph, with the
type that publisher offers and a QoS that matches every publisher (reliable only if all of them are,
so best-effort sensor topics are still received); the publishers' offered QoS goes into the file.
Subscriptions are `raw=True`: rclpy hands over the CDR bytes as they came off the wire and they are
written unchanged (no deserialize/serialize). Messages are stamped with the receive time (system
clock, ns). SIGINT/SIGTERM or `duration` -> the file is finished properly; a SIGKILL leaves at most
the open chunk (<= chunk_duration_s) unwritten, see `clutch-sim recover`.

ROS parameters: topics (string[]; default: every bench, clutch and diagnostics topic of topics.py), plant
(string: instead of the default list, every topic of that plant's node set, topics.plant_topics),
out (string, required: FILE.mcap or a rosbag2 directory), duration (double s, 0 = until stopped),
chunk_duration_s (double, 1.0), qos_depth (int, 5000: 5 s of a 1 kHz topic).
"""
from __future__ import annotations

import signal
import sys
import time
from typing import Any, Sequence

import rclpy
import rclpy.executors
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions

from .. import topics as T
from ..errors import ClutchSimError, ConfigError
from ..io.mcap_writer import BagWriter, qos_dict

__all__ = ["RecorderNode", "DEFAULT_TOPICS", "run_recorder", "main"]

DEFAULT_TOPICS = (T.BENCH_CURRENT_CMD, T.BENCH_PRESSURE, T.BENCH_SUPPLY_PRESSURE, T.CURRENT_CMD, T.SUPPLY_CMD,
                  T.PRESSURE, T.REDUCED_PRESSURE, T.SUPPLY_PRESSURE, T.STATE, T.SHIFT_REQUEST, T.DIAGNOSTICS)


def _msg_class(type_name: str):
    import importlib

    pkg, _, name = type_name.split("/")
    return getattr(importlib.import_module(f"{pkg}.msg"), name)


def _policy_name(value: Any) -> str:
    return getattr(value, "name", str(value)).lower()


def offered_qos(profile: QoSProfile) -> dict[str, Any]:
    """A publisher's QoS as rosbag2 stores it (metadata v9 layout)."""
    d = qos_dict(_policy_name(profile.reliability), _policy_name(profile.durability),
                 _policy_name(profile.history), int(profile.depth))
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        dur = getattr(profile, key, None)
        ns = getattr(dur, "nanoseconds", None)
        if ns is not None and 0 < ns < 9223372036854775807:
            d[key] = {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}
    d["liveliness"] = _policy_name(profile.liveliness)
    return d


class RecorderNode(Node):
    """Subscribes topics as their publishers appear and feeds the raw CDR bytes to a BagWriter."""

    def __init__(self, topics: Sequence[str] | None = None, out: str | None = None, *,
                 chunk_duration_s: float | None = None, qos_depth: int | None = None, node_name: str = "recorder"):
        super().__init__(node_name)
        self.declare_parameter("topics", list(topics or DEFAULT_TOPICS))
        self.declare_parameter("plant", "")
        self.declare_parameter("out", out or "")
        self.declare_parameter("duration", 0.0)
        self.declare_parameter("chunk_duration_s", 1.0 if chunk_duration_s is None else float(chunk_duration_s))
        self.declare_parameter("qos_depth", 5000 if qos_depth is None else int(qos_depth))
        self.topics = [str(t) for t in self.get_parameter("topics").value]
        plant_id = str(self.get_parameter("plant").value)
        if plant_id and topics is None and list(self.topics) == list(DEFAULT_TOPICS):
            from ..core.registry import get_plant

            self.topics = T.plant_topics(get_plant(plant_id))  # an unknown id: ConfigError naming the known ones
        self.out = str(self.get_parameter("out").value)
        self.duration = float(self.get_parameter("duration").value)
        self.depth = int(self.get_parameter("qos_depth").value)
        if not self.out:
            raise ConfigError("recorder: parameter 'out' (FILE.mcap or a directory) is required")
        if not self.topics:
            raise ConfigError("recorder: parameter 'topics' is empty")
        for t in self.topics:
            if not t.startswith("/"):
                raise ConfigError(f"recorder: topic {t!r} must be absolute (start with '/')")
        if self.depth < 1:
            raise ConfigError(f"recorder: qos_depth must be >= 1, got {self.depth}")
        self.writer = BagWriter(self.out, chunk_duration_s=float(self.get_parameter("chunk_duration_s").value))
        self._subs: dict[str, Any] = {}
        self.received = 0
        self.t_start = time.monotonic()
        self.stop_requested = False
        self._discovery = self.create_timer(0.1, self._discover)
        self._discover()

    def _discover(self) -> None:
        """Subscribe to newly published topics; also closes a chunk that is getting old while idle."""
        self.writer.tick()
        if self.duration > 0 and time.monotonic() - self.t_start >= self.duration:
            self.stop_requested = True
        for topic in self.topics:
            if topic in self._subs:
                continue
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue
            types = {p.topic_type for p in pubs}
            if len(types) != 1:
                self.get_logger().warning(f"{topic}: publishers disagree on the type ({', '.join(sorted(types))}); skipped")
                continue
            mtype = types.pop()
            try:
                cls = _msg_class(mtype)
            except (ImportError, AttributeError, ValueError):
                self.get_logger().warning(f"{topic}: type {mtype} has no installed Python interface; skipped")
                continue
            profiles = [p.qos_profile for p in pubs]
            reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
            latched = all(p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in profiles)
            qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.depth,
                             reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                             durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
            cid = self.writer.add_channel(topic, mtype, [offered_qos(p) for p in profiles])
            write = self.writer.write

            def on_message(data: bytes, _cid: int = cid, _write=write) -> None:
                _write(_cid, data, time.time_ns())
                self.received += 1

            self._subs[topic] = self.create_subscription(cls, topic, on_message, qos, raw=True)
            self.get_logger().info(f"recording {topic} [{mtype}] ({'reliable' if reliable else 'best effort'})")

    @property
    def subscribed(self) -> list[str]:
        return list(self._subs)

    def finish(self) -> str:
        """Close the file properly; returns a one-line summary."""
        unseen = [t for t in self.topics if t not in self._subs]
        for sub in self._subs.values():
            self.destroy_subscription(sub)
        self._subs.clear()
        self.writer.close()
        counts = self.writer.counts()
        return (f"recorded {sum(counts.values())} messages on {len(counts)} topics in "
                f"{time.monotonic() - self.t_start:.1f} s (cpu {time.process_time():.2f} s) -> {self.out}"
                + "".join(f"\n  {t}: {n}" for t, n in counts.items())
                + (f"\n  no publisher seen on: {', '.join(unseen)}" if unseen else ""))


def _make_executor():
    """rclpy's C++ EventsExecutor: several times less CPU per message than SingleThreadedExecutor."""
    import os

    if os.environ.get("CLUTCH_SIM_EXECUTOR", "events") == "single":
        return rclpy.executors.SingleThreadedExecutor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def run_recorder(topics: Sequence[str] | None, out: str, duration: float = 0.0, chunk_duration_s: float = 1.0,
                 qos_depth: int = 5000, args: list[str] | None = None) -> str:
    """Record until `duration` elapses or SIGINT/SIGTERM; always finishes the file. Returns the summary."""
    stop = {"flag": False}

    def on_signal(signum, _frame) -> None:
        stop["flag"] = True

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    old = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    node = None
    try:
        node = RecorderNode(topics, out, chunk_duration_s=chunk_duration_s, qos_depth=qos_depth)
        if duration:
            node.duration = float(duration)
        executor = _make_executor()
        executor.add_node(node)
        while not stop["flag"] and not node.stop_requested:
            executor.spin_once(timeout_sec=0.05)
        # drain what already arrived: spin until nothing new came for 0.3 s (at most 10 s)
        t_end = time.monotonic() + 10.0
        last, quiet_since = node.received, time.monotonic()
        while time.monotonic() < t_end and time.monotonic() - quiet_since < 0.3:
            executor.spin_once(timeout_sec=0.05)
            if node.received != last:
                last, quiet_since = node.received, time.monotonic()
        summary = node.finish()
        executor.remove_node(node)
        return summary
    finally:
        for s, h in old.items():
            signal.signal(s, h)
        if node is not None:
            if not node.writer._closed:  # an exception before finish(): still leave a valid file
                node.writer.close()
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()


def main(args: list[str] | None = None) -> int:
    """Executable `recorder`: everything from ROS parameters (`--ros-args -p out:=run.mcap -p topics:=[...]`)."""
    argv = sys.argv if args is None else args
    try:
        print(run_recorder(None, "", args=argv))
    except ClutchSimError as exc:
        print(f"recorder: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
