#!/usr/bin/env python3
"""CAN bridge throughput and latency on python-can's `virtual` bus (everything in this one process).

    python bench/can_throughput.py [--seconds 3] [--samples 200]

Prints
* sustained frames/s, each direction, with the full receive checks / encoding on the way:
  - CAN -> ROS: valid TCU_ValveCmd frames sent back-to-back into the bridge node (Notifier thread, guard
    condition, E2E checks, std_msgs publish); frames checked per second and CURRENT_CMD messages delivered;
  - ROS -> CAN: BridgeCore encoding + sending VLV_Pressure frames back-to-back, decoded + E2E-checked by the
    TCU transport; frames validated per second;
* nominal cyclic operation at 1 ms and 10 ms: frames/s achieved per direction with the real timers and
  python-can's cyclic sender (target 1000/s resp. 100/s per message);
* ROS -> CAN -> ROS latency (median, p99) at 1 ms and 10 ms cycles: a FluidPressure published on
  /clutch/pressure goes out in the bridge's next VLV_Pressure frame, an echo TCU (CanTcuTransport) puts the
  value into its next cyclic TCU_ValveCmd, the bridge publishes it on /clutch/current_cmd. Two cyclic slots
  are on the path, so the expected median is about one cycle (2 x cycle/2) plus the stack's overhead.

ROS discovery is OFF for this process (all nodes share one participant): nothing leaves it, and other runs on
the same host cannot disturb the figures.
"""
from __future__ import annotations

import argparse
import itertools
import os
import statistics
import sys
import threading
import time

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "OFF"
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import can  # noqa: E402
import rclpy  # noqa: E402
from rclpy.experimental import EventsExecutor as Executor  # noqa: E402  (what can_bridge main() uses)
from rclpy.parameter import Parameter  # noqa: E402
from sensor_msgs.msg import FluidPressure  # noqa: E402
from std_msgs.msg import Float64, Float64MultiArray  # noqa: E402

from clutch_sim_ros import topics  # noqa: E402
from clutch_sim_ros.io.can_codec import MSG_CMD, MSG_PRESSURE, E2ESender, TcuBus  # noqa: E402
from clutch_sim_ros.io.can_tcu import CanTcuTransport  # noqa: E402
from clutch_sim_ros.io.can_transport import CanTransport  # noqa: E402
from clutch_sim_ros.nodes.can_bridge_node import BridgeCore, CanBridgeNode  # noqa: E402

_ch = itertools.count()


def channel() -> str:
    return f"bench-{os.getpid()}-{next(_ch)}"


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, int(round(q / 100.0 * (len(s) - 1))))]


def spin_for(ex, seconds: float) -> None:
    end = time.perf_counter() + seconds
    while time.perf_counter() < end:
        ex.spin_once(timeout_sec=0.001)


def make_bridge(ch: str, **over) -> CanBridgeNode:
    p = {"interface": "virtual", "channel": ch, **over}
    return CanBridgeNode(parameter_overrides=[Parameter(k, value=v) for k, v in p.items()])


def bench_can_to_ros(seconds: float) -> tuple[float, float]:
    ch = channel()
    bridge = make_bridge(ch)
    probe = rclpy.create_node("bench_probe_rx")
    got = [0]
    probe.create_subscription(Float64, topics.CURRENT_CMD, lambda m: got.__setitem__(0, got[0] + 1), 1000)
    ex = Executor()
    ex.add_node(bridge)
    ex.add_node(probe)
    spin_for(ex, 0.3)
    bus = TcuBus()
    tx = can.Bus(interface="virtual", channel=ch)
    sender = E2ESender(bus, MSG_CMD)
    fid = bus.frame_id(MSG_CMD)
    stop = threading.Event()
    sent = [0]

    def blast() -> None:
        while not stop.is_set():
            for _ in range(50):
                tx.send(can.Message(arbitration_id=fid, is_extended_id=False,
                                    data=sender.frame({"VC_CurrentSetpoint": 0.5, "VC_DriverEnable": 1,
                                                       "VC_DriverMode": 1})))
            sent[0] += 50
            # keep the producer just ahead of the consumer (an unbounded queue would measure the producer)
            while sent[0] - bridge.core.commands_accepted - bridge.core.receiver.dropped_total > 2000 and \
                    not stop.is_set():
                time.sleep(0.0005)

    th = threading.Thread(target=blast, daemon=True)
    c0, g0 = bridge.core.commands_accepted, got[0]
    t0 = time.perf_counter()
    th.start()
    spin_for(ex, seconds)
    dt = time.perf_counter() - t0
    stop.set()
    th.join()
    checked = (bridge.core.commands_accepted - c0) / dt
    delivered = (got[0] - g0) / dt
    drops = bridge.core.receiver.dropped_total
    tx.shutdown()
    bridge.destroy_node()
    probe.destroy_node()
    ex.shutdown()
    print(f"  CAN->ROS sustained: {checked:8.0f} command frames/s checked+accepted "
          f"({delivered:.0f} CURRENT_CMD msgs/s received by a subscriber), drops {drops}")
    return checked, delivered


def bench_ros_to_can(seconds: float) -> float:
    ch = channel()
    bus = TcuBus()
    core = BridgeCore(bus, tx_cycles_s={MSG_PRESSURE: 1e-4})
    tp = CanTransport("virtual", ch, use_notifier=False)
    tcu = CanTcuTransport("virtual", ch, 500000, False, 0.01, periodic=False)
    core.set_pressure("p_clutch", 5e5, 0.0)
    core.set_pressure("p_reduced", 5e5, 0.0)
    core.set_pressure("p_supply", 1e6, 0.0)
    n = 0
    t0 = time.perf_counter()
    t = 0.0
    while time.perf_counter() - t0 < seconds:
        for _ in range(100):
            t += 1e-4
            core.set_pressure("p_clutch", 5e5, t)
            for msg in core.due_frames(t):
                tp.send(msg)
        tcu.poll()
    tcu.poll()
    dt = time.perf_counter() - t0
    n = tcu.receiver.accepted
    rate = n / dt
    print(f"  ROS->CAN sustained: {rate:8.0f} plant frames/s encoded+sent+validated at the TCU "
          f"(drops {tcu.receiver.dropped_total})")
    tcu.close()
    tp.close()
    return rate


def bench_cyclic(cycle_s: float, seconds: float) -> None:
    ch = channel()
    bridge = make_bridge(ch, cmd_cycle_s=cycle_s, pressure_cycle_s=cycle_s)
    probe = rclpy.create_node("bench_probe_cyc")
    pubs = [probe.create_publisher(FluidPressure, t, 10) for t in
            (topics.PRESSURE, topics.REDUCED_PRESSURE, topics.SUPPLY_PRESSURE)]
    pub_state = probe.create_publisher(Float64MultiArray, topics.STATE, 10)
    probe.create_timer(0.001, lambda: ([p.publish(FluidPressure(fluid_pressure=5e5)) for p in pubs],
                                       pub_state.publish(Float64MultiArray(data=[0.0] * 5))))
    ex = Executor()
    ex.add_node(bridge)
    ex.add_node(probe)
    tcu = CanTcuTransport("virtual", ch, 500000, False, cycle_s)
    tcu.send_current(0.5)
    spin_for(ex, 0.5)
    c0, p0 = bridge.core.commands_accepted, bridge.core.tx_sent[MSG_PRESSURE]
    tcu.poll()
    a0 = tcu.receiver.accepted
    t0 = time.perf_counter()
    end = t0 + seconds
    while time.perf_counter() < end:
        ex.spin_once(timeout_sec=0.001)
        tcu.poll()
    dt = time.perf_counter() - t0
    cmd_rate = (bridge.core.commands_accepted - c0) / dt
    prs_rate = (bridge.core.tx_sent[MSG_PRESSURE] - p0) / dt
    tcu_rx = (tcu.receiver.accepted - a0) / dt
    print(f"  cycle {cycle_s * 1e3:4g} ms: TCU->bridge {cmd_rate:7.1f} cmd frames/s (nominal {1 / cycle_s:.0f}), "
          f"bridge->TCU {prs_rate:7.1f} VLV_Pressure frames/s (nominal {1 / cycle_s:.0f}), "
          f"TCU validated {tcu_rx:7.1f} frames/s all messages; timeouts {bridge.core.timeout_count}, "
          f"tx overruns {bridge.core.tx_overruns}, drops bridge {bridge.core.receiver.dropped_total} "
          f"TCU {tcu.receiver.dropped_total}")
    tcu.close()
    bridge.destroy_node()
    probe.destroy_node()
    ex.shutdown()


def bench_latency(cycle_s: float, samples: int) -> tuple[float, float]:
    ch = channel()
    bridge = make_bridge(ch, cmd_cycle_s=cycle_s, pressure_cycle_s=cycle_s, cmd_timeout_cycles=50)
    probe = rclpy.create_node("bench_probe_lat")
    pubs = {t: probe.create_publisher(FluidPressure, t, 10) for t in
            (topics.PRESSURE, topics.REDUCED_PRESSURE, topics.SUPPLY_PRESSURE)}
    sent_at: dict[int, float] = {}
    lat: list[float] = []

    def on_cmd(msg: Float64) -> None:
        seq = int(round(msg.data * 1000.0))
        t_sent = sent_at.pop(seq, None)
        if t_sent is not None:
            lat.append(time.perf_counter() - t_sent)

    probe.create_subscription(Float64, topics.CURRENT_CMD, on_cmd, 100)
    ex = Executor()
    ex.add_node(bridge)
    ex.add_node(probe)
    tcu = CanTcuTransport("virtual", ch, 500000, False, cycle_s)
    tcu.send_current(0.0)
    stop = threading.Event()

    def echo() -> None:  # the TCU: answer each new pressure with current = pressure / (1000 Pa) mA
        last = None
        while not stop.is_set():
            fb = tcu.poll()
            if fb is not None and fb["p_clutch_Pa"] != last:
                last = fb["p_clutch_Pa"]
                tcu.send_current(round(last / 1000.0) / 1000.0)
            time.sleep(0.0002)

    th = threading.Thread(target=echo, daemon=True)
    th.start()
    spin_for(ex, 0.5)
    gap = max(4 * cycle_s, 0.01)
    for k in range(samples):
        seq = 1 + k % 2000
        for topic, pub in pubs.items():
            msg = FluidPressure()
            msg.header.stamp = bridge.get_clock().now().to_msg()
            msg.fluid_pressure = seq * 1000.0 if topic == topics.PRESSURE else 1e6
            if topic == topics.PRESSURE:
                sent_at[seq] = time.perf_counter()
            pub.publish(msg)
        spin_for(ex, gap)
    spin_for(ex, 0.1)
    stop.set()
    th.join()
    tcu.close()
    bridge.destroy_node()
    probe.destroy_node()
    ex.shutdown()
    med, p99 = statistics.median(lat) * 1e3, pct(lat, 99) * 1e3
    print(f"  cycle {cycle_s * 1e3:4g} ms: ROS->CAN->ROS latency median {med:6.2f} ms, p99 {p99:6.2f} ms, "
          f"max {max(lat) * 1e3:6.2f} ms ({len(lat)}/{samples} samples answered; a missing one was superseded "
          f"by the next sample before the TCU's next slot)")
    return med, p99


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seconds", type=float, default=3.0, help="duration of each throughput run [s]")
    ap.add_argument("--samples", type=int, default=200, help="latency samples per cycle time")
    args = ap.parse_args()
    rclpy.init()
    try:
        print(f"python-can {can.__version__}, virtual bus, one process, {os.cpu_count()} CPUs, "
              f"load average {os.getloadavg()[0]:.1f}")
        print("sustained throughput (back-to-back):")
        bench_can_to_ros(args.seconds)
        bench_ros_to_can(args.seconds)
        print("nominal cyclic operation (real timers, python-can cyclic sender):")
        for cyc in (0.001, 0.010):
            bench_cyclic(cyc, args.seconds)
        print("latency:")
        for cyc in (0.001, 0.010):
            bench_latency(cyc, args.samples)
    finally:
        rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
