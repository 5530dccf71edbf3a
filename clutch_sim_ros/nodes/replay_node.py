"""`bench_replay`: plays a bench log (`io.benchlog.read_log`: CSV, MCAP) onto the `/bench/...` topics.

Publishes, per log sample: topics.BENCH_CURRENT_CMD (std_msgs/Float64, A), topics.BENCH_PRESSURE and
topics.BENCH_SUPPLY_PRESSURE (sensor_msgs/FluidPressure, Pa, when the log has them); with `drive_plant: true`
also the command on topics.CURRENT_CMD so the plant is driven by the recorded log and can be compared live.

Timing: wall clock at `rate` × real time (samples due at (t_k - t_0) / rate after the start, published
in time order; several per wake-up when faster than the loop), or with `use_sim_time: true` on /clock:
each clock tick publishes the samples due by then and — with `drive_plant` — exactly one current command
(the latest due sample, held), which is what a lock-stepped plant needs.
`loop: true` starts over at the end; otherwise the node exits (code 0) after the last sample.
A bad log is a one-line error and exit code 2.

Any other plant (`plant` or `config_path` with its `plant:` key): the log's columns (or, with `profile`, one of
the plant's named input programmes, e.g. the shift plant's `upshift_123`) are read for that plant's signals;
`drive_plant` publishes every input on its topic under the plant's namespace (topics.plant_topic; conditions
at their set points) and each measured output the log has goes to `/bench/<namespace>/<topic>`.
"""
from __future__ import annotations

import sys
import time
from typing import Any, Sequence

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64

from .. import topics
from ..errors import ConfigError
from ..io.benchlog import read_log
from ._common import (COMMAND_QOS, REPLAY_COMMAND_QOS, SENSOR_QOS, check_overrides, declare, fluid_pressure,
                      run_main, running, time_msg)

BENCH_READER_SETTLE_S = 1.0  # wall time for matched readers to match the writer too

__all__ = ["BenchReplayNode", "main"]


class BenchReplayNode(Node):
    """Replays one log; `run()` is the wall-clock loop, sim time is callback-driven."""

    def __init__(self, node_name: str = "bench_replay", **kwargs: Any):
        super().__init__(node_name, **kwargs)
        self.log_path = declare(self, "log_path", "", "bench log to play (.csv, .mcap or rosbag2 directory)",
                                read_only=True)
        self.rate = declare(self, "rate", 1.0, "playback speed, multiple of real time", lo=0.01, hi=1000.0,
                            read_only=True)
        self.loop = declare(self, "loop", False, "start over at the end of the log", read_only=True)
        self.drive_plant = declare(self, "drive_plant", False, "also publish the recorded command on "
                                   f"{topics.CURRENT_CMD}", read_only=True)
        self.start_delay_s = declare(self, "start_delay_s", 0.0, "wall clock: wait this long before the first "
                                     "sample [s]", lo=0.0, hi=3600.0, read_only=True)
        self.wait_for_subscribers = declare(self, "wait_for_subscribers", 0, "wall clock: wait (up to 30 s) "
                                            f"until this many subscribers of {topics.BENCH_CURRENT_CMD} match",
                                            lo=0, hi=100, read_only=True)
        self.wait_for_bench_subscribers = declare(
            self, "wait_for_bench_subscribers", 0, f"sim time and wall clock: hold the first sample (up to 30 s) "
            f"until this many subscribers of {topics.BENCH_PRESSURE} match (a monitor that pairs plant and bench)",
            lo=0, hi=100, read_only=True)
        self.wait_for_drive_subscribers = declare(
            self, "wait_for_drive_subscribers", 0, "sim time and wall clock: hold the first sample (up to 30 s) "
            "until every plant-input topic it drives has this many subscribers (the plant and a recorder)",
            lo=0, hi=100, read_only=True)
        self.frame_id = declare(self, "frame_id", "bench", "header.frame_id of the pressure messages",
                                read_only=True)
        self.plant_id = declare(self, "plant", "", "plant whose signals the log carries (empty: the config's, "
                                "default valve_clutch)", read_only=True)
        self.config_path = declare(self, "config_path", "", "model YAML naming the plant (optional)", read_only=True)
        self.profile = declare(self, "profile", "", "instead of a log: the plant's named input programme",
                               read_only=True)
        self.namespace = declare(self, "namespace", "", "topic namespace; empty = the plant's own", read_only=True)
        check_overrides(self)
        self.U: np.ndarray | None = None  # the generic path's input matrix (None: the wet clutch's own path)
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        if self.plant_id not in ("", "valve_clutch") or self.config_path or self.profile:
            self._init_generic()
            return
        if not self.log_path:
            raise ConfigError(f"node {self.get_name()}: parameter 'log_path' is required")
        log = read_log(self.log_path)
        self.t = log.t - log.t[0]
        self.cmd = log.current_cmd
        self.p = log.p_clutch
        self.ps = log.p_supply
        self.n = int(self.t.size)
        self.pub_cmd = self.create_publisher(Float64, topics.BENCH_CURRENT_CMD, REPLAY_COMMAND_QOS)
        self.pub_p = self.create_publisher(FluidPressure, topics.BENCH_PRESSURE, SENSOR_QOS) \
            if self.p is not None else None
        self.pub_ps = self.create_publisher(FluidPressure, topics.BENCH_SUPPLY_PRESSURE, SENSOR_QOS) \
            if self.ps is not None else None
        self.pub_drive = self.create_publisher(Float64, topics.CURRENT_CMD, COMMAND_QOS) if self.drive_plant else None
        self._init_timing()

    def _init_generic(self) -> None:
        from ..core.params import load_config
        from ..core.plant import Inputs
        from ..io.plant_log import log_inputs, measured_outputs, required_columns

        cfg = load_config(self.config_path or None, plant=self.plant_id or None)
        model = cfg.plant
        ns = topics.namespace_of(model, self.namespace)
        measured: dict[str, np.ndarray] = {}
        if self.profile:
            if self.profile not in model.profiles:
                raise ConfigError(f"node {self.get_name()}: plant {model.id} has no profile {self.profile!r} "
                                  f"(profiles: {', '.join(model.profiles) or 'none'})")
            t, values = model.profiles[self.profile](None, 1000.0)
            inputs = Inputs.of(t, **values)
            self.log_path = self.log_path or f"profile {self.profile} of {model.id}"
        elif self.log_path:
            log = read_log(self.log_path, required=required_columns(model))
            inputs = Inputs.of(log.t, **log_inputs(model, log, cfg.params, self.log_path))
            measured = measured_outputs(model, log)
        else:
            raise ConfigError(f"node {self.get_name()}: parameter 'log_path' or 'profile' is required")
        self.t = inputs.t - inputs.t[0]
        self.U = np.ascontiguousarray(inputs.matrix(model, cfg.params))
        self.n = int(self.t.size)
        self.cmd = self.U[:, 0]
        self.p = self.ps = None
        self._bench = []
        for sig in model.outputs:
            if sig.name in measured:
                kind = FluidPressure if sig.unit == "Pa" else Float64
                pub = self.create_publisher(kind, f"/bench{ns}/{(sig.topic or sig.name).strip('/')}", SENSOR_QOS)
                self._bench.append((np.asarray(measured[sig.name], dtype=np.float64), pub, kind is FluidPressure))
        self.pub_cmd = self.create_publisher(Float64, f"/bench{ns}/{model.inputs[0].topic or model.inputs[0].name}",
                                             REPLAY_COMMAND_QOS)
        self.pub_p = self._bench[0][1] if self._bench and self._bench[0][2] else None
        self.pub_ps = None
        self._drive = [(j, self.create_publisher(Float64, topics.plant_topic(ns, sig), COMMAND_QOS))
                       for j, sig in enumerate(model.inputs)] if self.drive_plant else []
        self.pub_drive = self._drive[0][1] if self._drive else None
        self._init_timing()

    def _init_timing(self) -> None:
        self.k = 0
        self.passes = 0
        self.finished = False
        self._t0_sim: float | None = None
        self._t0_ns = 0            # the clock's ns at log time 0 of this pass: bench stamps carry the log's time
        self._last_clock: float | None = None
        # sim time: /clock is answered once the readers match
        self._ready = self.wait_for_bench_subscribers == 0 and self.wait_for_drive_subscribers == 0
        self._clock_step = float(self.t[1] - self.t[0]) / self.rate if self.n > 1 else 1e-3
        if self.sim_time:
            self.create_subscription(Clock, topics.CLOCK, self._on_clock, SENSOR_QOS)
        self.get_logger().info(f"replaying {self.log_path}: {self.n} samples, {self.t[-1]:.3f} s at {self.rate:g}x"
                               + (" (sim time)" if self.sim_time else "") + (", looping" if self.loop else ""))

    def _publish(self, k: int, drive: bool = True) -> None:
        """Sample k, its pressures stamped with its log time on the node clock (start of the pass + t_k / rate),
        so a monitor pairs them with the plant by the log's time, not by arrival."""
        stamp = time_msg(self._t0_ns + int(round(self.t[k] / self.rate * 1e9)))
        if self.U is not None:
            self.pub_cmd.publish(Float64(data=float(self.U[k, 0])))
            for values, pub, pressure in self._bench:
                pub.publish(fluid_pressure(stamp, float(values[k]), self.frame_id) if pressure
                            else Float64(data=float(values[k])))
            if drive:
                for j, pub in self._drive:
                    pub.publish(Float64(data=float(self.U[k, j])))
            return
        self.pub_cmd.publish(Float64(data=float(self.cmd[k])))
        if self.pub_p is not None:
            self.pub_p.publish(fluid_pressure(stamp, float(self.p[k]), self.frame_id))
        if self.pub_ps is not None:
            self.pub_ps.publish(fluid_pressure(stamp, float(self.ps[k]), self.frame_id))
        if drive and self.pub_drive is not None:
            self.pub_drive.publish(Float64(data=float(self.cmd[k])))

    def _wrap(self) -> bool:
        """At the end: loop or finish; True while there is more to play."""
        if self.k < self.n:
            return True
        self.passes += 1
        if self.loop:
            self.k = 0
            return True
        if not self.finished:
            self.finished = True
            self.get_logger().info(f"replay done: {self.n} samples")
        return False

    # ---- sim time: driven by /clock -----------------------------------------------------------
    def _on_clock(self, msg: Clock) -> None:
        if not self._ready:
            return  # a lock-stepped plant waits for its command, so holding back loses nothing
        now = msg.clock.sec + msg.clock.nanosec * 1e-9
        if self._t0_sim is None or (self.loop and self.k == 0 and self.passes and now < self._t0_sim):
            self._t0_sim = now
            self._t0_ns = int(round(now * 1e9))
        if self._last_clock is not None and now > self._last_clock:
            self._clock_step = now - self._last_clock  # the plant's step (a re-sent sample repeats its stamp)
        self._last_clock = now
        if not self._wrap():
            return
        elapsed = (now - self._t0_sim) * self.rate
        while self.k < self.n and self.t[self.k] <= elapsed + 1e-9:
            self._publish(self.k, drive=False)
            self.k += 1
            if self.k >= self.n and self.loop:
                self._t0_sim = now
                self._t0_ns = int(round(now * 1e9))
                self.k = 0
                self.passes += 1
                break
        if self.pub_drive is not None:
            # the plant's next step ends one clock step from now: the log's command at that instant (linear
            # between samples, as the offline simulation takes it), so the live trace is the offline one
            t_end = (now + self._clock_step - self._t0_sim) * self.rate
            if self.U is not None:
                for j, pub in self._drive:
                    pub.publish(Float64(data=float(np.interp(t_end, self.t, self.U[:, j]))))
                return
            self.pub_drive.publish(Float64(data=float(np.interp(t_end, self.t, self.cmd))))

    # ---- wall clock ---------------------------------------------------------------------------
    def run(self, executor=None) -> None:
        from rclpy.executors import SingleThreadedExecutor

        ex = executor or SingleThreadedExecutor(context=self.context)
        if executor is None:
            ex.add_node(self)
        try:
            self._wait_for_bench_readers(ex)
            if self.sim_time:
                while running(self) and not self.finished:
                    ex.spin_once(timeout_sec=0.1)
                self._linger(ex)
                return
            deadline = time.monotonic() + 30.0
            while running(self) and self.pub_cmd.get_subscription_count() < self.wait_for_subscribers:
                if time.monotonic() > deadline:
                    self.get_logger().warning("wait_for_subscribers: timed out after 30 s, playing anyway")
                    break
                ex.spin_once(timeout_sec=0.05)
            t_end_delay = time.perf_counter() + self.start_delay_s
            while time.perf_counter() < t_end_delay and running(self):
                ex.spin_once(timeout_sec=min(0.05, max(t_end_delay - time.perf_counter(), 0.0)))
            self._play_wall(ex)
            self._linger(ex)
        finally:
            if executor is None:
                ex.shutdown()

    def _wait_for_bench_readers(self, ex) -> None:
        """Hold the first sample until the bench-pressure readers (and the driven plant-input topics' readers)
        match, then let them match us back: the writer sees a reader before that reader has matched the writer,
        and samples sent in between are dropped (fresh-clone CI under load: a monitor missed the first 300
        bench samples; a recorder the first 325 duty commands of a sim-time shift run)."""
        drives = [pub for _, pub in getattr(self, "_drive", [])] or ([self.pub_drive] if self.pub_drive else [])
        waits = [(pub, self.wait_for_drive_subscribers, "wait_for_drive_subscribers") for pub in drives]
        if self.pub_p is not None:
            waits.append((self.pub_p, self.wait_for_bench_subscribers, "wait_for_bench_subscribers"))
        waits = [w for w in waits if w[1] > 0]
        if not waits:
            self._ready = True
            return
        deadline = time.monotonic() + 30.0
        while running(self) and any(pub.get_subscription_count() < n for pub, n, _ in waits):
            if time.monotonic() > deadline:
                late = sorted({name for pub, n, name in waits if pub.get_subscription_count() < n})
                self.get_logger().warning(f"{', '.join(late)}: timed out after 30 s, playing anyway")
                break
            ex.spin_once(timeout_sec=0.05)
        settle = time.monotonic() + BENCH_READER_SETTLE_S
        while running(self) and time.monotonic() < settle:
            ex.spin_once(timeout_sec=0.05)
        self._ready = True

    def _linger(self, ex) -> None:
        """Let the last samples leave before the process exits (reliable: until acknowledged)."""
        from rclpy.duration import Duration

        for pub in (self.pub_cmd, self.pub_drive):
            if pub is not None and self.context.ok():
                pub.wait_for_all_acked(Duration(seconds=2.0))
        t_end = time.perf_counter() + 0.2
        while time.perf_counter() < t_end and running(self):
            ex.spin_once(timeout_sec=0.05)

    def _play_wall(self, ex) -> None:
        t_start = time.perf_counter()
        self._t0_ns = self.get_clock().now().nanoseconds
        while running(self):
            if not self._wrap():
                return
            if self.k == 0 and self.passes:
                t_start = time.perf_counter()
                self._t0_ns = self.get_clock().now().nanoseconds
            due = t_start + self.t[self.k] / self.rate
            wait = due - time.perf_counter()
            if wait > 0.002:
                ex.spin_once(timeout_sec=wait - 0.001)
                continue
            while time.perf_counter() < due:
                pass
            elapsed = (time.perf_counter() - t_start) * self.rate
            # everything due by now, in order (several per wake-up when rate x sample rate > loop rate)
            last = int(np.searchsorted(self.t, elapsed, side="right"))
            for k in range(self.k, max(last, self.k + 1)):
                self._publish(k)
            self.k = max(last, self.k + 1)


def main(args: Sequence[str] | None = None) -> int:
    return run_main(BenchReplayNode, args if args is not None else sys.argv, run=lambda node: node.run())


if __name__ == "__main__":
    sys.exit(main())
