"""Shared helpers of the ROS nodes: QoS profiles, parameter declaration, message builders, the `main()` wrapper.

Nodes are thin adapters: everything numeric lives in `core/`; these helpers only move values between ROS
messages and Python floats (SI units both sides).
"""
from __future__ import annotations

import gc
import math
import os
import signal
import sys
import threading
from typing import Any, Callable, Mapping, Sequence

import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import FluidPressure

from ..errors import ClutchSimError, ConfigError

__all__ = ["SENSOR_QOS", "COMMAND_QOS", "REPLAY_COMMAND_QOS", "DIAG_QOS", "CLOCK_QOS", "declare", "check_overrides",
           "time_msg", "stamp_seconds", "fluid_pressure", "diagnostic_array", "OK", "WARN", "ERROR", "STALE",
           "LEVEL_NAMES", "level_of", "run_main", "make_realtime", "setup_realtime", "running", "stop_requested"]

#: measurements: best effort, keep last 5 (a late sample is worth nothing; never block the 1 kHz loop)
SENSOR_QOS: QoSProfile = qos_profile_sensor_data
#: commands and requests: reliable, keep last 10
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: replayed commands come in bursts at rate × speed: a deeper reliable history so none is overwritten unsent
REPLAY_COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                durability=DurabilityPolicy.VOLATILE)
DIAG_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
#: /clock: reliable publisher, matched by rclpy's best-effort clock subscription as well
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)

# diagnostic levels as ints (DiagnosticStatus stores them as one byte)
OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR", STALE: "STALE"}


def level_of(status: DiagnosticStatus) -> int:
    lv = status.level
    return lv[0] if isinstance(lv, (bytes, bytearray)) else int(lv)


def declare(node: Node, name: str, default: Any, description: str, *, lo: float | None = None,
            hi: float | None = None, read_only: bool = False, additional: str = "") -> Any:
    """Declare a parameter with a descriptor (range enforced by rclpy) and return its value.

    An override outside the range raises ConfigError naming the node, parameter and range, instead of
    rclpy's InvalidParameterValueException traceback.
    """
    desc = ParameterDescriptor(name=name, description=description, read_only=read_only,
                               additional_constraints=additional)
    if lo is not None and hi is not None:
        if isinstance(default, bool) or not isinstance(default, (int, float)):
            raise TypeError(f"range given for non-numeric parameter {name}")
        if isinstance(default, int):
            desc.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        else:
            desc.floating_point_range = [FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)]
    try:
        return node.declare_parameter(name, default, desc).value
    except rclpy.exceptions.InvalidParameterValueException as exc:
        rng = f" (allowed {lo}..{hi})" if lo is not None else ""
        raise ConfigError(f"node {node.get_name()}: parameter '{name}': invalid value{rng}: {exc}") from None
    except rclpy.exceptions.InvalidParameterTypeException as exc:
        raise ConfigError(f"node {node.get_name()}: parameter '{name}': expected {type(default).__name__}: "
                          f"{exc}") from None


def check_overrides(node: Node) -> None:
    """Unknown parameter names from a params file / -p are a configuration error, not silently ignored."""
    declared = set(node._parameters)  # noqa: SLF001 - rclpy keeps declared parameters here
    unknown = sorted(set(node._parameter_overrides) - declared)  # noqa: SLF001
    if unknown:
        raise ConfigError(f"node {node.get_name()}: unknown parameter(s) {', '.join(unknown)} "
                          f"(declared: {', '.join(sorted(declared))})")


def time_msg(ns: int) -> TimeMsg:
    return TimeMsg(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def stamp_seconds(stamp: TimeMsg) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def fluid_pressure(stamp: TimeMsg, pressure_Pa: float, frame_id: str, variance: float = 0.0) -> FluidPressure:
    msg = FluidPressure()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.fluid_pressure = float(pressure_Pa)
    msg.variance = float(variance)
    return msg


def _kv(key: str, value: Any) -> KeyValue:
    if isinstance(value, float):
        text = f"{value:.6g}" if math.isfinite(value) else str(value)
    else:
        text = str(value)
    return KeyValue(key=key, value=text)


def diagnostic_array(stamp: TimeMsg, name: str, hardware_id: str, level: int, message: str,
                     values: Mapping[str, Any]) -> DiagnosticArray:
    """One-status DiagnosticArray (diagnostic_msgs conventions: level OK/WARN/ERROR/STALE, key=value strings)."""
    st = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=hardware_id)
    st.values = [_kv(k, v) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = stamp
    arr.status = [st]
    return arr


def make_realtime(priority: int, cpus: Sequence[int] = ()) -> str:
    """Real-time set-up of this process for a hard-rate loop; returns what was done, for the log.

    `priority` 1-99: SCHED_FIFO at that priority for *every* thread of the process (the DDS receive threads
    too: a command waiting for a normal-priority reader thread is late however punctual the loop is);
    threads created later inherit it. 0 leaves the normal scheduler. `cpus` pins the process to those CPUs.
    Either way the objects built so far are moved out of the cyclic garbage collector's reach (`gc.freeze`),
    so a collection in the loop only scans what the loop itself allocates. Raises OSError when the
    scheduler refuses (no CAP_SYS_NICE / rtprio limit); the caller decides whether that is fatal.
    """
    done = []
    if cpus:
        os.sched_setaffinity(0, set(cpus))
        done.append(f"pinned to CPU {','.join(map(str, sorted(set(cpus))))}")
    if priority > 0:
        param = os.sched_param(int(priority))
        try:
            tids = [int(t) for t in os.listdir("/proc/self/task")]
        except OSError:  # no procfs: only the calling thread
            tids = [0]
        for tid in tids:
            try:
                os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            except ProcessLookupError:  # a thread that ended meanwhile
                pass
        done.append(f"SCHED_FIFO priority {int(priority)} on {len(tids)} threads")
    gc.collect()
    gc.freeze()
    done.append("gc frozen")
    return ", ".join(done)


def setup_realtime(node: Node, priority: int, cpus: Sequence[int] = ()) -> None:
    """`make_realtime` for a node, logged; refused (no CAP_SYS_NICE) -> a warning and normal scheduling."""
    try:
        node.get_logger().info("real-time set-up: " + make_realtime(priority, cpus))
    except OSError as exc:
        node.get_logger().warning(f"real-time set-up refused ({exc}); running with normal scheduling")
        make_realtime(0)


#: longest wait of one spin_once: how soon a node notices a shutdown that did not wake its executor
SPIN_SLICE_S = 0.1


def spin_node(node: Node, events: bool = False) -> None:
    """Spin one node on its own executor (EventsExecutor when `events`, else SingleThreadedExecutor) until shutdown.

    A `spin_once` loop, never `EventsExecutor.spin()`: in these rclpy wheels (9.1.2) that runs no callback at all
    and ignores SIGINT (bench/events_executor_bugs.py reproduces it).
    """
    if events:
        from rclpy.experimental import EventsExecutor as Executor
    else:
        from rclpy.executors import SingleThreadedExecutor as Executor
    ex = Executor(context=node.context)
    ex.add_node(node)
    try:
        while running(node):
            ex.spin_once(timeout_sec=SPIN_SLICE_S)
    finally:
        ex.shutdown()


# set by run_main's SIGINT/SIGTERM handler: the node's loop ends, then main() shuts rclpy down itself
_stop = threading.Event()


def stop_requested() -> bool:
    return _stop.is_set()


def running(node: Node) -> bool:
    """The loop condition of every node's main loop: no SIGINT/SIGTERM yet and the context still up."""
    return not _stop.is_set() and node.context.ok()


def run_main(factory: Callable[[], Node], args: Sequence[str] | None, run: Callable[[Node], None] | None = None) -> int:
    """Common `main()`: init, build the node, run it (default: spin), clean shutdown; ClutchSimError -> 1 line, exit 2.

    SIGINT and SIGTERM only ask the node's loop to stop; the context is shut down after the loop has ended.
    (rclpy's own handler shuts the context down at once, and a publish already under way in the 1 kHz loop then
    fails with "publisher's context is invalid".)
    """
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    prog = getattr(factory, "__name__", "node")
    _stop.clear()
    previous = {sig: signal.signal(sig, lambda *_: _stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        with rclpy.init(args=list(args) if args is not None else None,
                        signal_handler_options=SignalHandlerOptions.NO):
            node = factory()
            try:
                if run is None:
                    spin_node(node)
                else:
                    run(node)
            finally:
                close = getattr(node, "close", None)
                if close is not None:
                    close()
                node.destroy_node()
    except ClutchSimError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):  # a caller's own spin, shut down from outside
        return 0
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return 0
