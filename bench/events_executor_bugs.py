"""Minimal reproducer of two bugs of `rclpy.experimental.EventsExecutor` in the PyPI rclpy wheels used here.

    python bench/events_executor_bugs.py        # one line per case; exit 1 while any case is broken

Each case runs in its own process (one node, a 10 Hz timer publishing to a subscription of the same node) for
2 s, with a hard timeout, because the broken cases never return:

1. `spin()` (and `spin_until_future_complete` without a timeout) runs *no* callback at all — neither timers
   nor subscriptions — and does not return on SIGINT/SIGTERM. A node started with `executor.spin()` is dead on
   ROS: this is why `can_bridge` as its own process published no /diagnostics and forwarded no plant pressure
   (every VLV_Pressure said INIT, 0 bar). `spin_once(timeout_sec)` in a loop runs them (case 2).
2. `spin_once(timeout_sec)` in a loop: works (timers and subscriptions fire).
3. A subscription whose callback takes `(msg, info)` (rclpy passes MessageInfo): the first delivery raises
   `SystemError: null argument to internal routine` out of `spin_once`.
4. The same MessageInfo callback under `SingleThreadedExecutor`: works.

The nodes of this package therefore never call `EventsExecutor.spin()` (`nodes._common.spin_node` loops on
`spin_once`) and use no MessageInfo callback under the EventsExecutor.
"""
from __future__ import annotations

import os
import subprocess
import sys

CASE = r"""
import os, sys, threading, time
import rclpy
from rclpy.experimental import EventsExecutor
from rclpy.executors import SingleThreadedExecutor
from std_msgs.msg import Float64

mode = sys.argv[1]
rclpy.init()
node = rclpy.create_node("events_executor_repro")
count = {"timer": 0, "sub": 0}
pub = node.create_publisher(Float64, "/events_executor_repro", 10)

def tick():
    count["timer"] += 1
    pub.publish(Float64(data=1.0))

node.create_timer(0.1, tick)
if mode.endswith("info"):
    node.create_subscription(Float64, "/events_executor_repro",
                             lambda msg, info: count.update(sub=count["sub"] + 1), 10)
else:
    node.create_subscription(Float64, "/events_executor_repro", lambda msg: count.update(sub=count["sub"] + 1), 10)
ex = (SingleThreadedExecutor if mode.startswith("single") else EventsExecutor)(context=node.context)
ex.add_node(node)

def report():
    time.sleep(2.0)
    print(f"timer callbacks {count['timer']}, subscription callbacks {count['sub']}", flush=True)
    os._exit(0)

threading.Thread(target=report, daemon=True).start()
if mode == "events_spin":
    ex.spin()
else:
    try:
        while True:
            ex.spin_once(timeout_sec=0.1)
    except Exception as exc:
        print(f"spin_once raised {exc.__class__.__name__}: {exc} after {count['timer']} timer callbacks", flush=True)
        os._exit(1)
"""

CASES = (("events_spin", "EventsExecutor.spin()"),
         ("events_once", "EventsExecutor.spin_once() loop"),
         ("events_once_info", "EventsExecutor.spin_once() loop, callback(msg, info)"),
         ("single_once_info", "SingleThreadedExecutor.spin_once() loop, callback(msg, info)"))


def run_case(mode: str) -> tuple[str, bool]:
    """(what happened, whether callbacks ran normally)."""
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    env.setdefault("ROS_DOMAIN_ID", "93")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    try:
        res = subprocess.run([sys.executable, "-c", CASE, mode], env=env, capture_output=True, text=True,
                             timeout=60)
    except subprocess.TimeoutExpired:
        return "hung (killed after 60 s)", False
    lines = res.stdout.strip().splitlines() or res.stderr.strip().splitlines() or ["no output"]
    text = lines[-1]
    works = res.returncode == 0 and "timer callbacks 0," not in text and "subscription callbacks 0" not in text
    return text, works


def main() -> int:
    from importlib.metadata import version

    print(f"rclpy {version('rclpy')}; expected with the bugs: BROKEN, works, BROKEN, works")
    broken = 0
    for mode, label in CASES:
        text, works = run_case(mode)
        broken += not works
        print(f"{label:62s} {'works' if works else 'BROKEN':7s} {text}")
    return 1 if broken else 0


if __name__ == "__main__":
    sys.exit(main())
