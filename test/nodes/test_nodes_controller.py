"""tcu_controller: parameter validation over the real parameter services, the CAN branch's clear error, the core."""
from __future__ import annotations

import importlib.util

import rclpy
import subprocess
import sys

import numpy as np
import pytest
from rcl_interfaces.srv import SetParameters
from rclpy.parameter import Parameter

from clutch_sim_ros.core.controller import ControllerSettings, Phase, ShiftController, settings_problem
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Plant
from clutch_sim_ros.errors import ConfigError

from ._nodes_support import REPO, START_TIMEOUT_S, Probe, node_env, read_log, spawn, stop


def _set(probe: Probe, client, **values: float) -> list:
    req = SetParameters.Request(parameters=[Parameter(k, value=v).to_parameter_msg() for k, v in values.items()])
    fut = client.call_async(req)
    assert probe.spin_until(fut.done, 30.0)
    return fut.result().results


def test_controller_parameter_callback_rejects_with_reason(ros_domain, tmp_path):
    tcu = spawn("controller_node", {}, ros_domain, str(tmp_path))
    probe = Probe(ros_domain)
    try:
        client = probe.node.create_client(SetParameters, "/tcu_controller/set_parameters")
        assert probe.spin_until(client.service_is_ready, START_TIMEOUT_S, (tcu,)), read_log(str(tmp_path), "controller_node")
        ok = _set(probe, client, kp_A_per_Pa=2.0e-7)
        assert ok[0].successful
        bad = _set(probe, client, min_current_A=0.8, max_current_A=0.5)  # rclpy checks one by one: the 2nd fails
        assert bad[0].successful and not bad[1].successful and "min_current_A" in bad[1].reason
        fill = _set(probe, client, fast_fill_current_A=1.5)
        assert not fill[0].successful and "exceeds max_current_A" in fill[0].reason
        rng = _set(probe, client, ki_A_per_Pa_s=-1.0)  # outside the descriptor range: rclpy refuses
        assert not rng[0].successful
        ro = _set(probe, client, transport="can")  # read-only
        assert not ro[0].successful
    finally:
        probe.close()
        stop(tcu)


@pytest.mark.skipif(importlib.util.find_spec("clutch_sim_ros.io.can_tcu") is not None,
                    reason="clutch_sim_ros.io.can_tcu exists: the missing-module error path cannot be exercised")
def test_controller_can_transport_without_module_is_clear_error(ros_domain):
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros.nodes.controller_node", "--ros-args", "-p",
                          "transport:=can"], cwd=REPO, env=node_env(ros_domain), capture_output=True, text=True,
                         timeout=START_TIMEOUT_S)
    assert res.returncode == 2
    assert "clutch_sim_ros.io.can_tcu" in res.stderr and "Traceback" not in res.stderr


def test_controller_can_transport_closes_the_loop_on_a_virtual_bus(ros_domain):
    """transport 'can': the TCU node (in-process: python-can 'virtual' buses live in one process) against a plant
    that answers on the same virtual channel with E2E-protected VLV_Pressure frames."""
    can = pytest.importorskip("can")
    from rclpy.executors import SingleThreadedExecutor

    from clutch_sim_ros.io.can_codec import MSG_CMD, MSG_PRESSURE, E2EReceiver, E2ESender, Qualifier, TcuBus
    from clutch_sim_ros.nodes.controller_node import TcuControllerNode

    channel = f"tcu_test_{ros_domain}"
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=ros_domain)
    tcu = TcuControllerNode(context=ctx, parameter_overrides=[
        Parameter("transport", value="can"), Parameter("can_interface", value="virtual"),
        Parameter("can_channel", value=channel), Parameter("can_cycle_s", value=0.002),
        Parameter("auto_shift_target_Pa", value=5.0e5), Parameter("auto_shift_delay_s", value=0.05)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(tcu)
    bus_def = TcuBus()
    plant_bus = can.Bus(interface="virtual", channel=channel)
    rx = E2EReceiver(bus_def, [MSG_CMD])
    tx = E2ESender(bus_def, MSG_PRESSURE)
    stepper = Plant(load_config()).stepper(0.0, 1.0e6)
    currents: list[float] = []
    try:
        for _ in range(1500):  # 1.5 s of plant time, 1 ms per iteration
            frame = tx.frame({"PR_Qualifier": float(Qualifier.VALID), "PR_ClutchPressure": stepper.p_clutch,
                              "PR_ReducedPressure": stepper.p_clutch, "PR_SupplyPressure": 1.0e6})
            plant_bus.send(can.Message(arbitration_id=bus_def.frame_id(MSG_PRESSURE), is_extended_id=False,
                                       data=frame))
            ex.spin_once(timeout_sec=0.001)
            while (msg := plant_bus.recv(timeout=0.0)) is not None:
                res = rx.check_message(msg)
                if res.accepted:
                    currents.append(res.values["VC_CurrentSetpoint"] if res.values["VC_DriverEnable"] else 0.0)
            stepper.step(currents[-1] if currents else 0.0, 1.0e6, 1e-3)
    finally:
        ex.shutdown()
        tcu.close()
        tcu.destroy_node()
        plant_bus.shutdown()
        rclpy.shutdown(context=ctx)
    assert currents, "no TCU_ValveCmd frame received"
    # the fast-fill pulse went out over CAN (the PI may exceed it later when the wall-clock TCU outruns the
    # test's plant on a loaded machine, so this is not a bound on max(currents))
    fast_fill = ControllerSettings().profile.fast_fill_current_A
    assert any(abs(c - fast_fill) < 1e-3 for c in currents), sorted(set(round(c, 3) for c in currents))[-5:]
    assert max(currents) <= ControllerSettings().max_current_A + 1e-3  # the current limit holds
    assert tcu.ctrl.phase in (Phase.RAMP, Phase.CONTROL) and tcu.samples > 100
    assert stepper.p_clutch > 2.0e5, f"clutch pressure {stepper.p_clutch / 1e5:.2f} bar after the CAN shift"


# ---- the pure controller (no ROS) --------------------------------------------------------------------------
def _closed_loop(ctrl: ShiftController, steps: int, target: float, t_shift: float = 0.1):
    stepper = Plant(load_config()).stepper(0.0, 1.0e6)
    ctrl.request(target, t_shift)
    p, u, phases = np.zeros(steps), np.zeros(steps), []
    for k in range(steps):
        u[k] = ctrl.update(k * 1e-3, stepper.p_clutch)
        phases.append(ctrl.phase)
        stepper.step(u[k], 1.0e6, 1e-3)
        p[k] = stepper.p_clutch
    return p, u, phases


@pytest.mark.parametrize("target", [3.0e5, 5.0e5, 7.0e5])
def test_fill_strategy_phases_and_settling(target):
    p, u, phases = _closed_loop(ShiftController(), 1200, target)
    s = ControllerSettings()
    order = [ph for k, ph in enumerate(phases) if k == 0 or ph != phases[k - 1]]
    assert order == [Phase.IDLE, Phase.FAST_FILL, Phase.FILL_HOLD, Phase.RAMP, Phase.CONTROL]
    k_fill = phases.index(Phase.FAST_FILL)
    assert k_fill == 100 and u[k_fill] == s.profile.fast_fill_current_A
    assert np.all((u >= s.min_current_A) & (u <= s.max_current_A))
    assert np.all(np.abs(p[600:] - target) < 0.02 * target), f"{target}: {p[600:].min()}..{p[600:].max()}"


def test_release_and_anti_windup():
    ctrl = ShiftController(ControllerSettings().replace(max_current_A=0.6, fast_fill_current_A=0.6))  # 0.6 A cannot reach 9 bar
    p, u, _ = _closed_loop(ctrl, 800, 9.0e5)
    assert u[-1] == 0.6 and p[-1] < 9.0e5
    i_sat = ctrl.integral_A
    ctrl.request(0.0)
    assert ctrl.update(0.8, p[-1]) == 0.0 and ctrl.phase == Phase.IDLE
    # conditional integration: ~0.5 s saturated with a >= 1 bar error would wind a plain integrator up by
    # ki * e * t >= 1e-5 * 1e5 * 0.5 = 0.5 A; here it stays at what it gathered before saturating
    assert abs(i_sat) < 0.05


def test_feed_forward_map_is_seed_004_eq5():
    ff = ControllerSettings().ff
    assert ff.pressure_for(0.30) == 0.0
    assert ff.pressure_for(0.36 + 0.1) == pytest.approx(1.93e5)
    assert ff.current_for(ff.pressure_for(0.63)) == pytest.approx(0.63)


@pytest.mark.parametrize("change, needle", [
    ({"min_current_A": 0.9, "max_current_A": 0.5}, "min_current_A"),
    ({"slope_Pa_per_A": 0.0}, "slope_Pa_per_A"),
    ({"ramp_time_s": -0.1}, "ramp_time_s"),
    ({"kp_A_per_Pa": float("nan")}, "finite"),
])
def test_settings_problem_names_the_setting(change, needle):
    problem = settings_problem(ControllerSettings().replace(**change))
    assert problem and needle in problem
    with pytest.raises(ConfigError, match=needle):
        ShiftController(ControllerSettings().replace(**change))
