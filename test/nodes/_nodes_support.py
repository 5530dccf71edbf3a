"""Helpers of the node tests: start nodes as real processes, a probe node in the test process, clean stop."""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from typing import Any, Callable

import rclpy

from clutch_sim_ros.procs import stop_processes
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
# generous guard for start-up (numba cache load / compile on a loaded 2-core machine); not a speed assertion
START_TIMEOUT_S = 240.0


def node_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               AMENT_PREFIX_PATH=os.environ.get("AMENT_PREFIX_PATH", sys.prefix), PYTHONUNBUFFERED="1")
    env["PYTHONPATH"] = REPO + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


def _fmt(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def spawn(module: str, params: dict[str, Any], domain: int, log_dir: str) -> subprocess.Popen:
    """`python -m clutch_sim_ros.nodes.<module> --ros-args -p k:=v ...`, output to <log_dir>/<module>.log."""
    cmd = [sys.executable, "-m", f"clutch_sim_ros.nodes.{module}", "--ros-args"]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={_fmt(v)}"]
    log = open(os.path.join(log_dir, f"{module}.log"), "w")
    return subprocess.Popen(cmd, cwd=REPO, env=node_env(domain), stdout=log, stderr=subprocess.STDOUT)


def stop(*procs: subprocess.Popen) -> None:
    """SIGINT, then SIGTERM, then SIGKILL: no process outlives the test."""
    stop_processes(procs, ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)))


class Probe:
    """A node in the test process with its own context on the test's ROS domain."""

    def __init__(self, domain: int, name: str = "test_probe"):
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain)
        self.node = Node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, predicate: Callable[[], bool], timeout_s: float, procs: tuple = ()) -> bool:
        t_end = time.monotonic() + timeout_s
        while time.monotonic() < t_end:
            if predicate():
                return True
            for p in procs:
                if p.poll() is not None and p.returncode != 0:
                    raise AssertionError(f"node process exited with {p.returncode}: {p.args}")
            self.executor.spin_once(timeout_sec=0.01)
        return predicate()

    def spin_for(self, seconds: float, step: Callable[[], None] | None = None) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            self.executor.spin_once(timeout_sec=0.001)
            if step is not None:
                step()

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)


def read_log(log_dir: str, module: str) -> str:
    with open(os.path.join(log_dir, f"{module}.log")) as fh:
        return fh.read()
