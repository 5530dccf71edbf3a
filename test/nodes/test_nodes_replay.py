"""bench_replay as a process: a log replayed at 10x arrives complete and in order; a bad log is exit 2."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from clutch_sim_ros import topics
from clutch_sim_ros.io.benchlog import write_csv

from ._nodes_support import REPO, START_TIMEOUT_S, Probe, node_env, read_log, spawn, stop

N = 600  # 0.6 s at 1 kHz -> 60 ms at 10x (10 kHz message rate)


def _make_log(path) -> tuple[np.ndarray, np.ndarray]:
    t = np.arange(N) * 1e-3
    current = np.round(0.3 + 0.4 * (np.arange(N) % 200) / 200.0, 3)
    pressure = 1.0e5 + 100.0 * np.arange(N)  # strictly increasing: order and completeness are visible
    write_csv(str(path), {"time_s": t, "current_cmd_A": current, "p_supply_Pa": np.full(N, 1.0e6),
                          "p_clutch_Pa": pressure}, {"test": "replay_ramp", "sample_rate_Hz": "1000"})
    return current, pressure


def test_replay_at_10x_arrives_complete_and_in_order(ros_domain, tmp_path):
    log = tmp_path / "ramp.csv"
    current, pressure = _make_log(log)
    probe = Probe(ros_domain)
    cmds: list[float] = []
    drive: list[float] = []
    ps: list[float] = []
    n = probe.node
    n.create_subscription(Float64, topics.BENCH_CURRENT_CMD, lambda m: cmds.append(m.data),
                          QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
    n.create_subscription(Float64, topics.CURRENT_CMD, lambda m: drive.append(m.data),
                          QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
    n.create_subscription(FluidPressure, topics.BENCH_PRESSURE, lambda m: ps.append(m.fluid_pressure),
                          QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT))
    replay = spawn("replay_node", {"log_path": str(log), "rate": 10.0, "drive_plant": True,
                                   "wait_for_subscribers": 1, "start_delay_s": 0.5}, ros_domain, str(tmp_path))
    try:
        assert probe.spin_until(lambda: replay.poll() is not None, START_TIMEOUT_S), "replay did not finish"
        probe.spin_until(lambda: len(cmds) >= N and len(ps) >= N, 3.0)
    finally:
        probe.close()
        stop(replay)
    assert replay.returncode == 0, read_log(str(tmp_path), "replay_node")
    assert cmds == list(current), f"{len(cmds)} of {N} commands, in order: {cmds == sorted(cmds)}"
    assert drive == list(current)
    assert ps == list(pressure), f"{len(ps)} of {N} pressures"


def test_replay_bad_log_is_one_line_exit_2(ros_domain, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,current_cmd_A,p_clutch_Pa\n0.000,0.1,1000\n0.001,zero,1000\n")
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros.nodes.replay_node", "--ros-args", "-p",
                          f"log_path:={bad}"], cwd=REPO, env=node_env(ros_domain), capture_output=True, text=True,
                         timeout=START_TIMEOUT_S)
    assert res.returncode == 2
    err = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and f"{bad}:3" in err[0] and "current_cmd_A" in err[0], res.stderr
