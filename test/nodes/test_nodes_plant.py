"""valve_plant as its own process over real DDS: topic rates and values, the command watchdog, bad input."""
from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64, Float64MultiArray

from clutch_sim_ros import topics
from clutch_sim_ros.nodes._common import COMMAND_QOS, DIAG_QOS, ERROR, WARN, level_of

from ._nodes_support import REPO, START_TIMEOUT_S, Probe, node_env, read_log, spawn, stop

BEST_EFFORT_DEEP = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
# latest-value topics: a shallow queue so the probe never lags behind the 1 kHz stream
LATEST = QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT)


def _plant_diags(diags: list[DiagnosticArray]) -> list:
    return [d.status[0] for d in diags if d.status and d.status[0].name.endswith("plant")]


def test_plant_wall_clock_topics_rates_values_and_watchdog(ros_domain, tmp_path):
    """1 kHz wall clock at 630 mA: §5 a steady pressure, units/frames, state layout; then the watchdog."""
    plant = spawn("plant_node", {"watchdog_timeout_s": 0.05, "diagnostics_rate_hz": 5.0}, ros_domain, str(tmp_path))
    probe = Probe(ros_domain)
    p_msgs: list[FluidPressure] = []
    pr_msgs: list[FluidPressure] = []
    ps_msgs: list[FluidPressure] = []
    states: list[list[float]] = []
    applied: list[float] = []
    diags: list[DiagnosticArray] = []
    n = probe.node
    n.create_subscription(FluidPressure, topics.PRESSURE, p_msgs.append, BEST_EFFORT_DEEP)
    n.create_subscription(FluidPressure, topics.REDUCED_PRESSURE, pr_msgs.append, LATEST)
    n.create_subscription(FluidPressure, topics.SUPPLY_PRESSURE, ps_msgs.append, LATEST)
    n.create_subscription(Float64MultiArray, topics.STATE, lambda m: states.append(list(m.data)), LATEST)
    n.create_subscription(Float64, topics.CURRENT_APPLIED, lambda m: applied.append(m.data), LATEST)
    n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diags.append, DIAG_QOS)
    pub = n.create_publisher(Float64, topics.CURRENT_CMD, COMMAND_QOS)
    ticks = {"n": 0}

    def command(value: float):
        def _send():
            ticks["n"] += 1
            if ticks["n"] % 5 == 0:  # ≈ 200 Hz commands
                pub.publish(Float64(data=value))
        return _send

    try:
        assert probe.spin_until(lambda: len(p_msgs) > 10, START_TIMEOUT_S, (plant,)), read_log(str(tmp_path), "plant_node")
        # before any command: safe state and a WARN saying so
        assert probe.spin_until(lambda: any(level_of(s) == WARN for s in _plant_diags(diags)), 10.0)
        probe.spin_for(1.5, command(0.63))
        assert applied[-1] == pytest.approx(0.63)
        # rate from the header stamps of the last second's clutch-pressure messages
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for m in p_msgs])
        recent = stamps[stamps > stamps[-1] - 1.0]
        rate = (recent.size - 1) / (recent[-1] - recent[0])
        # a live stream, not a timing target: the achieved 1 kHz figure belongs to bench/hil_timing.py
        # (CI shares both cores with the other tests; the plant slows, it must not stall or race ahead)
        assert 100.0 < rate < 1100.0, f"clutch pressure rate {rate:.0f} Hz"
        assert np.all(np.diff(stamps) > 0), "stamps must increase"
        last = p_msgs[-1]
        assert last.header.frame_id == "clutch" and last.variance == 0.0
        assert 4.5e5 < last.fluid_pressure < 5.5e5, f"630 mA at 10 bar: {last.fluid_pressure / 1e5:.3f} bar (§5 a)"
        assert 0.0 < pr_msgs[-1].fluid_pressure < 1.1e6
        assert ps_msgs[-1].fluid_pressure == pytest.approx(1.0e6)
        assert len(states[-1]) == len(topics.STATE_FIELDS)
        state = dict(zip(topics.STATE_FIELDS, states[-1]))
        assert abs(state["x_spool_m"]) <= 1.05e-3 and state["x_piston_m"] > 2.0e-3 - 1e-9
        assert state["current_A"] == pytest.approx(0.63, abs=0.01)

        # stop commanding: the watchdog puts the plant in the safe state and reports ERROR
        n_diag = len(diags)
        assert probe.spin_until(lambda: any(level_of(s) == ERROR and "watchdog" in s.message
                                            for s in _plant_diags(diags[n_diag:])), 5.0)
        assert probe.spin_until(lambda: applied[-1] == 0.0, 5.0), "safe state: 0 A applied"
        assert probe.spin_until(lambda: states and abs(states[-1][3]) < 0.01, 5.0), "coil current decays to 0 A"
        assert probe.spin_until(lambda: p_msgs[-1].fluid_pressure < 4.0e5, 5.0), "pressure falls in the safe state"
        # commands return: recovery to OK and the commanded current
        n_diag = len(diags)
        probe.spin_for(0.5, command(0.63))
        assert probe.spin_until(lambda: applied[-1] == pytest.approx(0.63), 5.0)
        def recovered() -> bool:
            return any(level_of(s) != ERROR and {kv.key: kv.value for kv in s.values}["watchdog_tripped"] == "False"
                       for s in _plant_diags(diags[n_diag:]))
        assert probe.spin_until(recovered, 5.0), "watchdog recovery reported (OK, or WARN for deadline misses)"
        assert plant.poll() is None
    finally:
        probe.close()
        stop(plant)
    assert plant.returncode == 0, read_log(str(tmp_path), "plant_node")


@pytest.mark.parametrize("args, needle", [
    (["-p", "config_path:=/nonexistent/model.yaml"], "/nonexistent/model.yaml"),
    (["-p", "no_such_parameter:=1.0"], "no_such_parameter"),
    (["-p", "watchdog_timeout_s:=-1.0"], "watchdog_timeout_s"),
])
def test_plant_bad_parameters_are_one_line_exit_2(ros_domain, args, needle):
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros.nodes.plant_node", "--ros-args", *args], cwd=REPO,
                         env=node_env(ros_domain), capture_output=True, text=True, timeout=START_TIMEOUT_S)
    assert res.returncode == 2, res.stderr
    err = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and needle in err[0] and "Traceback" not in res.stderr, res.stderr


def test_plant_realtime_setup_applies_fifo_to_every_thread(ros_domain, tmp_path):
    """realtime_priority: SCHED_FIFO on all the plant's threads (DDS readers too), pinned CPUs, still running."""
    import os

    try:  # the same privilege the node needs; without it the node must warn and carry on (checked below)
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        os.sched_setscheduler(0, os.SCHED_OTHER, os.sched_param(0))
        allowed = True
    except PermissionError:
        allowed = False
    cpu = min(os.sched_getaffinity(0))
    plant = spawn("plant_node", {"realtime_priority": 10, "cpu_affinity": [cpu]}, ros_domain, str(tmp_path))
    probe = Probe(ros_domain)
    p_msgs: list[FluidPressure] = []
    probe.node.create_subscription(FluidPressure, topics.PRESSURE, p_msgs.append, LATEST)
    try:
        assert probe.spin_until(lambda: len(p_msgs) > 10, START_TIMEOUT_S, (plant,)), read_log(str(tmp_path), "plant_node")
        log = read_log(str(tmp_path), "plant_node")
        if not allowed:
            assert "real-time set-up refused" in log, log
            return
        assert "SCHED_FIFO priority 10" in log, log
        tids = [int(t) for t in os.listdir(f"/proc/{plant.pid}/task")]
        policies = {tid: os.sched_getscheduler(tid) for tid in tids}
        assert len(tids) > 1 and all(p == os.SCHED_FIFO for p in policies.values()), policies
        assert os.sched_getparam(plant.pid).sched_priority == 10
        assert os.sched_getaffinity(plant.pid) == {cpu}
        n = len(p_msgs)
        probe.spin_for(0.5)
        assert len(p_msgs) > n, "the loop keeps publishing under SCHED_FIFO"
    finally:
        probe.close()
        stop(plant)
    assert plant.returncode == 0, read_log(str(tmp_path), "plant_node")
