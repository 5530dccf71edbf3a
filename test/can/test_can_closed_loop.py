"""Virtual TCU over CAN, full loop in lock-step sim time:

    ShiftController -> CanTcuTransport -> virtual CAN -> can_bridge -> /clutch/current_cmd (DDS)
    -> valve_plant (ValvePlantNode, sim time) -> /clutch/pressure ... (DDS) -> can_bridge -> virtual CAN
    -> CanTcuTransport.poll() -> ShiftController

The same controller driving the core Stepper directly (no CAN, no ROS; the ROS-only loop's arithmetic) is
the reference: the CAN loop reaches the target and tracks the reference within the CAN quantisation
(1 mA, 0.01 bar)."""
from __future__ import annotations

import pytest

from clutch_sim_ros.core.controller import ShiftController
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Plant
from clutch_sim_ros.io.can_tcu import CanTcuTransport
from clutch_sim_ros.nodes.can_bridge_node import CanBridgeNode
from clutch_sim_ros.nodes.plant_node import ValvePlantNode

from .can_helpers import RosContext, params, spin_until, unique_channel

TARGET_PA = 5.0e5
T_SHIFT = 0.05
DURATION = 0.6
PLANT_DT = 1e-3


@pytest.fixture
def ros(ros_domain, monkeypatch):
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")  # all nodes in this process: isolated, silent
    ctx = RosContext()
    yield ctx
    ctx.close()


def reference_trace(cycle_s: float) -> list[float]:
    """The controller on the bare core plant with the same sampling (what the ROS-only loop computes)."""
    plant = Plant(load_config())
    stp = plant.stepper(0.0, plant.config.params.p_s_nominal)
    ctrl = ShiftController()
    ctrl.request(TARGET_PA, T_SHIFT)
    n_sub = int(round(cycle_s / PLANT_DT))
    out, p = [], None
    for k in range(int(round(DURATION / cycle_s))):
        u = ctrl.update(k * cycle_s, 0.0 if p is None else p)
        for _ in range(n_sub):
            stp.step(u, plant.config.params.p_s_nominal, PLANT_DT)
        p = stp.p_clutch
        out.append(p)
    return out


def can_loop_trace(ros, cycle_s: float) -> tuple[list[float], CanBridgeNode, CanTcuTransport]:
    ch = unique_channel("shift")
    bridge = ros.add(CanBridgeNode(parameter_overrides=params(
        interface="virtual", channel=ch, rx_mode="poll", timers=False, cmd_cycle_s=cycle_s,
        pressure_cycle_s=cycle_s)))
    plant = ros.add(ValvePlantNode(parameter_overrides=params(use_sim_time=True, rate_hz=1.0 / PLANT_DT)))
    tcu = CanTcuTransport("virtual", ch, 500000, False, cycle_s, periodic=False)
    ex = ros.executor
    spin_until(ex, lambda: bridge.pub_cmd.get_subscription_count() >= 1
               and all(pub.get_subscription_count() >= 1 for pub in plant.output_publishers()))
    ctrl = ShiftController()
    ctrl.request(TARGET_PA, T_SHIFT)
    n_sub = int(round(cycle_s / PLANT_DT))
    trace = []
    for k in range(int(round(DURATION / cycle_s))):
        t = k * cycle_s
        fb = tcu.poll()
        tcu.send_current(ctrl.update(t, 0.0 if fb is None else fb["p_clutch_Pa"]))
        cmds_before = plant._cmd_count  # noqa: SLF001 - lock-step: wait until the plant has this command
        bridge.process_rx(t)
        spin_until(ex, lambda: plant._cmd_count > cmds_before)  # noqa: SLF001
        for _ in range(n_sub):
            plant.step()
        meas_before, states_before = bridge.core.meas.count, bridge.states_received
        plant.publish_outputs()
        spin_until(ex, lambda: bridge.core.meas.count >= meas_before + 3 and bridge.states_received > states_before)
        bridge.tick(t + cycle_s)
        trace.append(plant.stepper.p_clutch)
    tcu.poll()
    return trace, bridge, tcu


@pytest.mark.parametrize("cycle_s", [0.01, 0.001], ids=["10ms", "1ms"])
def test_closed_loop_shift_over_can_reaches_target_like_the_direct_loop(ros, cycle_s):
    trace, bridge, tcu = can_loop_trace(ros, cycle_s)
    ref = reference_trace(cycle_s)
    try:
        n_settle = int(round(0.45 / cycle_s))  # fill + hold + ramp are over by ~0.26 s
        tail = trace[n_settle:]
        assert min(tail) > TARGET_PA - 0.05e5 and max(tail) < TARGET_PA + 0.05e5, (min(tail), max(tail))
        assert abs(trace[-1] - ref[-1]) < 0.02e5
        assert max(abs(a - b) for a, b in zip(trace, ref)) < 0.1e5  # same transient, within CAN quantisation
        # a clean bus: no drops on either side, no timeout after the first command, frames at the cycle
        assert bridge.core.receiver.dropped_total == 0 and tcu.receiver.dropped_total == 0
        assert bridge.core.timeout_count == 0
        assert bridge.core.commands_accepted == len(trace)
        assert bridge.core.tx_sent["VLV_Pressure"] == len(trace)
        fb = tcu.poll()
        assert fb is not None and abs(fb["p_clutch_Pa"] - trace[-1]) <= 500.0 + 1e-6  # 0.01 bar LSB
    finally:
        tcu.close()
