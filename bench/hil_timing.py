#!/usr/bin/env python3
"""HIL timing benchmark: the wall-clock plant at 1 kHz with the TCU in another process, vs a bare rclpy timer.

    python bench/hil_timing.py                       # 60 s per run: normal scheduling, then SCHED_FIFO 80
    python bench/hil_timing.py --duration 10 --realtime-priority 0     # normal scheduling only

Prints, for the plant loop: achieved rate, period jitter |T - 1 ms| (median, p99, max), deadline misses
(period > 2 ms), step cost (step + publish), and the cross-process command -> pressure latency (median, p99);
and the same jitter figures for a bare rclpy 1 kHz timer (SingleThreadedExecutor) run in the same invocation,
with the p99 ratio. Each pair is run twice: with normal scheduling, and with the real-time set-up of a HIL
rig (`realtime_priority`: SCHED_FIFO for the plant's process, one level lower for the TCU's, and the plant's
level for the bare timer's, so the ratio compares like with like). Loopback DDS only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST).

Late periods (> 2 ms) are split three ways: "host" when the hypervisor's steal counter (/proc/stat) moved in
the same window, "load" when the plant loop's thread was runnable but queued behind other processes for
>= 0.5 ms of it (its run-queue wait, /proc/<pid>/schedstat), and "ours" when neither: the node's own lateness.
`--idle-probe` adds the thread CPU of one publish after the thread slept 0 / 0.1 / 0.8 / 5 ms (what a blocking
wait between ticks costs the next tick in cold caches).

Latency: this process subscribes both the TCU's /clutch/current_cmd and the plant's /clutch/current_applied
(published in the same step as the pressure, right after it); each new command value is matched to the first
plant output that applied it: latency = source_timestamp(applied) - source_timestamp(command), the DDS write
times (system clock, same machine) of the TCU's command and of the plant's output. It includes the transport
TCU -> plant, the wait for the next 1 ms plant tick, the step and the publication. (The plant cannot stamp
this itself: rclpy's EventsExecutor in these wheels fails on subscription callbacks that take MessageInfo.)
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
from clutch_sim_ros.nodes._common import make_realtime
duration, out, priority = float(sys.argv[1]), sys.argv[2], int(sys.argv[3])
rclpy.init()
node = rclpy.create_node("bare_timer")
stamps, cpu = [], []
node.create_timer(0.001, lambda: (stamps.append(time.perf_counter()), cpu.append(time.thread_time())))
ex = SingleThreadedExecutor(); ex.add_node(node)
make_realtime(priority)  # the plant's own real-time set-up, so the comparison is like for like
t_end = time.perf_counter() + duration
while time.perf_counter() < t_end:
    ex.spin_once(timeout_sec=0.01)
np.savez(out, period_s=np.diff(np.array(stamps)), period_cpu_s=np.diff(np.array(cpu)))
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


def steal_ticks() -> float:
    """All CPUs' steal so far in USER_HZ ticks (/proc/stat); 0 where not reported."""
    return cpu_times()[0]


def cpu_times() -> tuple[float, float]:
    """(steal, total) jiffies of all CPUs from /proc/stat: the hypervisor's share of a run (VMs only)."""
    try:
        with open("/proc/stat") as fh:
            vals = [float(v) for v in fh.readline().split()[1:]]
    except OSError:
        return 0.0, 0.0
    return (vals[7] if len(vals) > 7 else 0.0), sum(vals)


def jitter_figures(period: np.ndarray, nominal: float = 1e-3) -> dict[str, float]:
    jit = np.abs(period - nominal)
    return {"rate_hz": 1.0 / period.mean(), "jit_med_us": 1e6 * np.median(jit), "jit_p99_us": 1e6 * np.percentile(jit, 99),
            "jit_max_us": 1e6 * jit.max(), "misses": int(np.sum(period > 2 * nominal)), "n": int(period.size)}


def cpu_figures(cpu_s: np.ndarray, prefix: str) -> dict[str, float]:
    return {f"{prefix}_med_us": 1e6 * float(np.median(cpu_s)),
            f"{prefix}_p99_us": 1e6 * float(np.percentile(cpu_s, 99))}


def run_baseline(duration: float, tmp: str, priority: int = 0) -> dict[str, float]:
    out = os.path.join(tmp, "baseline.npz")
    subprocess.run([sys.executable, "-c", BASELINE, str(duration), out, str(priority)], env=env(), check=True,
                   timeout=duration + 120)
    data = np.load(out)
    return jitter_figures(data["period_s"]) | cpu_figures(data["period_cpu_s"], "period_cpu")


def runqueue_wait_s(pid: int) -> float:
    """Time the process's main thread (the plant loop) has spent runnable but waiting for a CPU so far [s]
    (/proc/<pid>/schedstat, second field); nan where the kernel does not report it."""
    try:
        with open(f"/proc/{pid}/schedstat") as fh:
            return int(fh.read().split()[1]) * 1e-9
    except (OSError, ValueError, IndexError):
        return float("nan")


def growth_in_windows(samples: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """How much a counter sampled as (time, value) rows grew around each window [start, end] (from the last
    sample before the start to the first after the end)."""
    if samples.size == 0:
        return np.zeros(start.size)
    t, v = samples[:, 0], samples[:, 1]
    i0 = np.clip(np.searchsorted(t, start, side="right") - 1, 0, t.size - 1)
    i1 = np.clip(np.searchsorted(t, end, side="left"), 0, t.size - 1)
    return v[i1] - v[i0]


def steal_in_windows(samples: np.ndarray, start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Whether the steal counter moved around each window [start, end] (samples: (time, steal ticks) every
    ~10 ms; the counter's own unit is 10 ms)."""
    return growth_in_windows(samples, start, end) > 0


def run_plant(duration: float, tmp: str, executor: str = "events",
              priority: int = 0) -> tuple[dict[str, float], np.ndarray, np.ndarray]:
    """Plant + TCU for `duration` s: (loop figures, command -> plant output latencies, measured periods)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64, Float64MultiArray

    from clutch_sim_ros import topics
    from clutch_sim_ros.nodes._common import COMMAND_QOS, DIAG_QOS

    timing = os.path.join(tmp, "plant_timing.npz")
    e = env()
    plant = subprocess.Popen([sys.executable, "-m", "clutch_sim_ros.nodes.plant_node", "--ros-args",
                              "-p", f"timing_log_path:={timing}", "-p", "wait_for_subscribers:=1",
                              "-p", "watchdog_timeout_s:=0.05", "-p", f"executor:={executor}",
                              "-p", f"realtime_priority:={max(priority - 1, 0)}"], cwd=REPO, env=e,
                             stdout=open(os.path.join(tmp, "plant.log"), "w"), stderr=subprocess.STDOUT)
    tcu = subprocess.Popen([sys.executable, "-m", "clutch_sim_ros.nodes.controller_node", "--ros-args",
                            "-p", f"realtime_priority:={max(priority - 1, 0)}"], cwd=REPO, env=e,
                           stdout=open(os.path.join(tmp, "tcu.log"), "w"), stderr=subprocess.STDOUT)
    rclpy.init(domain_id=int(e["ROS_DOMAIN_ID"]))
    node = rclpy.create_node("hil_timing_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    cmd_written: dict[float, float] = {}
    probe_latencies: list[float] = []
    probe_cmd_times: list[float] = []
    steal_mono: list[tuple[float, float]] = []  # (CLOCK_MONOTONIC s, steal ticks): the plant's wake times' clock
    steal_wall: list[tuple[float, float]] = []  # (system clock s, steal ticks): the DDS source timestamps' clock
    runq_mono: list[tuple[float, float]] = []  # (CLOCK_MONOTONIC s, plant loop's run-queue wait s)
    last_applied = [None]
    plant_commands = [0]

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.hardware_id == "clutch_sim_ros/plant":
                plant_commands[0] = int(next((kv.value for kv in st.values if kv.key == "commands"), "0"))

    # DDS source timestamps (system clock, set when each message was written): independent of how far this
    # probe lags behind in processing its queues
    def on_cmd(msg: Float64, info) -> None:
        cmd_written.setdefault(msg.data, info["source_timestamp"] * 1e-9)

    def on_applied(msg: Float64, info) -> None:
        v = msg.data
        if v != last_applied[0]:
            last_applied[0] = v
            t_cmd = cmd_written.pop(v, None)
            if t_cmd is not None:
                probe_latencies.append(info["source_timestamp"] * 1e-9 - t_cmd)
                probe_cmd_times.append(t_cmd)

    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, DIAG_QOS)
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Float64, topics.CURRENT_CMD, on_cmd,
                             QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    node.create_subscription(Float64, topics.CURRENT_APPLIED, on_applied, deep)
    shift = node.create_publisher(Float64MultiArray, topics.SHIFT_REQUEST, COMMAND_QOS)
    try:
        t0 = time.monotonic()
        while plant_commands[0] == 0:  # plant + TCU up and in closed loop
            ex.spin_once(timeout_sec=0.05)
            if time.monotonic() - t0 > 240 or plant.poll() is not None or tcu.poll() is not None:
                raise SystemExit("plant/TCU did not come up; see " + tmp)
        t_settle = time.monotonic() + 1.0  # settle discovery before measuring
        while time.monotonic() < t_settle:
            ex.spin_once(timeout_sec=0.01)
        t_start = time.monotonic()
        k = 0
        probe_latencies.clear()
        probe_cmd_times.clear()
        t_steal = 0.0
        while time.monotonic() - t_start < duration:
            if time.monotonic() - t_steal >= 0.01:
                t_steal, ticks = time.monotonic(), steal_ticks()
                steal_mono.append((t_steal, ticks))
                steal_wall.append((time.time(), ticks))
                runq_mono.append((t_steal, runqueue_wait_s(plant.pid)))
            if time.monotonic() - t_start >= 0.5 * k:  # keep the TCU busy: 3 <-> 6 bar every 0.5 s
                shift.publish(Float64MultiArray(data=[3.0e5 if k % 2 == 0 else 6.0e5]))
                k += 1
            ex.spin_once(timeout_sec=0.005)
            if len(cmd_written) > 20000:  # values never applied (superseded in the same tick)
                cmd_written.clear()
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
    period, wake = period[-n:], data["wake_s"][-n:]
    late = period > 2e-3
    host = steal_in_windows(np.array(steal_mono).reshape(-1, 2), wake - period, wake)
    lat = np.asarray(probe_latencies)
    lat_host = steal_in_windows(np.array(steal_wall).reshape(-1, 2), np.asarray(probe_cmd_times),
                                np.asarray(probe_cmd_times) + lat)
    # late with the plant loop runnable but waiting for a CPU (other processes on the cores), not the host
    queued = ~host & (growth_in_windows(np.array(runq_mono).reshape(-1, 2), wake - period, wake) >= 0.5e-3)
    ours = ~host & ~queued
    figures = jitter_figures(period) | {
        "cost_med_us": 1e6 * np.median(cost[-n:]), "cost_p99_us": 1e6 * np.percentile(cost[-n:], 99),
        **cpu_figures(data["tick_cpu_s"][-n:], "tick_cpu"), **cpu_figures(data["period_cpu_s"][-n:], "period_cpu"),
        "late_host": int(np.sum(late & host)), "late_queued": int(np.sum(late & queued)),
        "late_ours": int(np.sum(late & ours)), "periods_no_steal": int((~host).sum()),
        "stalls": int(data["stalls"].shape[0])}
    figures["late_ours_pct"] = 100 * figures["late_ours"] / max(figures["periods_no_steal"], 1)
    figures["late_not_host_pct"] = 100 * (figures["late_ours"] + figures["late_queued"]) / max(
        figures["periods_no_steal"], 1)
    figures["lat_no_steal_p99_us"] = 1e6 * float(np.percentile(lat[~lat_host], 99)) if (~lat_host).any() else np.nan
    figures["lat_no_steal_n"] = int((~lat_host).sum())
    return figures, lat, period


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration", type=float, default=60.0, help="seconds per measurement (default 60)")
    ap.add_argument("--executor", choices=("events", "single"), default="events",
                    help="executor of the plant loop (default: rclpy.experimental.EventsExecutor)")
    ap.add_argument("--idle-probe", action="store_true",
                    help="also print the cost of one publish after the thread slept 0.1 / 0.8 / 5 ms")
    ap.add_argument("--realtime-priority", type=int, default=80, metavar="N",
                    help="also measure both loops under SCHED_FIFO priority N (default 80; 0 = normal only)")
    args = ap.parse_args()
    policies = [0] + ([args.realtime_priority] if args.realtime_priority > 0 else [])
    rows: list[tuple[str, dict[str, float], dict[str, float], np.ndarray]] = []
    with tempfile.TemporaryDirectory(prefix="hil_timing_") as tmp:
        for prio in policies:
            label = f"SCHED_FIFO {prio}" if prio else "normal scheduling"
            print(f"[{label}] bare rclpy 1 kHz timer, {args.duration:g} s ...", flush=True)
            c0 = cpu_times()
            base = run_baseline(args.duration, tmp, prio)
            c1 = cpu_times()
            base["steal_pct"] = 100 * (c1[0] - c0[0]) / max(c1[1] - c0[1], 1.0)
            print(f"[{label}] plant node 1 kHz wall clock ({args.executor} executor) + tcu_controller "
                  f"(separate processes), {args.duration:g} s ...", flush=True)
            c1 = cpu_times()
            plant, lat, _ = run_plant(args.duration, tmp, args.executor, prio)
            c2 = cpu_times()
            plant["steal_pct"] = 100 * (c2[0] - c1[0]) / max(c2[1] - c1[1], 1.0)
            rows.append((label, base, plant, 1e6 * lat))
        idle = idle_probe(tmp) if args.idle_probe else ""
        load = os.getloadavg()
    print(f"\nmachine: {os.cpu_count()} CPUs, load average at the end {load[0]:.2f} / {load[1]:.2f} / {load[2]:.2f} "
          "(1/5/15 min): other processes share the cores")
    print("CPU steal: share of all CPU time the hypervisor gave to other guests during the run (/proc/stat); "
          "a stolen vCPU stalls even a SCHED_FIFO loop")
    for label, base, plant, lat_us in rows:
        print(f"\n== {label} ==")
        print(f"{'':28s} {'rate Hz':>9s} {'jit med us':>11s} {'jit p99 us':>11s} {'jit max us':>11s} {'misses':>8s}"
              f"{'':11s}{'CPU steal':>10s}")
        for name, f in (("bare rclpy timer", base), ("valve_plant loop", plant)):
            print(f"{name:28s} {f['rate_hz']:9.1f} {f['jit_med_us']:11.1f} {f['jit_p99_us']:11.1f} "
                  f"{f['jit_max_us']:11.1f} {f['misses']:5d} ({100 * f['misses'] / max(f['n'], 1):.3f} %)"
                  f"{f['steal_pct']:8.1f} %")
        print(f"p99 jitter ratio plant / bare timer: {plant['jit_p99_us'] / max(base['jit_p99_us'], 1e-9):.2f} "
              "(target <= 2)")
        print(f"plant step cost (step + publishes, wall): median {plant['cost_med_us']:.0f} us, "
              f"p99 {plant['cost_p99_us']:.0f} us")
        print(f"thread CPU per tick: plant step + publishes median {plant['tick_cpu_med_us']:.0f} us, p99 "
              f"{plant['tick_cpu_p99_us']:.0f} us; plant whole period (+ callbacks + precise wait) median "
              f"{plant['period_cpu_med_us']:.0f} us, p99 {plant['period_cpu_p99_us']:.0f} us; bare rclpy timer "
              f"median {base['period_cpu_med_us']:.0f} us, p99 {base['period_cpu_p99_us']:.0f} us "
              "(target: plant tick <= 100 us median, <= 250 us p99)")
        print(f"late periods (> 2 ms): {plant['late_host']} with hypervisor steal in the same window (host), "
              f"{plant['late_queued']} with the plant loop >= 0.5 ms runnable but queued behind other processes "
              f"(load), {plant['late_ours']} with neither (ours) = {plant['late_ours_pct']:.3f} % of the "
              f"{plant['periods_no_steal']} periods without steal (target <= 0.1 %; ours + load "
              f"{plant['late_not_host_pct']:.3f} %); {plant['stalls']} stalls caught up by the plant")
        print(f"command -> plant output latency p99 without steal: {plant['lat_no_steal_p99_us']:.0f} us over "
              f"{plant['lat_no_steal_n']} commands (target <= 1500 us)")
        if lat_us.size:
            print(f"command -> plant output latency: median {np.median(lat_us):.0f} us, p99 "
                  f"{np.percentile(lat_us, 99):.0f} us, max {lat_us.max():.0f} us ({lat_us.size} matched commands; "
                  "target p99 <= 1500 us)")
        else:
            print("command -> plant output latency: no matched commands")
    if idle:
        print("\n" + idle)
    return 0


IDLE_PROBE = r"""
import sys, time, numpy as np, rclpy
from sensor_msgs.msg import FluidPressure
from rclpy.qos import qos_profile_sensor_data
rclpy.init()
node = rclpy.create_node("idle_probe")
pub = node.create_publisher(FluidPressure, "/idle_probe/pressure", qos_profile_sensor_data)  # no subscriber
msg = FluidPressure()
for idle in (0.0, 1e-4, 8e-4, 5e-3):
    cpu = []
    for i in range(1000):
        if idle:
            time.sleep(idle)
        c = time.thread_time_ns(); msg.fluid_pressure = float(i); pub.publish(msg); cpu.append(time.thread_time_ns() - c)
    print(f"{idle * 1e3:g} {np.median(cpu) / 1e3:.1f}")
"""


def idle_probe(tmp: str) -> str:
    """Thread CPU of one FluidPressure publish (no subscriber) right after the thread slept 0 / 0.1 / 0.8 / 5 ms:
    how much a blocking wait costs the next tick through cold caches (on a VM: the vCPU halted meanwhile)."""
    out = subprocess.run([sys.executable, "-c", IDLE_PROBE], env=env(), check=True, capture_output=True,
                         text=True, timeout=120).stdout.split()
    pairs = ", ".join(f"{float(a):g} ms: {float(b):.0f} us" for a, b in zip(out[::2], out[1::2]))
    return f"one publish (thread CPU, median of 1000) after the thread slept {pairs}"


if __name__ == "__main__":
    sys.exit(main())
