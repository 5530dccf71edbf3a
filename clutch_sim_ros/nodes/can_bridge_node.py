"""`can_bridge`: makes the simulated plant look like the real valve driver on the TCU's CAN bus.

CAN -> ROS: E2E-checked `TCU_ValveCmd` frames -> topics.CURRENT_CMD (std_msgs/Float64, A).
ROS -> CAN: topics.PRESSURE / REDUCED_PRESSURE / SUPPLY_PRESSURE / STATE -> `VLV_Pressure`, `VLV_Status`,
`VLV_DriverStatus` at their cycle times (DBC `GenMsgCycleTime`, overridable by parameters).

Receive checks (can_codec.check_frame): every dropped frame is counted per reason; only accepted
`TCU_ValveCmd` frames ever produce a command. Command timeout (`cmd_timeout_cycles` missed cycles, and before
the first command) -> the safe state: 0 A published every command cycle until valid commands return.
Bus errors, error-passive, bus-off and a vanished interface -> /diagnostics (counters, level) and reconnect with
exponential back-off; the node never dies on bad traffic or a bad bus.

Threads (wall clock): received frames are checked and the command published in python-can's Notifier thread
(`rx_mode: notifier`), the cyclic frames are sent by python-can `ThreadBasedCyclicSendTask`s (`tx_mode: thread`),
so neither depends on the executor's load; the executor runs the subscriptions, the timeout/reconnect tick and
/diagnostics. In sim time the cyclic frames come from the ROS tick timer (sim clock).

The protocol logic is `BridgeCore` (no ROS; explicit time; one lock) so it can be tested and lock-stepped; the
node only moves values between it, the topics and the CAN transport.
"""
from __future__ import annotations

import math
import sys
import threading
from dataclasses import dataclass
from typing import Callable, Iterable, Sequence

import can
from can.broadcastmanager import ThreadBasedCyclicSendTask
from rclpy.node import Node
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64, Float64MultiArray

from .. import topics
from ..core.params import load_config
from ..errors import ConfigError
from ..io.can_codec import (MSG_CMD, MSG_DRIVER, MSG_PRESSURE, MSG_STATUS, DriverMode, DriverState, E2EReceiver,
                            E2ESender, PistonStatus, Qualifier, SpoolStatus, TcuBus)
from ..io.can_transport import BusFactory, CanTransport
from ._common import (COMMAND_QOS, DIAG_QOS, ERROR, OK, SENSOR_QOS, WARN, check_overrides, declare, spin_node,
                      diagnostic_array, run_main)

__all__ = ["BridgeCore", "CanBridgeNode", "main", "SAFE_CURRENT_A"]

SAFE_CURRENT_A = 0.0
TX_MESSAGES = (MSG_PRESSURE, MSG_STATUS, MSG_DRIVER)


@dataclass
class _Measurements:
    p_clutch: float | None = None
    p_reduced: float | None = None
    p_supply: float | None = None
    state: tuple[float, ...] | None = None
    t_last: float = -math.inf
    count: int = 0


@dataclass
class _Latched:
    """Fault bits seen since the last VLV_DriverStatus frame."""

    e2e: bool = False
    dlc: bool = False
    range: bool = False
    unknown_id: bool = False
    bus: bool = False


class BridgeCore:
    """Valve-driver side of the TCU bus without ROS: receive checks, timeout/safe state, cyclic transmit.

    All methods take the current time `now` [s] explicitly (ROS clock, sim time or a test's lock-step).
    """

    def __init__(self, bus: TcuBus, *, cmd_cycle_s: float | None = None, cmd_timeout_cycles: int | None = None,
                 tx_cycles_s: dict[str, float] | None = None, plant_stale_s: float = 0.1,
                 max_delta_counter: int | None = None, spool_stop_m: float = 1e-3, piston_contact_m: float = 2e-3,
                 piston_rest_m: float = 1e-6):
        self.bus = bus
        self.cmd_cycle_s = float(cmd_cycle_s or bus.cycle_s(MSG_CMD))
        self.timeout_cycles = int(cmd_timeout_cycles or bus.e2e[MSG_CMD].timeout_cycles)
        self.timeout_s = self.cmd_cycle_s * self.timeout_cycles
        self.tx_cycles_s = {n: float((tx_cycles_s or {}).get(n) or bus.cycle_s(n)) for n in TX_MESSAGES}
        for name, cyc in {**self.tx_cycles_s, MSG_CMD: self.cmd_cycle_s}.items():
            if not (math.isfinite(cyc) and 1e-4 <= cyc <= 10.0):
                raise ConfigError(f"cycle time of {name}: {cyc} s outside [0.0001, 10] s")
        self.plant_stale_s = float(plant_stale_s)
        self.spool_stop_m, self.piston_contact_m, self.piston_rest_m = spool_stop_m, piston_contact_m, piston_rest_m
        self.receiver = E2EReceiver(bus, (MSG_CMD,), max_delta_counter)
        self.senders = {n: E2ESender(bus, n) for n in TX_MESSAGES}
        self.frame_ids = {n: bus.frame_id(n) for n in TX_MESSAGES}
        self.meas = _Measurements()
        self.latched = _Latched()
        self.next_due: dict[str, float | None] = {n: None for n in TX_MESSAGES}
        self.last_cmd_t = -math.inf
        self.last_cmd_rx_t = -math.inf
        self.command_A = SAFE_CURRENT_A
        self.commanded_mode = DriverMode.OFF
        self.enabled = False
        self.timed_out = True           # safe state until the first valid command
        self.timeout_count = 0
        self.next_safe_t = -math.inf
        self.commands_accepted = 0
        self.cmd_rate_exceeded = 0
        self.tx_overruns = 0
        self.tx_sent = {n: 0 for n in TX_MESSAGES}
        self.bus_reconnects = 0
        self.bus_error_flag = False
        # the node may build frames in python-can's cyclic-send threads while the executor updates the state
        self.lock = threading.RLock()

    # ---- CAN -> plant ------------------------------------------------------------------------
    def on_frames(self, frames: Iterable[can.Message], now: float) -> float | None:
        """Check received frames; the current [A] to publish (latest accepted command of the batch) or None."""
        with self.lock:
            return self._on_frames(frames, now)

    def _on_frames(self, frames: Iterable[can.Message], now: float) -> float | None:
        out: float | None = None
        for msg in frames:
            res = self.receiver.check_message(msg)
            if not res.accepted:
                if res.reason in ("crc", "counter_repeat", "counter_jump"):
                    self.latched.e2e = True
                elif res.reason == "wrong_dlc":
                    self.latched.dlc = True
                elif res.reason == "out_of_range":
                    self.latched.range = True
                elif res.reason in ("unknown_id", "not_rx"):
                    self.latched.unknown_id = True
                elif res.reason == "error_frame":
                    self.latched.bus = True
                continue
            if res.name != MSG_CMD:  # the receiver only accepts MSG_CMD; belt and braces
                continue
            v = res.values
            arrival = msg.timestamp or now  # wall-clock arrival stamp of the interface when it gives one
            if arrival - self.last_cmd_rx_t < 0.5 * self.cmd_cycle_s:
                self.cmd_rate_exceeded += 1
            self.last_cmd_rx_t = arrival
            self.commands_accepted += 1
            self.commanded_mode = DriverMode(int(v["VC_DriverMode"]))
            self.enabled = bool(v["VC_DriverEnable"]) and self.commanded_mode == DriverMode.CURRENT_CONTROL
            self.command_A = float(v["VC_CurrentSetpoint"]) if self.enabled else SAFE_CURRENT_A
            self.last_cmd_t = now
            self.timed_out = False
            out = self.command_A
        return out

    def check_timeout(self, now: float) -> float | None:
        """Safe-state current to publish now (every command cycle while timed out), else None."""
        with self.lock:
            return self._check_timeout(now)

    def _check_timeout(self, now: float) -> float | None:
        if not self.timed_out and now - self.last_cmd_t > self.timeout_s + 1e-9:
            self.timed_out = True
            self.timeout_count += 1
            self.command_A = SAFE_CURRENT_A
            self.next_safe_t = -math.inf
        if self.timed_out and now + 1e-9 >= self.next_safe_t:
            self.next_safe_t = now + self.cmd_cycle_s
            return SAFE_CURRENT_A
        return None

    @property
    def driver_state(self) -> DriverState:
        if self.timed_out:
            return DriverState.SAFE_STATE
        return DriverState.ACTIVE if self.enabled else DriverState.OFF

    # ---- plant -> CAN ------------------------------------------------------------------------
    def set_pressure(self, which: str, value_Pa: float, now: float) -> None:
        if not math.isfinite(value_Pa):
            return
        with self.lock:
            setattr(self.meas, which, float(value_Pa))
            self.meas.t_last = now
            self.meas.count += 1

    def set_state(self, values: Sequence[float], now: float) -> None:
        if len(values) >= len(topics.STATE_FIELDS) and all(math.isfinite(v) for v in values):
            state = tuple(float(v) for v in values)
            with self.lock:
                self.meas.state = state

    def plant_stale(self, now: float) -> bool:
        return now - self.meas.t_last > self.plant_stale_s

    def _values(self, name: str, now: float) -> dict[str, float]:
        m = self.meas
        if name == MSG_PRESSURE:
            have = m.p_clutch is not None and m.p_reduced is not None and m.p_supply is not None
            q = Qualifier.INIT if not have else (Qualifier.STALE if self.plant_stale(now) else Qualifier.VALID)
            return {"PR_Qualifier": float(q), "PR_ClutchPressure": m.p_clutch or 0.0,
                    "PR_ReducedPressure": m.p_reduced or 0.0, "PR_SupplyPressure": m.p_supply or 0.0}
        if name == MSG_STATUS:
            x, xp, _q, i_coil, _v = m.state if m.state is not None else (0.0, 0.0, 0.0, 0.0, 0.0)
            spool = SpoolStatus.AT_STOP if abs(x) >= self.spool_stop_m * 0.999 else (
                SpoolStatus.SUPPLY_OPEN if x > 0.0 else SpoolStatus.TANK_OPEN)
            piston = PistonStatus.CONTACT if xp >= self.piston_contact_m else (
                PistonStatus.STROKING if xp > self.piston_rest_m else PistonStatus.RETRACTED)
            return {"ST_SpoolStatus": float(spool), "ST_PistonStatus": float(piston), "ST_SpoolPosition": x,
                    "ST_PistonPosition": max(xp, 0.0), "ST_CoilCurrent": max(i_coil, 0.0)}
        lat = self.latched
        rx = self.receiver
        vals = {"DS_DriverState": float(self.driver_state), "DS_FltCmdTimeout": float(self.timed_out),
                "DS_FltCmdE2E": float(lat.e2e), "DS_FltCmdDlc": float(lat.dlc), "DS_FltCmdRange": float(lat.range),
                "DS_FltUnknownId": float(lat.unknown_id), "DS_FltPlantStale": float(self.plant_stale(now)),
                "DS_FltBusError": float(lat.bus or self.bus_error_flag),
                "DS_RxDropCount": float(min(rx.dropped_total, 65535)),
                "DS_CmdTimeoutCount": float(min(self.timeout_count, 255)),
                "DS_BusReconnectCount": float(min(self.bus_reconnects, 255))}
        self.latched = _Latched()
        self.bus_error_flag = False
        return vals

    def frame_data(self, name: str, now: float) -> bytes:
        """The next E2E-protected payload of one transmitted message (values saturate at the DBC range)."""
        with self.lock:
            self.tx_sent[name] += 1
            return self.senders[name].frame(self._values(name, now), saturate=True)

    def due_frames(self, now: float) -> list[can.Message]:
        """Frames whose cycle is due at `now` (first ones right away); late by > 1 cycle -> resync, counted."""
        out = []
        for name in TX_MESSAGES:
            due = self.next_due[name]
            cyc = self.tx_cycles_s[name]
            if due is not None and now + 1e-9 < due:
                continue
            if due is None or now - due > cyc:
                if due is not None:
                    self.tx_overruns += 1
                due = now
            self.next_due[name] = due + cyc
            out.append(can.Message(arbitration_id=self.frame_ids[name], is_extended_id=False,
                                   data=self.frame_data(name, now)))
        return out

    def counters(self) -> dict[str, int | float | str]:
        rx = self.receiver
        d: dict[str, int | float | str] = {"commands_accepted": self.commands_accepted,
                                           "frames_lost_in_sequence": rx.lost, "dropped_total": rx.dropped_total}
        d.update({f"dropped_{k}": v for k, v in rx.dropped.items()})
        d.update({"cmd_timeouts": self.timeout_count, "cmd_rate_exceeded": self.cmd_rate_exceeded,
                  "tx_overruns": self.tx_overruns, "driver_state": self.driver_state.name,
                  "command_A": self.command_A, "measurements": self.meas.count})
        d.update({f"tx_{k}": v for k, v in self.tx_sent.items()})
        return d


class _TransportSend:
    """What python-can's cyclic task sends through: the transport, which survives reconnects and never raises."""

    def __init__(self, transport: CanTransport):
        self.transport = transport

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.transport.send(msg)


class CanBridgeNode(Node):
    """ROS adapter around `BridgeCore` and a `CanTransport`; `bus_factory` lets tests inject a failing bus."""

    def __init__(self, node_name: str = "can_bridge", *, bus_factory: BusFactory | None = None, **kwargs):
        self._closed = False
        self.transport: CanTransport | None = None
        super().__init__(node_name, **kwargs)
        self.interface = declare(self, "interface", "socketcan", "python-can interface (socketcan, virtual, ...)",
                                 read_only=True)
        self.channel = declare(self, "channel", "vcan0", "CAN channel (vcan0, can0, a virtual bus name)",
                               read_only=True)
        self.bitrate = declare(self, "bitrate", 500000, "nominal bit rate [bit/s]", lo=10000, hi=8000000,
                               read_only=True)
        self.fd = declare(self, "fd", False, "send CAN FD frames", read_only=True)
        dbc = declare(self, "dbc_path", "", "DBC file; empty = bundled config/can/tcu_bus.dbc", read_only=True)
        cmd_cycle = declare(self, "cmd_cycle_s", 0.0, "TCU command cycle [s]; 0 = DBC GenMsgCycleTime", lo=0.0,
                            hi=10.0, read_only=True)
        timeout_cycles = declare(self, "cmd_timeout_cycles", 0, "missed command cycles -> safe state; 0 = DBC",
                                 lo=0, hi=255, read_only=True)
        max_delta = declare(self, "max_delta_counter", 0, "largest accepted counter step; 0 = DBC", lo=0, hi=14,
                            read_only=True)
        cycles = {MSG_PRESSURE: declare(self, "pressure_cycle_s", 0.0, "VLV_Pressure cycle [s]; 0 = DBC", lo=0.0,
                                        hi=10.0, read_only=True),
                  MSG_STATUS: declare(self, "status_cycle_s", 0.0, "VLV_Status cycle [s]; 0 = DBC", lo=0.0, hi=10.0,
                                      read_only=True),
                  MSG_DRIVER: declare(self, "driver_status_cycle_s", 0.0, "VLV_DriverStatus cycle [s]; 0 = DBC",
                                      lo=0.0, hi=10.0, read_only=True)}
        stale = declare(self, "plant_stale_s", 0.1, "no plant measurement for this long -> qualifier STALE [s]",
                        lo=1e-3, hi=60.0)
        log_candump = declare(self, "log_candump", "", "write all traffic to this candump .log file", read_only=True)
        log_asc = declare(self, "log_asc", "", "write all traffic to this Vector .asc file", read_only=True)
        self.rx_mode = declare(self, "rx_mode", "notifier", "notifier (frames checked and the command published in "
                               "python-can's Notifier thread) or poll (frames read in the tick timer)", read_only=True,
                               additional="one of: notifier, poll")
        backoff0 = declare(self, "reconnect_backoff_min_s", 0.05, "first reconnect delay [s]", lo=1e-3, hi=60.0,
                           read_only=True)
        backoff1 = declare(self, "reconnect_backoff_max_s", 2.0, "longest reconnect delay [s]", lo=1e-3, hi=600.0,
                           read_only=True)
        diag_period = declare(self, "diagnostics_period_s", 1.0, "/diagnostics period [s]", lo=0.01, hi=60.0)
        config_path = declare(self, "config_path", "", "model YAML for the spool/piston status thresholds; "
                              "empty = bundled", read_only=True)
        self.timers_enabled = declare(self, "timers", True, "false: no timers (the caller drives tick(); "
                                      "lock-step tests)", read_only=True)
        self.tx_mode = declare(self, "tx_mode", "thread", "cyclic transmit: 'thread' (python-can cyclic send "
                               "threads, wall clock only; immune to executor load) or 'timer' (the ROS tick; "
                               "always used in sim time)", read_only=True, additional="one of: thread, timer")
        check_overrides(self)
        if self.tx_mode not in ("thread", "timer"):
            raise ConfigError(f"node {self.get_name()}: parameter 'tx_mode' must be thread or timer, "
                              f"got {self.tx_mode!r}")
        if self.rx_mode not in ("notifier", "poll"):
            raise ConfigError(f"node {self.get_name()}: parameter 'rx_mode' must be notifier or poll, "
                              f"got {self.rx_mode!r}")
        config = load_config(config_path or None)
        if config.plant_id != "valve_clutch":
            raise ConfigError(f"node {self.get_name()}: the TCU bus (DBC config/can/tcu_bus.dbc) has frames for the wet "
                              f"clutch only (VLV_Command, VLV_Pressure, VLV_Status); plant {config.plant_id!r} "
                              f"from {config_path} has none: run its nodes without the CAN bridge")
        params = config.params
        self.core = BridgeCore(TcuBus(dbc or None), cmd_cycle_s=cmd_cycle or None,
                               cmd_timeout_cycles=timeout_cycles or None,
                               tx_cycles_s={k: v for k, v in cycles.items() if v > 0},
                               plant_stale_s=stale, max_delta_counter=max_delta or None,
                               spool_stop_m=params.x_max, piston_contact_m=params.x_c)
        self.pub_cmd = self.create_publisher(Float64, topics.CURRENT_CMD, COMMAND_QOS)
        self.pub_diag = self.create_publisher(type(diagnostic_array(self.get_clock().now().to_msg(), "", "", OK, "",
                                                                    {})), topics.DIAGNOSTICS, DIAG_QOS)
        for topic, which in ((topics.PRESSURE, "p_clutch"), (topics.REDUCED_PRESSURE, "p_reduced"),
                             (topics.SUPPLY_PRESSURE, "p_supply")):
            self.create_subscription(FluidPressure, topic, self._pressure_cb(which), SENSOR_QOS)
        self.create_subscription(Float64MultiArray, topics.STATE, self._on_state, SENSOR_QOS)
        self.published_commands = 0
        self.states_received = 0
        self._rx_lock = threading.Lock()
        self.transport = CanTransport(self.interface, self.channel, self.bitrate, self.fd,
                                      use_notifier=self.rx_mode == "notifier",
                                      wake=self._wake if self.rx_mode == "notifier" else None,
                                      log_paths=[p for p in (log_candump, log_asc) if p],
                                      backoff_initial_s=backoff0, backoff_max_s=max(backoff1, backoff0),
                                      bus_factory=bus_factory)
        self._seen_reconnects = 0
        self._seen_bus_errors = 0
        self._last_level: int | None = None
        self._was_timed_out = True
        self.sim_time = bool(self.get_parameter("use_sim_time").value)
        self.tx_threads = self.timers_enabled and self.tx_mode == "thread" and not self.sim_time
        self._tasks: list[ThreadBasedCyclicSendTask] = []
        if self.timers_enabled:
            period = min([self.core.cmd_cycle_s, *([] if self.tx_threads else self.core.tx_cycles_s.values())])
            self.create_timer(period, self._on_tick)
            self.create_timer(diag_period, self.publish_diagnostics)
        if self.tx_threads:
            for name in TX_MESSAGES:
                msg = can.Message(arbitration_id=self.core.frame_ids[name], is_extended_id=False,
                                  data=bytearray(self.core.bus.by_name[name].length))
                self._tasks.append(ThreadBasedCyclicSendTask(
                    _TransportSend(self.transport), threading.Lock(), msg, self.core.tx_cycles_s[name],
                    on_error=lambda exc: True, modifier_callback=self._stamper(name)))
        self.get_logger().info(
            f"CAN bridge on {self.interface}/{self.channel} ({self.transport.state_text}), DBC {self.core.bus.path}, "
            f"command cycle {self.core.cmd_cycle_s * 1e3:g} ms, timeout {self.core.timeout_cycles} cycles")

    # ---- time / callbacks --------------------------------------------------------------------
    def now_s(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _wake(self) -> None:
        """Notifier thread: check and publish right away (rclpy publishers are thread-safe; the core is locked).
        Why not a guard condition: the EventsExecutor does not support them."""
        if not self._closed:
            try:
                self.process_rx(self.now_s())
            except Exception as exc:  # context shutting down: the next tick (if any) drains the queue
                if not self._closed:
                    self.get_logger().error(f"receive path failed: {exc!r}", throttle_duration_sec=1.0)

    def _pressure_cb(self, which: str) -> Callable[[FluidPressure], None]:
        def cb(msg: FluidPressure) -> None:
            stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            # the plant's stamp (same clock as ours: wall or sim) dates the sample; unstamped -> now
            self.core.set_pressure(which, msg.fluid_pressure, stamp if stamp > 0.0 else self.now_s())
        return cb

    def _on_state(self, msg: Float64MultiArray) -> None:
        self.core.set_state(list(msg.data), self.now_s())
        self.states_received += 1

    def _on_tick(self) -> None:
        self.tick(self.now_s())

    def _stamper(self, name: str) -> Callable[[can.Message], None]:
        def stamp(msg: can.Message) -> None:  # runs in the cyclic-send thread, just before the send
            msg.data[:] = self.core.frame_data(name, self.now_s())
        return stamp

    def _publish_current(self, value_A: float) -> None:
        self.pub_cmd.publish(Float64(data=float(value_A)))
        self.published_commands += 1

    # ---- the work (also called directly by lock-step tests) ------------------------------------
    def process_rx(self, now: float) -> None:
        """Drain received frames through the checks; publish the accepted command (one thread at a time, so
        commands are published in arrival order)."""
        with self._rx_lock:
            if self._closed or self.transport is None:  # a Notifier wake-up before start-up ended / after close
                return
            try:
                cmd = self.core.on_frames(self.transport.receive_pending(), now)
            except Exception as exc:  # never die on traffic: a bug here is reported, not fatal
                self.get_logger().error(f"receive path failed: {exc!r}", throttle_duration_sec=1.0)
                return
            if cmd is not None:
                self._publish_current(cmd)
            self._check_transitions()

    def tick(self, now: float) -> None:
        """Reconnect if due, receive, command timeout, cyclic transmit."""
        up = self.transport.maintain()
        if self.transport.stats["reconnects"] != self._seen_reconnects:
            self._seen_reconnects = self.transport.stats["reconnects"]
            self.core.bus_reconnects = self._seen_reconnects
            with self.core.lock:
                self.core.receiver.reset()
            self.get_logger().warning(f"CAN bus {self.channel} reconnected")
        st = self.transport.stats
        errors = st["tx_errors"] + st["rx_errors"] + st["error_frames"] + st["connect_failures"]
        if errors != self._seen_bus_errors or not up:
            self._seen_bus_errors = errors
            self.core.bus_error_flag = True  # latched into the next VLV_DriverStatus
        self.process_rx(now)  # drain first: a queued frame must not be mistaken for a timeout
        with self._rx_lock:
            safe = self.core.check_timeout(now)
            if safe is not None:
                self._publish_current(safe)
        if not self.tx_threads:
            for msg in self.core.due_frames(now):
                self.transport.send(msg)
        self._check_transitions()

    def _check_transitions(self) -> None:
        if self.core.timed_out != self._was_timed_out:
            self._was_timed_out = self.core.timed_out
            if self.core.timed_out:
                self.get_logger().warning(f"TCU command timeout ({self.core.timeout_cycles} cycles): safe state "
                                          f"{SAFE_CURRENT_A} A")
            else:
                self.get_logger().info("TCU commands valid again")
            self.publish_diagnostics()
        level = self.diagnostic_level()[0]
        if level != self._last_level and level == ERROR:
            self.publish_diagnostics()

    # ---- diagnostics ------------------------------------------------------------------------
    def diagnostic_level(self) -> tuple[int, str]:
        t = self.transport
        if not t.connected:
            return ERROR, f"CAN bus down: {t.last_error}; retry in {t.next_attempt_in_s:.2f} s"
        if self.core.timed_out:
            if self.core.commands_accepted == 0:
                return WARN, "waiting for the first TCU command (safe state 0 A)"
            return ERROR, f"TCU command timeout: safe state {SAFE_CURRENT_A} A"
        if t.stats["bus_off"] or t.stats["error_passive"]:
            return WARN, "bus errors reported (error-passive / bus-off seen)"
        if self.core.receiver.dropped_total:
            return WARN, "frames dropped by the receive checks"
        return OK, "running"

    def publish_diagnostics(self) -> None:
        level, text = self.diagnostic_level()
        self._last_level = level
        values: dict[str, object] = {"interface": self.interface, "channel": self.channel,
                                     "bus_state": self.transport.state_text,
                                     "published_commands": self.published_commands}
        values.update(self.core.counters())
        values.update({f"bus_{k}": v for k, v in self.transport.stats.items()})
        self.pub_diag.publish(diagnostic_array(self.get_clock().now().to_msg(), f"{self.get_name()}: CAN bridge",
                                               f"can/{self.interface}/{self.channel}", level, text, values))

    def close(self) -> None:
        if not self._closed:
            self._closed = True
            for task in getattr(self, "_tasks", []):
                task.stop()
                if task.thread is not None:
                    task.thread.join(timeout=1.0)
            if self.transport is not None:
                self.transport.close()

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def _spin(node: Node) -> None:
    spin_node(node, events=True)


def main(args: Sequence[str] | None = None) -> int:
    return run_main(CanBridgeNode, args if args is not None else sys.argv, run=_spin)


if __name__ == "__main__":
    sys.exit(main())
