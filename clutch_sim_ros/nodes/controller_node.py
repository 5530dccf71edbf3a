"""`tcu_controller`: a virtual TCU node around `core.controller.ShiftController`.

Shift requests on topics.SHIFT_REQUEST (std_msgs/Float64MultiArray), layout:

    data[0]  target clutch pressure [Pa]  (<= 0: release the clutch)
    data[1]  optional start time [s] on the node's clock (ROS time; sim time with use_sim_time);
             absent or <= 0: start with the next pressure sample

`transport: ros` (default): one current command (std_msgs/Float64, A) per received clutch-pressure sample,
timed by the sample's stamp, so a lock-stepped sim-time loop is deterministic. A repeated stamp (the plant
re-sent a sample) is answered with the same command without advancing the controller.
`transport: can`: the same controller over `clutch_sim_ros.io.can_tcu.CanTcuTransport`, polled every
`can_cycle_s` on the node clock.

Gains, limits and profile timings are parameters; the parameter callback rejects invalid combinations with
the reason from `core.controller.settings_problem`.
"""
from __future__ import annotations

import math
import sys
from typing import Any, Sequence

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64, Float64MultiArray

from .. import topics
from ..core.controller import ControllerSettings, ShiftController, settings_problem
from ..errors import ConfigError
from ._common import (COMMAND_QOS, DIAG_QOS, OK, SENSOR_QOS, WARN, check_overrides, declare, spin_node, diagnostic_array,
                      run_main, setup_realtime, stamp_seconds)

__all__ = ["TcuControllerNode", "main", "SETTING_DOCS"]

# parameter name -> (description, lower bound, upper bound); the bounds are coarse sanity ranges,
# the cross-checks are settings_problem()'s
SETTING_DOCS: dict[str, tuple[str, float, float]] = {
    "threshold_A": ("feed-forward map: threshold current i0 [A] (seed 004 eq. 5)", 0.0, 2.0),
    "slope_Pa_per_A": ("feed-forward map: slope m [Pa/A]", 1.0e4, 1.0e8),
    "offset_Pa": ("feed-forward map: pressure n at the threshold [Pa]", -5.0e5, 5.0e5),
    "fast_fill_current_A": ("fast-fill pulse current [A]", 0.0, 5.0),
    "fast_fill_time_s": ("fast-fill pulse duration [s]", 0.0, 1.0),
    "fill_hold_pressure_Pa": ("fill-hold (kiss-point) pressure [Pa]", 0.0, 2.5e6),
    "fill_hold_time_s": ("fill-hold duration [s]", 0.0, 2.0),
    "ramp_time_s": ("set-point ramp from fill-hold to target [s]", 0.0, 10.0),
    "kp_A_per_Pa": ("PI proportional gain [A/Pa]", 0.0, 1.0e-5),
    "ki_A_per_Pa_s": ("PI integral gain [A/(Pa s)]", 0.0, 1.0e-3),
    "min_current_A": ("lower current limit [A]", 0.0, 5.0),
    "max_current_A": ("upper current limit [A]", 0.0, 5.0),
    "max_target_Pa": ("largest accepted shift target [Pa]", 1.0e4, 5.0e7),
}


class TcuControllerNode(Node):
    """Virtual TCU; in-process use: construct, then spin with any executor."""

    def __init__(self, node_name: str = "tcu_controller", **kwargs: Any):
        super().__init__(node_name, **kwargs)
        defaults = ControllerSettings().flat()
        values = {name: declare(self, name, float(defaults[name]), doc, lo=lo, hi=hi)
                  for name, (doc, lo, hi) in SETTING_DOCS.items()}
        self.transport_kind = declare(self, "transport", "ros", "'ros' (topics) or 'can' (io.can_tcu)",
                                      read_only=True, additional="one of: ros, can")
        self.can_interface = declare(self, "can_interface", "virtual", "python-can interface (transport can)",
                                     read_only=True)
        self.can_channel = declare(self, "can_channel", "vcan0", "CAN channel (transport can)", read_only=True)
        self.can_bitrate = declare(self, "can_bitrate", 500000, "CAN bitrate [bit/s] (transport can)", lo=10000,
                                   hi=8000000, read_only=True)
        self.can_fd = declare(self, "can_fd", False, "CAN FD frames (transport can)", read_only=True)
        self.can_cycle_s = declare(self, "can_cycle_s", 0.001, "CAN control cycle [s] (transport can)", lo=1e-4,
                                   hi=1.0, read_only=True)
        self.auto_target = declare(self, "auto_shift_target_Pa", 0.0, "scripted shift: target [Pa]; 0 = none",
                                   lo=0.0, hi=5.0e7)
        self.auto_delay = declare(self, "auto_shift_delay_s", 0.2, "scripted shift: start this long after the "
                                  "first pressure sample [s]", lo=0.0, hi=3600.0)
        diag_rate = declare(self, "diagnostics_rate_hz", 2.0, "diagnostics rate [Hz] (node clock)", lo=0.1, hi=50.0)
        self.realtime_priority = declare(self, "realtime_priority", 0, "SCHED_FIFO priority of the TCU process "
                                         "(1-98; 0 = normal scheduling); needs CAP_SYS_NICE", lo=0, hi=98,
                                         read_only=True)
        check_overrides(self)
        if self.transport_kind not in ("ros", "can"):
            raise ConfigError(f"node {self.get_name()}: parameter 'transport' must be 'ros' or 'can', "
                              f"got {self.transport_kind!r}")
        settings = ControllerSettings().replace(**values)
        problem = settings_problem(settings)
        if problem:
            raise ConfigError(f"node {self.get_name()}: {problem}")
        self.ctrl = ShiftController(settings)
        self._first_t: float | None = None
        self._last_stamp: tuple[int, int] | None = None
        self.samples = 0
        self.last_pressure_Pa = math.nan
        self.transport = None
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.pub_diag = self.create_publisher(type(diagnostic_array(self.get_clock().now().to_msg(), "", "", OK, "",
                                                                    {})), topics.DIAGNOSTICS, DIAG_QOS)
        self.create_subscription(Float64MultiArray, topics.SHIFT_REQUEST, self._on_shift_request, COMMAND_QOS)
        if self.transport_kind == "ros":
            self.pub_cmd = self.create_publisher(Float64, topics.CURRENT_CMD, COMMAND_QOS)
            self.create_subscription(FluidPressure, topics.PRESSURE, self._on_pressure, SENSOR_QOS)
        else:
            self.transport = self._open_can()
            self.create_timer(self.can_cycle_s, self._on_can_cycle)
        self.create_timer(1.0 / diag_rate, self.publish_diagnostics)
        self.get_logger().info(f"TCU controller up (transport {self.transport_kind})")

    # ---- parameters -------------------------------------------------------------------------
    def _on_set_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changes = {p.name: float(p.value) for p in params if p.name in SETTING_DOCS}
        for p in params:
            if p.name == "auto_shift_target_Pa":
                self.auto_target = float(p.value)
            elif p.name == "auto_shift_delay_s":
                self.auto_delay = float(p.value)
        if not changes:
            return SetParametersResult(successful=True)
        try:
            candidate = self.ctrl.settings.replace(**changes)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        problem = settings_problem(candidate)
        if problem:
            return SetParametersResult(successful=False, reason=problem)
        self.ctrl.set_settings(candidate)
        return SetParametersResult(successful=True)

    # ---- shift requests ---------------------------------------------------------------------
    def _on_shift_request(self, msg: Float64MultiArray) -> None:
        data = list(msg.data)
        if not data or len(data) > 2:
            self.get_logger().error(f"shift request ignored: expected [target_Pa] or [target_Pa, t_start_s], "
                                    f"got {len(data)} values")
            return
        target = float(data[0])
        t_start = float(data[1]) if len(data) == 2 and data[1] > 0 else -math.inf
        try:
            self.ctrl.request(target, t_start)
        except ConfigError as exc:
            self.get_logger().error(f"shift request ignored: {exc}")
            return
        self.get_logger().info(f"shift request: target {target / 1e5:.3f} bar"
                               + (f" at t = {t_start:.3f} s" if math.isfinite(t_start) else ""))

    def _first_sample(self, t: float) -> None:
        self._first_t = t
        if self.auto_target > 0.0:
            self.ctrl.request(self.auto_target, t + self.auto_delay)

    # ---- ROS transport ----------------------------------------------------------------------
    def _on_pressure(self, msg: FluidPressure) -> None:
        key = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if key == self._last_stamp:  # the plant re-sent this sample: same answer, controller untouched
            self.pub_cmd.publish(Float64(data=self.ctrl.current_A))
            return
        self._last_stamp = key
        t = stamp_seconds(msg.header.stamp)
        if self._first_t is None:
            self._first_sample(t)
        self.samples += 1
        self.last_pressure_Pa = msg.fluid_pressure
        self.pub_cmd.publish(Float64(data=self.ctrl.update(t, msg.fluid_pressure)))

    # ---- CAN transport ----------------------------------------------------------------------
    def _open_can(self):
        try:
            from ..io.can_tcu import CanTcuTransport
        except ImportError as exc:
            raise ConfigError(f"node {self.get_name()}: transport 'can' needs clutch_sim_ros.io.can_tcu "
                              f"(CanTcuTransport), which could not be imported: {exc}") from None
        try:
            return CanTcuTransport(self.can_interface, self.can_channel, int(self.can_bitrate), bool(self.can_fd),
                                   float(self.can_cycle_s))
        except ConfigError:
            raise
        except Exception as exc:  # python-can raises its own family; name the bus in one line
            raise ConfigError(f"node {self.get_name()}: cannot open CAN {self.can_interface}:{self.can_channel}: "
                              f"{exc}") from None

    def _on_can_cycle(self) -> None:
        fb = self.transport.poll()
        if fb is None:
            self.transport.send_current(self.ctrl.current_A, True)
            return
        t = self.get_clock().now().nanoseconds * 1e-9
        if self._first_t is None:
            self._first_sample(t)
        self.samples += 1
        self.last_pressure_Pa = float(fb["p_clutch_Pa"])
        self.transport.send_current(self.ctrl.update(t, self.last_pressure_Pa), True)

    # ---- diagnostics / shutdown -------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        c = self.ctrl
        level, text = (OK, f"phase {c.phase.name}") if self.samples else (WARN, "no pressure feedback yet")
        values = {"phase": c.phase.name, "target_Pa": c.target_Pa, "setpoint_Pa": c.setpoint_Pa,
                  "pressure_Pa": self.last_pressure_Pa, "current_A": c.current_A, "integral_A": c.integral_A,
                  "samples": self.samples, "transport": self.transport_kind}
        self.pub_diag.publish(diagnostic_array(self.get_clock().now().to_msg(), f"{self.get_name()}: tcu",
                                               "clutch_sim_ros/tcu", level, text, values))

    def close(self) -> None:
        if self.transport is not None:
            try:
                self.transport.send_current(0.0, False)
            except Exception:  # the bus may already be gone at shutdown
                pass
            self.transport.close()
            self.transport = None


def _spin(node: Node) -> None:
    if node.realtime_priority:
        setup_realtime(node, node.realtime_priority)
    spin_node(node, events=False)


def main(args: Sequence[str] | None = None) -> int:
    return run_main(TcuControllerNode, args if args is not None else sys.argv, run=_spin)


if __name__ == "__main__":
    sys.exit(main())
