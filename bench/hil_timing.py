#!/usr/bin/env python3
"""HIL timing benchmark: the wall-clock plant at 1 kHz with the TCU in another process, vs a bare rclpy timer.

    python bench/hil_timing.py               # 60 s each (baseline, then plant + TCU)
    python bench/hil_timing.py --duration 10

Prints, for the plant loop: achieved rate, period jitter |T - 1 ms| (median, p99, max), deadline misses
(period > 2 ms), step cost (step + publish), and the command -> plant-output latency across processes
(median, p99); and the same jitter figures for a bare rclpy 1 kHz timer (SingleThreadedExecutor) run in the
same invocation, with the p99 ratio. Loopback DDS only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).

Latency: this process subscribes both the TCU's /clutch/current_cmd and the plant's /clutch/current_applied
(published in the same step as, right after, the pressure); each new command value is matched to the first
plant output that applied it: latency = source_timestamp(applied) - source_timestamp(command), the DDS write
times (system clock, same machine) of the TCU's command and of the plant output. It includes the transport
TCU -> plant, the wait for the next 1 ms plant tick, the step and the publication.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
from clutch_sim_ros.procs import stop_processes  # noqa: E402

BASELINE = r"""
import sys, time, numpy as np, rclpy
from rclpy.executors import SingleThreadedExecutor
duration, out = float(sys.argv[1]), sys.argv[2]
rclpy.init()
node = rclpy.create_node("bare_timer")
stamps = []
node.create_timer(0.001, lambda: stamps.append(time.perf_counter()))
ex = SingleThreadedExecutor(); ex.add_node(node)
t_end = time.perf_counter() + duration
while time.perf_counter() < t_end:
    ex.spin_once(timeout_sec=0.01)
np.savez(out, period_s=np.diff(np.array(stamps)))
"""


def env() -> dict[str, str]:
    e = dict(os.environ)
    e.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    e["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    e.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    e.setdefault("ROS_DOMAIN_ID", "97")
    e["PYTHONPATH"] = REPO + (os.pathsep + e["PYTHONPATH"] if e.get("PYTHONPATH") else "")
    return e


def stop(*procs: subprocess.Popen) -> None:
    stop_processes(procs)


def jitter_figures(period: np.ndarray, nominal: float = 1e-3) -> dict[str, float]:
    jit = np.abs(period - nominal)
    return {"rate_hz": 1.0 / period.mean(), "jit_med_us": 1e6 * np.median(jit), "jit_p99_us": 1e6 * np.percentile(jit, 99),
            "jit_max_us": 1e6 * jit.max(), "misses": int(np.sum(period > 2 * nominal)), "n": int(period.size)}


def run_baseline(duration: float, tmp: str) -> dict[str, float]:
    out = os.path.join(tmp, "baseline.npz")
    subprocess.run([sys.executable, "-c", BASELINE, str(duration), out], env=env(), check=True,
                   timeout=duration + 120)
    return jitter_figures(np.load(out)["period_s"])


def run_plant(duration: float, tmp: str, executor: str = "events") -> tuple[dict[str, float], np.ndarray, np.ndarray]:
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64, Float64MultiArray

    from clutch_sim_ros import topics
    from clutch_sim_ros.nodes._common import COMMAND_QOS

    timing = os.path.join(tmp, "plant_timing.npz")
    e = env()
    plant = subprocess.Popen([sys.executable, "-m", "clutch_sim_ros.nodes.plant_node", "--ros-args",
                              "-p", f"timing_log_path:={timing}", "-p", "wait_for_subscribers:=1",
                              "-p", "watchdog_timeout_s:=0.05", "-p", f"executor:={executor}"], cwd=REPO, env=e,
                             stdout=open(os.path.join(tmp, "plant.log"), "w"), stderr=subprocess.STDOUT)
    tcu = subprocess.Popen([sys.executable, "-m", "clutch_sim_ros.nodes.controller_node"], cwd=REPO, env=e,
                           stdout=open(os.path.join(tmp, "tcu.log"), "w"), stderr=subprocess.STDOUT)
    rclpy.init(domain_id=int(e["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("hil_timing_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    cmd_arrival: dict[float, float] = {}
    latencies: list[float] = []
    last_applied = [None]

    # DDS source timestamps (system clock, set when each message was written): independent of how far this
    # probe lags behind in processing its queues
    def on_cmd(msg: Float64, info) -> None:
        cmd_arrival.setdefault(msg.data, info["source_timestamp"] * 1e-9)

    def on_applied(msg: Float64, info) -> None:
        v = msg.data
        if v != last_applied[0]:
            last_applied[0] = v
            t_cmd = cmd_arrival.pop(v, None)
            if t_cmd is not None:
                latencies.append(info["source_timestamp"] * 1e-9 - t_cmd)

    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Float64, topics.CURRENT_CMD, on_cmd, QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    node.create_subscription(Float64, topics.CURRENT_APPLIED, on_applied, deep)
    shift = node.create_publisher(Float64MultiArray, topics.SHIFT_REQUEST, COMMAND_QOS)
    try:
        t0 = time.monotonic()
        while last_applied[0] is None or not cmd_arrival:  # plant + TCU up and matched
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - t0 > 240 or plant.poll() is not None or tcu.poll() is not None:
                raise SystemExit("plant/TCU did not come up; see " + tmp)
        t_settle = time.monotonic() + 1.0  # settle discovery before measuring
        while time.monotonic() < t_settle:
            ex.spin_once(timeout_sec=0.01)
        t_start = time.monotonic()
        k = 0
        latencies.clear()
        while time.monotonic() - t_start < duration:
            if time.monotonic() - t_start >= 0.5 * k:  # keep the TCU busy: 3 <-> 6 bar every 0.5 s
                shift.publish(Float64MultiArray(data=[3.0e5 if k % 2 == 0 else 6.0e5]))
                k += 1
            ex.spin_once(timeout_sec=0.005)
            if len(cmd_arrival) > 20000:  # values never applied (superseded in the same tick)
                cmd_arrival.clear()
    finally:
        stop(tcu, plant)
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown()
    if not os.path.isfile(timing):
        raise SystemExit("plant wrote no timing log:\n" + open(os.path.join(tmp, "plant.log")).read()[-3000:])
    data = np.load(timing)
    period, cost = data["period_s"], data["step_cost_s"]
    # only the measured window: the periods of the last `duration` seconds of the run
    from_end = np.cumsum(period[::-1])
    n = max(int(np.searchsorted(from_end, duration, side="right")), 1)
    return jitter_figures(period[-n:]) | {"cost_med_us": 1e6 * np.median(cost[-n:]),
                                           "cost_p99_us": 1e6 * np.percentile(cost[-n:], 99)}, \
        np.asarray(latencies), period[-n:]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per measurement (default 60)")
    ap.add_argument("--executor", choices=("events", "single"), default="events",
                    help="executor of the plant loop (default: rclpy.experimental.EventsExecutor)")
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="hil_timing_") as tmp:
        print(f"bare rclpy 1 kHz timer, {args.duration:g} s ...", flush=True)
        base = run_baseline(args.duration, tmp)
        print(f"plant node 1 kHz wall clock ({args.executor} executor) + tcu_controller (separate processes), "
              f"{args.duration:g} s ...", flush=True)
        plant, lat, _ = run_plant(args.duration, tmp, args.executor)
        load = os.getloadavg()
    lat_us = 1e6 * lat
    print(f"\nmachine: {os.cpu_count()} CPUs, load average at the end {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} "
          "(1/5/15 min): other processes share the cores")
    print(f"{'':28s} {'rate Hz':>9s} {'jit med us':>11s} {'jit p99 us':>11s} {'jit max us':>11s} {'misses':>8s}")
    for name, f in (("bare rclpy timer", base), ("valve_plant loop", plant)):
        print(f"{name:28s} {f['rate_hz']:9.1f} {f['jit_med_us']:11.1f} {f['jit_p99_us']:11.1f} {f['jit_max_us']:11.1f} "
              f"{f['misses']:5d} ({100 * f['misses'] / max(f['n'], 1):.3f} %)")
    print(f"p99 jitter ratio plant / bare timer: {plant['jit_p99_us'] / max(base['jit_p99_us'], 1e-9):.2f} (target <= 2)")
    print(f"plant step cost (step + 5 publishes): median {plant['cost_med_us']:.0f} us, p99 {plant['cost_p99_us']:.0f} us")
    if lat_us.size:
        print(f"command -> plant output latency: median {np.median(lat_us):.0f} us, p99 {np.percentile(lat_us, 99):.0f} us "
              f"({lat_us.size} matched commands; target p99 <= 1500 us)")
    else:
        print("command -> plant output latency: no matched commands")
    return 0


if __name__ == "__main__":
    sys.exit(main())
