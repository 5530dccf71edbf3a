"""valve_plant in wall clock, its loop blocked by a callback (stall_injection): the time integrity policy.

catch_up: the physics integrates the stalled time in sub-steps, so the pressure trace, taken with its stamps
(the steps' deadlines on the wall clock), is the offline `Plant.simulate` of the applied-current history on the
same time grid; freeze: the steps are lost, counted and flagged WARN.
"""
from __future__ import annotations

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from clutch_sim_ros import topics
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.nodes._common import COMMAND_QOS, DIAG_QOS, WARN, level_of
from clutch_sim_ros.nodes.plant_node import STALL_TOPIC

from ._nodes_support import START_TIMEOUT_S, Probe, read_log, spawn, stop

DT = 1e-3
STALL_S = 0.2
DEEP = QoSProfile(depth=20000, reliability=ReliabilityPolicy.BEST_EFFORT)
# commands: a step every 0.5 s; each stall starts with a step, in the middle of the pressure transient
SCHEDULE = ((0.0, 0.40, False), (0.5, 0.80, True), (1.0, 0.40, False), (1.5, 0.75, True), (2.0, 0.50, False))


def _plant_values(diags: list[DiagnosticArray]) -> list[tuple[int, str, dict[str, str]]]:
    return [(level_of(s), s.message, {kv.key: kv.value for kv in s.values})
            for d in diags for s in d.status if s.name.endswith("plant")]


def _run(ros_domain, tmp_path, policy: str):
    """Drive the plant with SCHEDULE (commands at ~200 Hz) and its stalls; (pressure, applied, diagnostics)."""
    plant = spawn("plant_node", {"stall_injection": True, "stall_policy": policy, "watchdog_timeout_s": 1.0,
                                 "wait_for_subscribers": 1, "diagnostics_rate_hz": 5.0}, ros_domain, str(tmp_path))
    probe = Probe(ros_domain)
    pressure: list[tuple[int, int, float]] = []  # (source timestamp, header stamp, Pa)
    applied: list[tuple[int, float]] = []        # (source timestamp, A)
    diags: list[DiagnosticArray] = []
    n = probe.node
    n.create_subscription(FluidPressure, topics.PRESSURE, lambda m, info: pressure.append(
        (info["source_timestamp"], m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.fluid_pressure)),
        DEEP)
    n.create_subscription(Float64, topics.CURRENT_APPLIED,
                          lambda m, info: applied.append((info["source_timestamp"], m.data)), DEEP)
    n.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diags.append, DIAG_QOS)
    pub_cmd = n.create_publisher(Float64, topics.CURRENT_CMD, COMMAND_QOS)
    pub_stall = n.create_publisher(Float64, STALL_TOPIC, COMMAND_QOS)
    try:
        assert probe.spin_until(lambda: len(pressure) > 0, START_TIMEOUT_S, (plant,)), read_log(str(tmp_path),
                                                                                              "plant_node")
        for k, (_, current, stall) in enumerate(SCHEDULE):
            pub_cmd.publish(Float64(data=current))
            if stall:
                probe.spin_for(0.02)  # the step is in the loop before the loop blocks
                pub_stall.publish(Float64(data=STALL_S))
            t_next = SCHEDULE[k + 1][0] - SCHEDULE[k][0] if k + 1 < len(SCHEDULE) else 0.5
            ticks = {"n": 0}

            def hold(value=current):
                ticks["n"] += 1
                if ticks["n"] % 5 == 0:
                    pub_cmd.publish(Float64(data=value))
            probe.spin_for(t_next, hold)
        diag_count = len(diags)
        assert probe.spin_until(lambda: len(diags) > diag_count + 1, 30.0), "no /diagnostics after the run"
        stop(plant)
        probe.spin_for(1.0)  # what is still queued
    finally:
        probe.close()
        stop(plant)
    assert plant.returncode == 0, read_log(str(tmp_path), "plant_node")
    return pressure, applied, _plant_values(diags)


def _pair(pressure, applied) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamp ns, pressure, applied current) of each step: the applied current written right after the pressure."""
    pressure = sorted(pressure)
    applied = sorted(applied)
    a_src = np.array([a[0] for a in applied])
    stamps, p, u = [], [], []
    for k, (src, stamp, value) in enumerate(pressure):
        j = int(np.searchsorted(a_src, src))
        nxt = pressure[k + 1][0] if k + 1 < len(pressure) else np.inf
        if j < a_src.size and a_src[j] < nxt:
            stamps.append(stamp)
            p.append(value)
            u.append(applied[j][1])
    return np.array(stamps), np.array(p), np.array(u)


def test_stall_catch_up_keeps_physics_on_the_wall_clock_and_matches_offline_simulation(ros_domain, tmp_path):
    pressure, applied, diags = _run(ros_domain, tmp_path, "catch_up")
    stamps, p, u = _pair(pressure, applied)
    assert stamps.size > 50, f"only {stamps.size} paired samples of {len(pressure)} pressure, {len(applied)} applied"
    # the plant's own account of the injected stalls
    last = diags[-1][2]
    assert int(last["stalls"]) >= 2 and int(last["lost_steps"]) == 0, last
    assert float(last["stall_max_length_s"]) >= 0.9 * STALL_S, last
    assert int(last["catchup_steps"]) >= 2 * int(0.9 * STALL_S / DT), last
    assert float(last["physics_lag_s"]) < DT, last

    # steps between two samples from their stamps; the first sample is t = 0 (published before the first step)
    steps = np.rint(np.diff(stamps - stamps[0]) / (DT * 1e9)).astype(int)
    assert steps.min() >= 1 and steps.max() >= int(0.9 * STALL_S / DT), "a stall shows as a jump of the stamps"
    # applied current per step: each sample's current over all the steps since the previous sample
    k_sample = np.concatenate([[0], np.cumsum(steps)])
    current = np.zeros(k_sample[-1] + 1)
    for k in range(1, k_sample.size):
        current[k_sample[k - 1] + 1: k_sample[k] + 1] = u[k]
    plant = Plant(load_config())
    sim = plant.simulate(Inputs.make(np.arange(current.size) * DT, current, plant.config.params.p_s_nominal))
    err = np.abs(sim.p_clutch[k_sample] - p)
    # the same model, step, inputs and time grid: only rounding (and the rare sample lost exactly at a command
    # change, one step of another current) separate them; 0.02 bar is 1/25 of the smallest command step's
    # pressure change (0.25 A x 19.3 bar/A = 4.8 bar)
    assert err.max() < 2.0e3, f"largest difference {err.max():.0f} Pa at sample {int(err.argmax())}"
    # the check can tell: a plant that took one step per sample (no catch-up) is far off that trace
    one_step = plant.simulate(Inputs.make(np.arange(u.size) * DT, np.concatenate([[0.0], u[1:]]),
                                          plant.config.params.p_s_nominal))
    assert np.abs(one_step.p_clutch - p).max() > 10 * 2.0e3


def test_stall_freeze_loses_the_steps_and_flags_it(ros_domain, tmp_path):
    pressure, applied, diags = _run(ros_domain, tmp_path, "freeze")
    level, message, last = diags[-1]
    assert int(last["stalls"]) >= 2 and int(last["catchup_steps"]) == 0, last
    assert int(last["lost_steps"]) >= 2 * int(0.9 * STALL_S / DT), last
    assert float(last["physics_lag_s"]) >= 2 * 0.9 * STALL_S, last
    assert level == WARN and "behind the wall clock" in message, message
    assert pressure, "the plant kept publishing"


@pytest.mark.parametrize("policy", ["sometimes"])
def test_stall_policy_bad_value_is_one_line_exit_2(ros_domain, policy):
    import subprocess
    import sys

    from ._nodes_support import REPO, node_env

    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros.nodes.plant_node", "--ros-args", "-p",
                          f"stall_policy:={policy}"], cwd=REPO, env=node_env(ros_domain), capture_output=True,
                         text=True, timeout=START_TIMEOUT_S)
    err = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert res.returncode == 2 and len(err) == 1 and "stall_policy" in err[0], res.stderr
