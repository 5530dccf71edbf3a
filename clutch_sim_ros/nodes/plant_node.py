"""`valve_plant`: any plant of the plant protocol as a ROS 2 node (a thin adapter over `core.plant.Stepper`).

The plant comes from the model YAML (`config_path`, its `plant:` key) or the `plant` parameter; its topics from
its declared signals under `/<namespace>` (the `namespace` parameter, default the plant's own: `clutch` for
the wet clutch, `amt`, `shift`), each at `/<namespace>/<signal topic or name>` (topics.plant_topic):
* subscribes one std_msgs/Float64 per input (the wet clutch: /clutch/current_cmd [A], /clutch/supply_cmd [Pa]);
* publishes every measured output each step (sensor_msgs/FluidPressure for pressures, std_msgs/Float64
  otherwise: the wet clutch's /clutch/pressure), the other outputs with a topic and the state vector
  (`PlantModel.state_outputs`, Float64MultiArray on /<namespace>/state) every `aux_publish_every` steps, and
  the applied command inputs (after the watchdog) on /<namespace>/<input>_applied (the wet clutch:
  /clutch/current_applied).

Time:
* wall clock (default): a dedicated loop with `time.perf_counter` deadlines steps the plant at `rate_hz`
  and services ROS callbacks with `executor.spin_once(timeout)` between the steps (an rclpy 1 kHz timer
  cannot hold the rate). Periods, deadline misses and step cost go to /diagnostics at `diagnostics_rate_hz`.
* sim time (`use_sim_time: true`): the plant is the clock source; it publishes /clock and stamps with its
  own time. With `lockstep: true` it advances one step per received current command (the TCU answers each
  pressure sample once), so a closed loop is deterministic; with `lockstep: false` it runs as fast as it can.

Watchdog: no command for `watchdog_timeout_s` -> safe state (every command input at its rest value: the wet
clutch 0 A, the shift plant's solenoids de-energised), ERROR on /diagnostics, recovery on the next command.
Sim time with lockstep: one step once every command input has a new value.
"""
from __future__ import annotations

import math
import os
import sys
import time
from typing import Sequence

import numpy as np
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64, Float64MultiArray

from .. import topics
from ..core.params import load_config
from ..core.plant import Plant
from ..errors import ConfigError
from builtin_interfaces.msg import Time as TimeMsg

from ._common import (CLOCK_QOS, COMMAND_QOS, DIAG_QOS, ERROR, LEVEL_NAMES, OK, SENSOR_QOS, WARN, check_overrides,
                      declare, diagnostic_array, fluid_pressure, run_main, running, setup_realtime, time_msg)

__all__ = ["ValvePlantNode", "main"]

SAFE_CURRENT_A = 0.0  # the wet clutch's rest command (every plant: its command inputs' rest values)
SUBSCRIBER_SETTLE_S = 1.0  # wall time to let matched readers also match the writer before the first step
END_LINGER_S = 0.5  # wall time the node stays up after its last step, so the last samples leave
STALL_TOPIC = "/clutch/test/stall"  # stall_injection only
STEAL_SAMPLE_EVERY = 100  # steps between two reads of /proc/stat (the start of a stall's steal window)
STALL_REPORT_S = 0.01  # stalls this long are logged and published at once; every stall is counted


class _Stats:
    """Loop period / step-cost statistics over a diagnostics window and the whole run."""

    def __init__(self, capacity: int, keep_all: bool):
        self.win_period = np.empty(capacity)
        self.win_cost = np.empty(capacity)
        self.win_cpu = np.empty(capacity)
        self.n = 0
        self.total_steps = 0
        self.total_misses = 0
        self.keep_all = keep_all
        self.all_period: list[float] = []
        self.all_cost: list[float] = []
        self.all_cpu: list[float] = []
        self.all_cpu_period: list[float] = []
        self.all_wake: list[float] = []

    def add(self, period: float, cost: float, cpu: float, cpu_period: float, miss: bool, wake: float) -> None:
        """One tick: period and wall cost of step + publishes, their thread CPU, the thread CPU of the whole
        period (callbacks and the precise wait included), and the wake time (perf_counter: CLOCK_MONOTONIC)."""
        if self.n < self.win_period.size:
            self.win_period[self.n] = period
            self.win_cost[self.n] = cost
            self.win_cpu[self.n] = cpu
            self.n += 1
        self.total_steps += 1
        self.total_misses += int(miss)
        if self.keep_all:
            self.all_period.append(period)
            self.all_cost.append(cost)
            self.all_cpu.append(cpu)
            self.all_cpu_period.append(cpu_period)
            self.all_wake.append(wake)

    def window(self) -> dict[str, float]:
        if self.n == 0:
            return {}
        per = self.win_period[: self.n]
        cost = self.win_cost[: self.n]
        out = {"period_mean_s": float(per.mean()), "period_p99_s": float(np.percentile(per, 99)),
               "period_max_s": float(per.max()), "step_cost_median_s": float(np.median(cost)),
               "step_cost_max_s": float(cost.max()), "tick_cpu_median_s": float(np.median(self.win_cpu[: self.n])),
               "window_steps": self.n}
        self.n = 0
        return out


def read_steal_s() -> float:
    """Hypervisor steal of all CPUs so far [s] (/proc/stat, USER_HZ ticks); 0 where the OS does not report it."""
    try:
        with open("/proc/stat") as fh:
            fields = fh.readline().split()
        return float(fields[8]) / os.sysconf("SC_CLK_TCK") if len(fields) > 8 else 0.0
    except (OSError, ValueError):
        return 0.0


class _Stalls:
    """Late wakes of more than one period: each one's length, time, sub-steps, lost steps and the steal around it."""

    def __init__(self):
        self.count = 0
        self.catchup_steps = 0
        self.lost_steps = 0
        self.max_length_s = 0.0
        self.last: dict[str, float] = {}
        self.events: list[tuple[float, float, int, int, float]] = []  # (at, length, sub-steps, lost, steal)
        self._steal_s = read_steal_s()
        self._steal_at = time.perf_counter()

    def sample_steal(self) -> None:
        """Called now and then (every STEAL_SAMPLE_EVERY steps): the start of the next stall's steal window."""
        self._steal_s, self._steal_at = read_steal_s(), time.perf_counter()

    def add(self, at_wall_s: float, length_s: float, substeps: int, lost: int) -> None:
        steal_now, now = read_steal_s(), time.perf_counter()
        steal = steal_now - self._steal_s
        self.count += 1
        self.catchup_steps += substeps
        self.lost_steps += lost
        self.max_length_s = max(self.max_length_s, length_s)
        self.last = {"stall_last_at_s": at_wall_s, "stall_last_length_s": length_s, "stall_last_substeps": substeps,
                     "stall_last_lost_steps": lost, "stall_last_steal_s": steal,
                     "stall_last_steal_window_s": now - self._steal_at}
        self.events.append((at_wall_s, length_s, substeps, lost, steal))
        self._steal_s, self._steal_at = steal_now, now

    def values(self) -> dict[str, float]:
        return {"stalls": self.count, "stall_max_length_s": self.max_length_s,
                "catchup_steps": self.catchup_steps, "lost_steps": self.lost_steps, **self.last}


class ValvePlantNode(Node):
    """The plant node; `run()` is its loop (wall-clock or sim-time), usable in-process."""

    def __init__(self, node_name: str = "valve_plant", **kwargs):
        super().__init__(node_name, **kwargs)
        self.plant_id = declare(self, "plant", "", "plant id when config_path is empty (default: valve_clutch)",
                                read_only=True)
        self.initial_inputs = declare(self, "initial_inputs", "", "start at rest for these inputs, 'name=value,...' "
                                      "(SI; empty = every input at its rest value)", read_only=True)
        self.namespace = declare(self, "namespace", "", "topic namespace; empty = the plant's own (clutch, amt, "
                                 "shift)", read_only=True)
        self.config_path = declare(self, "config_path", "", "model YAML; empty = bundled config/valve_clutch.yaml",
                                   read_only=True)
        self.rate_hz = declare(self, "rate_hz", 1000.0, "plant step rate [Hz] (step dt = 1/rate)", lo=10.0,
                               hi=10000.0, read_only=True)
        supply = declare(self, "supply_Pa", 0.0, "initial supply pressure [Pa]; 0 = the model's p_s_nominal",
                         lo=0.0, hi=5.0e7)
        self.watchdog_s = declare(self, "watchdog_timeout_s", 0.05, "no command for this long -> 0 A safe state [s]",
                                  lo=1e-3, hi=60.0)
        self.diag_rate = declare(self, "diagnostics_rate_hz", 2.0, "diagnostics publication rate [Hz]", lo=0.1,
                                 hi=50.0)
        self.publish_every = declare(self, "publish_every", 1, "publish the clutch pressure and the applied current "
                                     "every N steps", lo=1, hi=1000)
        self.aux_publish_every = declare(self, "aux_publish_every", 10, "wall clock: publish the reduced and supply "
                                         "pressure and the state every N steps (sim time: with every sample)",
                                         lo=1, hi=10000)
        self.stall_policy = declare(self, "stall_policy", "catch_up", "wall clock, a wake more than one period late: "
                                    "'catch_up' (integrate the elapsed time in sub-steps of dt with the held command) "
                                    "or 'freeze' (physics time stands still during the stall; flagged WARN)",
                                    read_only=True, additional="one of: catch_up, freeze")
        self.max_catchup_steps = declare(self, "max_catchup_steps", 1000, "catch_up: most sub-steps after one stall "
                                         "(the rest is lost and counted)", lo=0, hi=1000000, read_only=True)
        self.stall_injection = declare(self, "stall_injection", False, f"tests only: subscribe {STALL_TOPIC} "
                                       "(std_msgs/Float64 [s]) and block the loop that long in its callback",
                                       read_only=True)
        self.lockstep = declare(self, "lockstep", True, "sim time only: advance one step per received command",
                                read_only=True)
        self.lockstep_timeout_s = declare(self, "lockstep_timeout_s", 1.0,
                                          "sim time, lockstep: re-publish the last sample after this wall time "
                                          "without a command (lost message, late subscriber) [s]", lo=0.001, hi=10.0)
        self.duration_s = declare(self, "duration_s", 0.0, "stop after this much plant time [s]; 0 = run forever",
                                  lo=0.0, hi=1e6)
        self.spin_margin_s = declare(self, "spin_margin_s", 1.5e-4,
                                     "wall clock: stop servicing callbacks this long before a deadline and wait "
                                     "for it precisely [s]", lo=0.0, hi=1e-3)
        self.executor_kind = declare(self, "executor", "events", "executor of the loop: 'events' "
                                     "(rclpy.experimental.EventsExecutor) or 'single' (SingleThreadedExecutor)",
                                     read_only=True, additional="one of: events, single")
        self.timing_log = declare(self, "timing_log_path", "", "wall clock: write every period and step cost "
                                  "(npz) here at exit (benchmarks)", read_only=True)
        self.realtime_priority = declare(self, "realtime_priority", 0, "wall clock: SCHED_FIFO priority of the "
                                         "plant process (1-98; 0 = normal scheduling); needs CAP_SYS_NICE or an "
                                         "rtprio limit, as on a real HIL rig", lo=0, hi=98, read_only=True)
        self.cpu_affinity = declare(self, "cpu_affinity", [-1], "wall clock: pin the plant process to these CPUs "
                                    "([-1] = no pinning)", read_only=True)
        self.frame_id = declare(self, "frame_id", "clutch", "header.frame_id of the pressure messages")
        self.wait_for_subscribers = declare(self, "wait_for_subscribers", 0, "before the first step, wait (up to "
                                            f"60 s) until this many subscribers of the first measured output (the wet clutch: {topics.PRESSURE}) match, "
                                            "then 1 s for them to match back", lo=0, hi=100, read_only=True)
        check_overrides(self)
        if self.stall_policy not in ("catch_up", "freeze"):
            raise ConfigError(f"node {self.get_name()}: parameter 'stall_policy' must be 'catch_up' or 'freeze', "
                              f"got {self.stall_policy!r}")
        if self.executor_kind not in ("events", "single"):
            raise ConfigError(f"node {self.get_name()}: parameter 'executor' must be 'events' or 'single', "
                              f"got {self.executor_kind!r}")
        self.sim_time = bool(self.get_parameter("use_sim_time").value)

        self.plant = Plant(load_config(self.config_path or None, plant=self.plant_id or None))
        model = self.model = self.plant.model
        self.ns = topics.namespace_of(model, self.namespace)
        idx = model.input_index()
        self._rest_u = self.plant._input_vector(None)  # noqa: SLF001 - the inputs' rest values / conditions
        if supply > 0 and "p_supply" in idx:
            self._rest_u[idx["p_supply"]] = float(supply)
        self._command_inputs = [j for j, sig in enumerate(model.inputs) if sig.role == "command"]
        self._cmd_u = self._rest_u.copy()      # as commanded (conditions: as last received)
        for name, value in self._parse_initial(idx).items():
            self._cmd_u[idx[name]] = value
            if model.inputs[idx[name]].role != "command":
                self._rest_u[idx[name]] = value
        self._safe_u = self._rest_u.copy()     # the watchdog's safe state: commands at rest, conditions as received
        self._applied_u = self._safe_u
        self._pending = set(self._command_inputs)  # lockstep: command inputs not yet received for the next step
        self._i_supply = idx.get("p_supply")
        self.supply_Pa = float(self._rest_u[self._i_supply]) if self._i_supply is not None else math.nan
        self.dt = 1.0 / self.rate_hz
        self.plant.stepper(self._cmd_u).step(self._cmd_u, self.dt)  # warm-up
        self.stepper = self.plant.stepper(self._cmd_u)
        self.step_index = 0

        self._cmd_count = 0
        self._new_cmd = False
        self._last_cmd_wall = -math.inf
        self._last_cmd_sim = -math.inf
        self._tripped = True          # safe state until the first command
        self._trip_count = 0
        self._stop = False
        self._sim_ns = 0
        # header stamp of the step: sim time, or the step's deadline on the system clock (wall)
        self._stamp_ns = 0 if self.sim_time else time.time_ns()
        self.stalls = _Stalls()
        self.physics_lag_s = 0.0

        self._stamp_msg = TimeMsg()
        self._primary = [self._output_publisher(j) for j, sig in enumerate(model.outputs) if sig.measured]
        self._aux = [self._output_publisher(j) for j, sig in enumerate(model.outputs) if sig.topic and not sig.measured]
        oi = model.output_index()
        self._state_idx = [oi[name] for name in model.state_output_names()]
        self.pub_state = self.create_publisher(Float64MultiArray, f"{self.ns}/state", SENSOR_QOS) \
            if self._state_idx else None
        self._applied = [(j, self.create_publisher(Float64, topics.applied_topic(self.ns, model.inputs[j]), SENSOR_QOS),
                          Float64()) for j in self._command_inputs]
        self.pub_diag = self.create_publisher(type(diagnostic_array(time_msg(0), "", "", OK, "", {})),
                                              topics.DIAGNOSTICS, DIAG_QOS)
        self.pub_clock = self.create_publisher(Clock, topics.CLOCK, CLOCK_QOS) if self.sim_time else None
        for j, sig in enumerate(model.inputs):
            self.create_subscription(Float64, topics.plant_topic(self.ns, sig), self._input_callback(j), COMMAND_QOS)
        if self.stall_injection:
            self.create_subscription(Float64, f"{self.ns}/test/stall", lambda msg: time.sleep(max(float(msg.data), 0.0)),
                                     COMMAND_QOS)
        if self.sim_time:
            # the plant *is* the clock: drop rclpy's /clock subscription and set the node clock itself
            self._time_source.detach_node()
        self.stats = _Stats(int(self.rate_hz / self.diag_rate) * 4 + 16, keep_all=bool(self.timing_log))
        # preallocated: a step fills these in place (no message built per tick)
        self._clock_msg = Clock()
        self._state_msg = Float64MultiArray()
        self._state_msg.data = [0.0] * len(self._state_idx)
        self.get_logger().info(
            f"plant {model.id} under {self.ns}: "
            f"{'sim time (' + ('lockstep' if self.lockstep else 'free-running') + ')' if self.sim_time else 'wall clock'}"
            f" at {self.rate_hz:g} Hz, watchdog {self.watchdog_s * 1e3:g} ms, safe state {self._safe_text()}")

    # ---- callbacks --------------------------------------------------------------------------
    def output_publishers(self) -> list:
        """The publishers of the plant's outputs (measured, auxiliary, the state vector)."""
        pubs = [pub for _, pub, _ in self._primary + self._aux]
        return pubs + ([self.pub_state] if self.pub_state is not None else [])

    def _parse_initial(self, idx) -> dict[str, float]:
        out: dict[str, float] = {}
        for item in filter(None, (x.strip() for x in self.initial_inputs.split(","))):
            name, _, value = item.partition("=")
            name = name.strip()
            try:
                if name not in idx:
                    raise ValueError
                out[name] = float(value)
            except ValueError:
                raise ConfigError(f"node {self.get_name()}: parameter 'initial_inputs': {item!r} is not "
                                  f"NAME=VALUE with NAME one of {', '.join(idx)}") from None
        return out

    def _output_publisher(self, j: int):
        sig = self.model.outputs[j]
        topic = topics.plant_topic(self.ns, sig)
        if sig.unit == "Pa":
            return j, self.create_publisher(FluidPressure, topic, SENSOR_QOS), fluid_pressure(self._stamp_msg, 0.0,
                                                                                            self.frame_id)
        return j, self.create_publisher(Float64, topic, SENSOR_QOS), Float64()

    def _safe_text(self) -> str:
        return ", ".join(f"{self.model.inputs[j].name} {self._safe_u[j]:g} {self.model.inputs[j].unit}"
                         for j in self._command_inputs)

    def _input_callback(self, j: int):
        sig = self.model.inputs[j]
        command = sig.role == "command"

        def on_input(msg: Float64) -> None:
            value = float(msg.data)
            if not math.isfinite(value) or (not command and sig.unit == "Pa" and value < 0.0):
                self.get_logger().warning(f"ignored invalid {sig.name} command {value}")
                return
            self._cmd_u[j] = value
            if not command:  # a condition (supply pressure, pump speed) holds in the safe state too
                self._safe_u[j] = value
                if j == self._i_supply:
                    self.supply_Pa = value
                return
            self._cmd_count += 1
            self._pending.discard(j)
            if not self._pending:
                self._pending.update(self._command_inputs)
                self._new_cmd = True
            self._last_cmd_wall = time.perf_counter()
            self._last_cmd_sim = self.stepper.t

        return on_input

    # ---- one step ---------------------------------------------------------------------------
    def _command_age(self, now: float | None) -> float:
        if self.sim_time:
            return self.stepper.t - self._last_cmd_sim
        return (time.perf_counter() if now is None else now) - self._last_cmd_wall

    def _watchdog(self, now: float | None = None) -> float:
        age = self._command_age(now)
        tripped = age > self.watchdog_s
        if tripped != self._tripped:
            self._tripped = tripped
            if tripped:
                self._trip_count += 1
                self.get_logger().warning(f"command watchdog: no command for {age * 1e3:.1f} ms "
                                          f"-> safe state {self._safe_text()}")
            else:
                self.get_logger().info("command watchdog: commands back, leaving the safe state")
            self.publish_diagnostics()
        return self._safe_u if tripped else self._cmd_u

    def step(self, now: float | None = None) -> None:
        """Advance the plant by one dt with the command the watchdog allows at wall time `now` (perf_counter)."""
        self._applied_u = self._watchdog(now)
        self.stepper.step(self._applied_u, self.dt)
        self.step_index += 1
        if self.sim_time:
            self._sim_ns = self._stamp_ns = int(round(self.stepper.t * 1e9))

    def _stamp(self):
        if self.sim_time:
            return time_msg(self._sim_ns)
        return self.get_clock().now().to_msg()

    def publish_outputs(self, aux: bool = True) -> None:
        """Publish this step: clutch pressure and applied current, and with `aux` the reduced/supply pressure and
        the state (the core's outputs are read here only)."""
        stamp = self._stamp_msg
        stamp.sec, stamp.nanosec = divmod(self._stamp_ns, 1_000_000_000)
        if self.pub_clock is not None:
            self._clock_msg.clock = stamp
            self.pub_clock.publish(self._clock_msg)
            self._time_source.clock_callback(self._clock_msg)
        out = self.stepper.sensed
        # what closes the loop first (the measured outputs, and the command that produced them), the rest after
        self._publish_values(self._primary, out, stamp)
        applied = self._applied_u
        for j, pub, msg in self._applied:
            msg.data = float(applied[j])
            pub.publish(msg)
        if not aux:
            return
        self._publish_values(self._aux, out, stamp)
        if self.pub_state is not None:
            self._state_msg.data = [float(out[j]) for j in self._state_idx]
            self.pub_state.publish(self._state_msg)

    @staticmethod
    def _publish_values(publishers, out, stamp) -> None:
        for j, pub, msg in publishers:
            if isinstance(msg, FluidPressure):
                msg.header.stamp = stamp
                msg.fluid_pressure = float(out[j])
            else:
                msg.data = float(out[j])
            pub.publish(msg)

    def publish_diagnostics(self) -> None:
        w = self.stats.window()
        level, msg = OK, "running"
        if self._tripped:
            if self._cmd_count == 0:
                level, msg = WARN, f"waiting for the first command (safe state {self._safe_text()})"
            else:
                level, msg = ERROR, (f"command watchdog expired (no command for > {self.watchdog_s * 1e3:g} ms): "
                                     f"safe state {self._safe_text()}")
        elif not self.sim_time and self.stalls.lost_steps:
            level, msg = WARN, (f"physics time {self.physics_lag_s * 1e3:.1f} ms behind the wall clock: "
                                f"{self.stalls.lost_steps} steps not integrated in {self.stalls.count} stalls "
                                f"(stall_policy {self.stall_policy})")
        elif not self.sim_time and self.stats.total_steps and \
                self.stats.total_misses > 1e-3 * self.stats.total_steps:
            level, msg = WARN, "deadline misses above 0.1 %"
        values = {"mode": "sim" if self.sim_time else "wall", "rate_hz": self.rate_hz, "t_plant_s": self.stepper.t,
                  "plant": self.model.id, "steps": self.step_index, "commands": self._cmd_count,
                  "watchdog_tripped": self._tripped, "watchdog_trips": self._trip_count,
                  "deadline_misses": self.stats.total_misses, "level_name": LEVEL_NAMES[level]}
        for j in self._command_inputs:
            sig = self.model.inputs[j]
            key = "applied_current_A" if sig.name == "current_cmd" else f"applied_{sig.name}_{sig.unit}"
            values[key] = float(self._applied_u[j])
        for j, _, _ in self._primary:
            sig = self.model.outputs[j]
            values[f"{sig.name}_{sig.unit}"] = float(self.stepper.sensed[j])
        if not self.sim_time:
            values.update(self.stalls.values(), physics_lag_s=self.physics_lag_s, stall_policy=self.stall_policy)
        values.update(w)
        self.pub_diag.publish(diagnostic_array(self._stamp(), f"{self.get_name()}: plant", "clutch_sim_ros/plant",
                                               level, msg, values))

    # ---- loops ------------------------------------------------------------------------------
    def make_executor(self):
        if self.executor_kind == "events":
            from rclpy.experimental import EventsExecutor

            ex = EventsExecutor(context=self.context)
        else:
            from rclpy.executors import SingleThreadedExecutor

            ex = SingleThreadedExecutor(context=self.context)
        ex.add_node(self)
        return ex

    def stop(self) -> None:
        self._stop = True

    def _done(self) -> bool:
        return self._stop or not running(self) or (0.0 < self.duration_s <= self.stepper.t + 1e-12)

    def run(self, executor=None) -> None:
        """Run until shutdown, `stop()` or `duration_s` of plant time."""
        ex = executor or self.make_executor()
        try:
            deadline = time.monotonic() + 60.0
            while self._primary[0][1].get_subscription_count() < self.wait_for_subscribers and not self._done():
                if time.monotonic() > deadline:
                    self.get_logger().warning("wait_for_subscribers: timed out after 60 s, starting anyway")
                    break
                ex.spin_once(timeout_sec=0.05)
            if self.wait_for_subscribers > 0:
                # the writer sees a reader before that reader has matched the writer; best-effort samples sent
                # in between are dropped by the reader (fresh-clone CI: a monitor missed the first 200 ms)
                settle = time.monotonic() + SUBSCRIBER_SETTLE_S
                while time.monotonic() < settle and not self._done():
                    ex.spin_once(timeout_sec=0.05)
            if self.sim_time:
                self._run_sim(ex)
            else:
                setup_realtime(self, self.realtime_priority, [int(c) for c in self.cpu_affinity if int(c) >= 0])
                self._run_wall(ex)
        finally:
            # measurements first: a SIGINT may invalidate the context at any moment from here on
            if self.timing_log:
                np.savez(self.timing_log, period_s=np.array(self.stats.all_period),
                         step_cost_s=np.array(self.stats.all_cost), tick_cpu_s=np.array(self.stats.all_cpu),
                         period_cpu_s=np.array(self.stats.all_cpu_period), wake_s=np.array(self.stats.all_wake),
                         misses=self.stats.total_misses, stalls=np.array(self.stalls.events).reshape(-1, 5))
            try:
                if self.context.ok():
                    self.publish_diagnostics()
            except Exception:  # noqa: BLE001 - context shut down between the check and the publish
                pass
            if executor is None:
                ex.shutdown()

    def _run_wall(self, ex) -> None:
        period = self.dt
        miss_threshold = 2.0 * period
        diag_every = max(1, int(round(self.rate_hz / self.diag_rate)))
        clock, cpu = time.perf_counter, time.thread_time
        margin = self.spin_margin_s
        t_start = clock()
        # header stamps are the steps' deadlines on the system clock: physics time in the wall frame
        epoch_ns = time.time_ns() - int(round(t_start * 1e9))
        t_phys0 = self.stepper.t
        self._stamp_ns = epoch_ns + int(round(t_start * 1e9))
        self.publish_outputs()
        t_next = t_start
        t_prev = None
        c_prev = cpu()
        tick = 0
        # decimation counts physics steps, not ticks: a tick after a stall carries many steps
        published = aux_published = self.step_index
        while not self._done():
            t_next += period
            while True:
                remaining = t_next - clock()
                if remaining <= margin:
                    break
                ex.spin_once(timeout_sec=remaining - margin)
            while clock() < t_next:
                pass  # the last <= spin_margin_s: wait precisely
            t_wake = clock()
            c_wake = cpu()
            if t_wake - t_next > period:
                t_next = self._after_stall(t_next, t_wake, epoch_ns)
            self.step(t_wake)
            self._stamp_ns = epoch_ns + int(round(t_next * 1e9))
            self.physics_lag_s = (t_next - t_start) - (self.stepper.t - t_phys0)
            tick += 1
            if self.step_index - published >= self.publish_every:
                published = self.step_index
                aux = self.step_index - aux_published >= self.aux_publish_every
                if aux:
                    aux_published = self.step_index
                self.publish_outputs(aux=aux)
            t_end = clock()
            c_end = cpu()
            if t_prev is not None:
                per = t_wake - t_prev
                self.stats.add(per, t_end - t_wake, c_end - c_wake, c_end - c_prev, per > miss_threshold, t_wake)
            t_prev, c_prev = t_wake, c_end
            if tick % diag_every == 0:
                self.publish_diagnostics()
            if tick % STEAL_SAMPLE_EVERY == 0:
                self.stalls.sample_steal()

    def _after_stall(self, t_due: float, t_wake: float, epoch_ns: int) -> float:
        """A wake more than one period late. catch_up: integrate the missed periods now in sub-steps of dt with
        the command held as last received (the watchdog judged at each sub-step's own deadline), up to
        max_catchup_steps; freeze: none. Steps not integrated are lost (physics time falls behind, flagged).
        Returns the deadline of the step about to be taken (the grid is kept)."""
        missed = int((t_wake - t_due) // self.dt)
        substeps = min(missed, self.max_catchup_steps) if self.stall_policy == "catch_up" else 0
        for j in range(substeps):
            self.step(t_due + j * self.dt)
        length = t_wake - t_due
        at = (epoch_ns + t_due * 1e9) * 1e-9
        self.stalls.add(at, length, substeps, missed - substeps)
        if length >= STALL_REPORT_S:
            self.get_logger().warning(f"stall: woke {length * 1e3:.1f} ms late, {substeps} catch-up sub-steps, "
                                      f"{missed - substeps} steps lost (stall_policy {self.stall_policy}); "
                                      f"{self.stalls.count} stalls so far", throttle_duration_sec=1.0)
            self.publish_diagnostics()
        return t_due + missed * self.dt

    def _run_sim(self, ex) -> None:
        diag_every = max(1, int(round(self.rate_hz / self.diag_rate)))
        self.publish_outputs()
        t_sent = time.perf_counter()
        while not self._done():
            if self.lockstep:
                if not self._new_cmd:
                    ex.spin_once(timeout_sec=self.lockstep_timeout_s)
                    if not self._new_cmd:
                        if time.perf_counter() - t_sent >= self.lockstep_timeout_s:
                            self.publish_outputs()  # nobody answered: say it again (discovery, lost sample)
                            t_sent = time.perf_counter()
                        continue
                self._new_cmd = False
            else:
                ex.spin_once(timeout_sec=0.0)
            self.step()
            if self.step_index % self.publish_every == 0 or self.lockstep:
                self.publish_outputs()
                t_sent = time.perf_counter()
            if self.step_index % diag_every == 0:
                self.publish_diagnostics()
        # the middleware sends samples from its own thread (asynchronous publishing): a node destroyed right
        # after its last publish can take that sample with it (fresh-clone CI: a monitor got p_cyl up to
        # 0.599 s of 0.6 s), so it stays up a little before it exits
        linger = time.monotonic() + END_LINGER_S
        while not self._stop and running(self) and time.monotonic() < linger:
            ex.spin_once(timeout_sec=0.05)


def main(args: Sequence[str] | None = None) -> int:
    return run_main(ValvePlantNode, args if args is not None else sys.argv, run=lambda node: node.run())


if __name__ == "__main__":
    sys.exit(main())
