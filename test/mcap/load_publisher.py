"""Load publisher for the recorder tests (run as a separate process): N FluidPressure topics at RATE Hz
plus /diagnostics-type messages at 10 Hz, reliable QoS (depth 5000) so every message can be accounted for.

Waits until every publisher sees a subscription, publishes exactly SECONDS*RATE messages per topic on a
fixed time grid, waits until the subscribers acknowledged everything, then prints one JSON line
{"topic": published_count, ...} and exits.
"""
from __future__ import annotations

import argparse
import json
import sys
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import FluidPressure


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--prefix", required=True)
    ap.add_argument("--topics", type=int, default=4)
    ap.add_argument("--rate", type=float, default=1000.0)
    ap.add_argument("--seconds", type=float, default=3.0)
    ap.add_argument("--wait-subs", type=float, default=30.0, help="max wait for subscribers [s]")
    ap.add_argument("--hold", type=float, default=0.0, help="keep publishing forever after the count (for kill tests)")
    a = ap.parse_args(argv)
    rclpy.init()
    node = rclpy.create_node("load_publisher")
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)
    names = [f"{a.prefix}/p{k}" for k in range(a.topics)]
    pubs = [node.create_publisher(FluidPressure, n, qos) for n in names]
    diag_name = f"{a.prefix}/diagnostics"
    diag = node.create_publisher(DiagnosticArray, diag_name, qos)
    t_wait = time.monotonic()
    while any(p.get_subscription_count() < 1 for p in pubs + [diag]):
        if time.monotonic() - t_wait > a.wait_subs:
            print(json.dumps({"error": "no subscriber"}), flush=True)
            return 3
        time.sleep(0.02)
    time.sleep(0.2)  # let the match settle on both sides
    n = int(round(a.seconds * a.rate))
    counts = {name: 0 for name in names + [diag_name]}
    msg = FluidPressure()
    t0 = time.monotonic()
    k = 0
    while k < n or a.hold:
        target = t0 + k / a.rate
        delay = target - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        now = time.time_ns()
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(now, 1_000_000_000)
        msg.fluid_pressure = 1e6 + k
        for name, p in zip(names, pubs):
            p.publish(msg)
            counts[name] += 1
        if k % int(a.rate / 10) == 0:
            d = DiagnosticArray()
            d.header.stamp = msg.header.stamp
            d.status = [DiagnosticStatus(level=DiagnosticStatus.OK, name="load_publisher", message=f"tick {k}")]
            diag.publish(d)
            counts[diag_name] += 1
        k += 1
        if k == n:
            print(json.dumps({"published_until_now": counts}), flush=True) if a.hold else None
    for p in pubs + [diag]:
        p.wait_for_all_acked(rclpy.duration.Duration(seconds=20))
    print(json.dumps(counts), flush=True)
    node.destroy_node()
    rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
