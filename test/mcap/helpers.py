"""Shared helpers for the MCAP tests: run the CLI as a user would, read files with the independent readers."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def env() -> dict[str, str]:
    e = dict(os.environ)
    e.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    e.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    e["PYTHONPATH"] = REPO + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def cli(*args: str, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "clutch_sim_ros", *args], cwd=REPO, env=env(),
                          capture_output=True, text=True, timeout=timeout)


def rosbags_messages(path: str) -> list[tuple[str, int, bytes]]:
    """(topic, log_time, raw CDR) of every message, read with rosbags.highlevel.AnyReader."""
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(path)]) as reader:
        return [(conn.topic, t, bytes(raw)) for conn, t, raw in reader.messages()]


def rosbags_decoded(path: str) -> list[tuple[str, int, object]]:
    from rosbags.highlevel import AnyReader

    with AnyReader([Path(path)]) as reader:
        return [(conn.topic, t, reader.deserialize(raw, conn.msgtype)) for conn, t, raw in reader.messages()]


def mcap_ros2_messages(path: str) -> list[tuple[str, int, object]]:
    """(topic, log_time, decoded) of every message, read with mcap_ros2.reader."""
    from mcap_ros2.reader import read_ros2_messages

    if os.path.isdir(path):
        (name,) = [f for f in os.listdir(path) if f.endswith(".mcap")]
        path = os.path.join(path, name)
    return [(m.channel.topic, m.log_time_ns, m.ros_msg) for m in read_ros2_messages(path)]
