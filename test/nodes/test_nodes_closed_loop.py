"""TCU + plant in sim time, separate processes: a shift reaches its target, and the loop is deterministic."""
from __future__ import annotations

import numpy as np
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure

from clutch_sim_ros import topics

from ._nodes_support import START_TIMEOUT_S, Probe, read_log, spawn, stop

TARGET_PA = 5.0e5
SHIFT_AT_S = 0.1          # after the first sample (t = 0)
SIM_DURATION_S = 1.0
TOLERANCE = 0.02          # ±2 % of target ...
SETTLED_BY_S = 0.6        # ... from this sim time on (fill ≈ 0.1 s, hold 0.08 s, ramp 0.1 s, settle)


def _run_shift(domain: int, log_dir: str) -> dict[int, float]:
    """One closed-loop run; returns {stamp_ns: p_clutch_Pa} as seen by a subscriber in this process."""
    probe = Probe(domain)
    trace: dict[int, float] = {}

    def on_p(msg: FluidPressure) -> None:
        trace[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = msg.fluid_pressure

    probe.node.create_subscription(FluidPressure, topics.PRESSURE, on_p,
                                   QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT))
    sim = {"use_sim_time": True}
    plant = spawn("plant_node", {**sim, "lockstep": True, "duration_s": SIM_DURATION_S,
                                        "wait_for_subscribers": 2}, domain, log_dir)
    tcu = spawn("controller_node", {**sim, "auto_shift_target_Pa": TARGET_PA, "auto_shift_delay_s": SHIFT_AT_S},
                domain, log_dir)
    try:
        done = probe.spin_until(lambda: plant.poll() is not None, START_TIMEOUT_S, (plant, tcu))
        assert done, "plant did not finish its sim-time run:\n" + read_log(log_dir, "plant_node")
        probe.spin_for(0.5)
    finally:
        probe.close()
        stop(tcu, plant)
    assert plant.returncode == 0, read_log(log_dir, "plant_node")
    return trace


def test_closed_loop_shift_reaches_target_and_runs_are_identical(ros_domain, tmp_path):
    run_a = _run_shift(ros_domain, str(tmp_path / "a") if (tmp_path / "a").mkdir() is None else "")
    run_b = _run_shift(ros_domain, str(tmp_path / "b") if (tmp_path / "b").mkdir() is None else "")
    n_steps = int(round(SIM_DURATION_S * 1000))
    for run in (run_a, run_b):
        assert len(run) > 0.8 * n_steps, f"only {len(run)} of {n_steps + 1} samples seen"
        t = np.array(sorted(run)) * 1e-9
        p = np.array([run[k] for k in sorted(run)])
        # the plant exits 0 only once duration_s of plant time is done; the probe is best-effort and may miss
        # any sample, the last ones included, so only ask that it saw the run's end
        assert t[-1] >= SIM_DURATION_S - 0.05, f"probe saw samples only up to {t[-1]:.3f} s"
        late = p[t >= SETTLED_BY_S]
        assert late.size > 100
        assert np.all(np.abs(late - TARGET_PA) <= TOLERANCE * TARGET_PA), \
            f"after {SETTLED_BY_S} s: {late.min() / 1e5:.3f}..{late.max() / 1e5:.3f} bar, target {TARGET_PA / 1e5} bar"
        assert np.all(p[t < SHIFT_AT_S] < 0.1e5), "clutch stays empty before the shift"
    common = sorted(set(run_a) & set(run_b))
    assert len(common) > 0.8 * n_steps
    diff = [(k * 1e-9, run_a[k], run_b[k]) for k in common if run_a[k] != run_b[k]]
    assert not diff, f"{len(diff)} samples differ between two identical runs, first: {diff[0]}"
