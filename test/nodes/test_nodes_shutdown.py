"""Every node as its own process, with the executor it ships with: up on ROS, then SIGINT or SIGTERM -> exit 0,
no traceback."""
from __future__ import annotations

import os
import signal

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from clutch_sim_ros import topics
from clutch_sim_ros.nodes._common import DIAG_QOS

from ._nodes_support import REPO, START_TIMEOUT_S, Probe, read_log, spawn, stop

LOG = os.path.join(REPO, "bags", "step_630mA_10bar.csv")
LATEST = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)

# node -> (module, parameters, what the test process must see before it sends the signal)
NODES = {
    "valve_plant wall clock": ("plant_node", {}, ("diagnostics", "plant")),
    "valve_plant sim time": ("plant_node", {"use_sim_time": True}, ("topic", topics.PRESSURE)),
    "tcu_controller": ("controller_node", {}, ("diagnostics", "tcu")),
    "bench_replay": ("replay_node", {"log_path": LOG, "loop": True}, ("topic", topics.BENCH_CURRENT_CMD)),
    "can_bridge": ("can_bridge_node", {"interface": "virtual", "channel": "shutdown-test"},
                   ("diagnostics", "CAN bridge")),
    "recorder": ("recorder_node", {"topics": "['/clutch/pressure']"}, ("node", "recorder")),
}


def _wait_until_up(probe: Probe, proc, kind: str, what: str) -> bool:
    seen: list = []
    if kind == "diagnostics":
        probe.node.create_subscription(
            DiagnosticArray, topics.DIAGNOSTICS,
            lambda m: seen.extend(s for s in m.status if s.name.endswith(what)), DIAG_QOS)
    elif kind == "topic":
        msg_type = FluidPressure if what == topics.PRESSURE else Float64
        probe.node.create_subscription(msg_type, what, seen.append, LATEST)
    else:
        return probe.spin_until(lambda: what in probe.node.get_node_names(), START_TIMEOUT_S, (proc,))
    return probe.spin_until(lambda: bool(seen), START_TIMEOUT_S, (proc,))


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
@pytest.mark.parametrize("name", list(NODES))
def test_node_stops_cleanly_on_signal(ros_domain, tmp_path, name, sig):
    module, params, (kind, what) = NODES[name]
    if module == "recorder_node":
        params = {**params, "out": str(tmp_path / "rec.mcap")}
    proc = spawn(module, params, ros_domain, str(tmp_path))
    probe = Probe(ros_domain)
    try:
        assert _wait_until_up(probe, proc, kind, what), read_log(str(tmp_path), module)
        proc.send_signal(sig)
        proc.wait(timeout=60)
    finally:
        probe.close()
        stop(proc)
    log = read_log(str(tmp_path), module)
    assert proc.returncode == 0, log
    assert "Traceback" not in log and "Error" not in log.replace("ERROR", ""), log
