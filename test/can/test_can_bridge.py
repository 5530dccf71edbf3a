"""The can_bridge node in-process on real python-can `virtual` buses with real rclpy pub/sub:
CAN -> ROS commands, ROS -> CAN measurements, fault injection (CRC, counter jumps, timeout -> safe state,
10x flood, bus-off from a failing bus + reconnect), /diagnostics, and parameter errors."""
from __future__ import annotations

import os
import subprocess
import sys

import can
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64, Float64MultiArray

from clutch_sim_ros import topics
from clutch_sim_ros.io.can_codec import MSG_CMD, DriverState, E2ESender, TcuBus
from clutch_sim_ros.io.can_tcu import CanTcuTransport
from clutch_sim_ros.nodes.can_bridge_node import CanBridgeNode

from .can_helpers import FailingBus, RosContext, failing_factory, params, spin_for, spin_until, unique_channel

BUS = TcuBus()
CMD_ID = BUS.frame_id(MSG_CMD)


@pytest.fixture
def ros(ros_domain, monkeypatch):
    # every node of these tests lives in this process (one DDS participant): discovery OFF keeps them isolated
    # from other test runs on the same host that happen to use the same ROS_DOMAIN_ID (and sends nothing at all)
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "OFF")
    ctx = RosContext()
    yield ctx
    ctx.close()


class Probe:
    """A test node: records CURRENT_CMD and /diagnostics, publishes plant measurements."""

    def __init__(self, ros):
        import rclpy

        self.node = ros.add(rclpy.create_node("probe"))
        self.cmds: list[float] = []
        self.diags: list = []
        self.node.create_subscription(Float64, topics.CURRENT_CMD, lambda m: self.cmds.append(m.data), 100)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, lambda m: self.diags.append(m), 100)
        self.pubs = {t: self.node.create_publisher(FluidPressure, t, 10)
                     for t in (topics.PRESSURE, topics.REDUCED_PRESSURE, topics.SUPPLY_PRESSURE)}
        self.pub_state = self.node.create_publisher(Float64MultiArray, topics.STATE, 10)

    def publish_plant(self, p_clutch: float, p_reduced: float, p_supply: float, state: list[float]) -> None:
        for topic, value in ((topics.PRESSURE, p_clutch), (topics.REDUCED_PRESSURE, p_reduced),
                             (topics.SUPPLY_PRESSURE, p_supply)):
            msg = FluidPressure()
            msg.fluid_pressure = value
            self.pubs[topic].publish(msg)
        self.pub_state.publish(Float64MultiArray(data=state))

    def last_diag_values(self) -> dict[str, str]:
        st = self.diags[-1].status[0]
        return {kv.key: kv.value for kv in st.values}


def bridge_node(ros, channel: str, **overrides) -> CanBridgeNode:
    factory = overrides.pop("bus_factory", None)
    p = dict(interface="virtual", channel=channel)
    p.update(overrides)
    return ros.add(CanBridgeNode(parameter_overrides=params(**p), bus_factory=factory))


def wait_matched(ros, probe, bridge):
    spin_until(ros.executor, lambda: bridge.pub_cmd.get_subscription_count() >= 1 and
               all(p.get_subscription_count() >= 1 for p in [*probe.pubs.values(), probe.pub_state]))


def test_tcu_commands_reach_ros_and_plant_measurements_reach_the_tcu(ros):
    ch = unique_channel("loop")
    bridge = bridge_node(ros, ch)
    probe = Probe(ros)
    wait_matched(ros, probe, bridge)
    with CanTcuTransport("virtual", ch, 500000, False, 0.01) as tcu:
        tcu.send_current(0.6306)    # rounds to the 1 mA grid
        spin_until(ros.executor, lambda: probe.cmds and abs(probe.cmds[-1] - 0.631) < 1e-9)
        probe.publish_plant(4.567e5, 5.1e5, 1.0e6, [0.0004, 0.0021, 1e-6, 0.63, 0.0])
        spin_until(ros.executor, lambda: tcu.poll() is not None and tcu.status() is not None
                   and tcu.status()["ST_PistonPosition"] > 0)
        fb = tcu.poll()
        assert fb == pytest.approx({"p_clutch_Pa": 4.57e5, "p_reduced_Pa": 5.1e5, "p_supply_Pa": 1.0e6}, abs=1e-6)
        status = tcu.status()
        assert status["ST_SpoolPosition"] == pytest.approx(0.0004, abs=1e-7)
        assert status["ST_PistonPosition"] == pytest.approx(0.0021, abs=1e-6)
        assert status["ST_PistonStatus"] == 2 and status["ST_SpoolStatus"] == 1  # contact; supply edge open
        spin_until(ros.executor, lambda: tcu.poll() and tcu.driver_status() is not None
                   and tcu.driver_status()["DS_DriverState"] == DriverState.ACTIVE)
        assert tcu.receiver.dropped_total == 0
        tcu.send_current(0.2, enable=False)  # driver off -> 0 A
        spin_until(ros.executor, lambda: probe.cmds[-1] == 0.0 and bridge.core.driver_state == DriverState.OFF)
    assert set(probe.cmds) <= {0.0, 0.631}  # nothing but the safe state before the first frame, and the set-point


def test_crc_errors_and_counter_jumps_never_act_and_are_counted(ros):
    ch = unique_channel("e2e")
    bridge = bridge_node(ros, ch, rx_mode="poll", timers=False)
    probe = Probe(ros)
    wait_matched(ros, probe, bridge)
    tx = can.Bus(interface="virtual", channel=ch)
    sender = E2ESender(BUS, MSG_CMD)
    t = 0.0

    def send(data: bytes) -> None:
        nonlocal t
        tx.send(can.Message(arbitration_id=CMD_ID, is_extended_id=False, data=data))
        t += 0.01
        bridge.tick(t)

    for _ in range(5):
        send(sender.frame({"VC_CurrentSetpoint": 0.5, "VC_DriverEnable": 1, "VC_DriverMode": 1}))
    for k in range(10):  # CRC errors carrying a dangerous set-point
        bad = bytearray(sender.frame({"VC_CurrentSetpoint": 2.0, "VC_DriverEnable": 1, "VC_DriverMode": 1}))
        bad[0] ^= 1 << (k % 8)
        send(bytes(bad))
    for jump in (3, 5, 9):  # counter jumps, then the in-sequence frame after each is valid again
        sender.counter = (sender.counter + jump - 1) & 0xF
        send(sender.frame({"VC_CurrentSetpoint": 1.9, "VC_DriverEnable": 1, "VC_DriverMode": 1}))
        send(sender.frame({"VC_CurrentSetpoint": 0.55, "VC_DriverEnable": 1, "VC_DriverMode": 1}))
    repeated = sender.frame({"VC_CurrentSetpoint": 0.55, "VC_DriverEnable": 1, "VC_DriverMode": 1})
    send(repeated)
    send(repeated)  # the very same frame again -> counter repeat
    tx.send(can.Message(arbitration_id=0x321, is_extended_id=False, data=bytes(8)))  # not in the DBC
    tx.send(can.Message(arbitration_id=CMD_ID, is_extended_id=False, data=bytes(7)))  # wrong DLC
    tx.send(can.Message(arbitration_id=CMD_ID, is_extended_id=True, data=repeated))  # 29-bit ID: not ours
    bridge.tick(t)
    published = bridge.published_commands
    spin_until(ros.executor, lambda: len(probe.cmds) >= published)
    assert max(probe.cmds) == pytest.approx(0.55)  # 2.0 A (bad CRC) and 1.9 A (jumps) never reached ROS
    c = bridge.core.counters()
    assert c["dropped_crc"] == 10 and c["dropped_counter_jump"] == 3 and c["dropped_counter_repeat"] == 1
    assert c["dropped_unknown_id"] == 2 and c["dropped_wrong_dlc"] == 1
    assert c["commands_accepted"] == 5 + 3 + 1
    bridge.publish_diagnostics()
    spin_until(ros.executor, lambda: probe.diags and probe.last_diag_values().get("dropped_crc") == "10")
    assert probe.diags[-1].status[0].level == bytes([1])  # WARN: frames dropped
    tx.shutdown()


def test_command_timeout_gives_safe_state_and_recovers(ros):
    ch = unique_channel("timeout")
    bridge = bridge_node(ros, ch, rx_mode="poll", timers=False, driver_status_cycle_s=0.01)
    probe = Probe(ros)
    wait_matched(ros, probe, bridge)
    tcu = CanTcuTransport("virtual", ch, 500000, False, 0.01, periodic=False)
    t = 0.0
    for _ in range(10):
        tcu.send_current(0.7)
        t += 0.01
        bridge.tick(t)
    assert not bridge.core.timed_out and bridge.core.command_A == pytest.approx(0.7)
    # the TCU falls silent: 3 cycles of 10 ms are still fine, the 4th is a timeout
    for k in range(1, 4):
        bridge.tick(t + 0.01 * k)
        assert not bridge.core.timed_out
    n_before = bridge.published_commands
    bridge.tick(t + 0.0401)
    assert bridge.core.timed_out and bridge.core.driver_state == DriverState.SAFE_STATE
    for k in range(1, 6):  # the safe state is re-published every command cycle while the TCU stays silent
        bridge.tick(t + 0.0401 + 0.01 * k)
    assert bridge.published_commands - n_before == 6
    spin_until(ros.executor, lambda: len(probe.cmds) >= bridge.published_commands)
    assert probe.cmds[-1] == 0.0 and probe.cmds[n_before - 1] == pytest.approx(0.7)
    spin_until(ros.executor, lambda: any(d.status[0].level == bytes([2]) and "timeout" in d.status[0].message
                                         for d in probe.diags))
    # the TCU sees it too: VLV_DriverStatus says SAFE_STATE with the timeout fault bit
    tcu.poll()
    ds = tcu.driver_status()
    assert ds["DS_DriverState"] == DriverState.SAFE_STATE and ds["DS_FltCmdTimeout"] == 1
    assert ds["DS_CmdTimeoutCount"] == 1
    t += 0.1
    tcu.send_current(0.65)
    bridge.tick(t)
    assert not bridge.core.timed_out and bridge.core.command_A == pytest.approx(0.65)
    spin_until(ros.executor, lambda: probe.cmds[-1] == pytest.approx(0.65))
    tcu.close()


def test_flood_at_ten_times_the_nominal_rate(ros):
    """1 ms frames against a 10 ms cycle, through the Notifier thread: every valid frame is checked and
    counted, the latest set-point wins, garbage at the same rate is all dropped, and the node keeps running."""
    ch = unique_channel("flood")
    bridge = bridge_node(ros, ch)           # notifier mode, timers on, wall clock
    probe = Probe(ros)
    wait_matched(ros, probe, bridge)
    tx = can.Bus(interface="virtual", channel=ch)
    sender = E2ESender(BUS, MSG_CMD)
    n = 1000
    import time as _time
    for k in range(n):
        tx.send(can.Message(arbitration_id=CMD_ID, is_extended_id=False,
                            data=sender.frame({"VC_CurrentSetpoint": 0.3 + 0.0003 * k, "VC_DriverEnable": 1,
                                               "VC_DriverMode": 1})))
        if k % 10 == 0:
            ros.executor.spin_once(timeout_sec=0.0)
        _time.sleep(0.001)
    spin_until(ros.executor, lambda: bridge.core.commands_accepted == n)
    assert bridge.core.receiver.dropped_total == 0
    assert bridge.core.cmd_rate_exceeded > n // 10    # the flood is visible in the diagnostics counters
    last_valid = round(0.3 + 0.0003 * (n - 1), 3)  # on the 1 mA grid
    spin_until(ros.executor, lambda: [c for c in probe.cmds if c > 0][-1:] == [pytest.approx(last_valid)])
    nonzero = [c for c in probe.cmds if c > 0]
    assert nonzero == sorted(nonzero)  # in order: the latest set-point of each batch wins
    # garbage flood: random bytes on the command ID and on foreign IDs
    import random
    rnd = random.Random(4)
    for k in range(n):
        fid = CMD_ID if k % 2 else rnd.randrange(0x800)
        tx.send(can.Message(arbitration_id=fid, is_extended_id=False, data=rnd.randbytes(rnd.randrange(9))))
        if k % 10 == 0:
            ros.executor.spin_once(timeout_sec=0.0)
    spin_until(ros.executor, lambda: bridge.core.receiver.dropped_total + bridge.core.commands_accepted >= 2 * n)
    accepted_garbage = bridge.core.commands_accepted - n
    # a random 8-byte payload passes CRC-8 + counter + range checks with p < 1/256 * 1/16: allow none here
    assert accepted_garbage == 0
    spin_for(ros.executor, 0.05)
    assert [c for c in probe.cmds if c > 0][-1] == pytest.approx(last_valid)  # garbage never commanded anything
    assert bridge.context.ok() and bridge.transport.connected
    tx.shutdown()


def test_bus_off_and_vanished_interface_reconnect_with_backoff(ros):
    FailingBus.state_flags.update(broken=False, opens=0, open_fails=0, refuse_open=False)
    ch = unique_channel("busoff")
    bridge = bridge_node(ros, ch, bus_factory=failing_factory, reconnect_backoff_min_s=0.02,
                         reconnect_backoff_max_s=0.2, diagnostics_period_s=0.05)
    probe = Probe(ros)
    wait_matched(ros, probe, bridge)
    tcu = CanTcuTransport("virtual", ch, 500000, False, 0.01)
    tcu.send_current(0.4)
    spin_until(ros.executor, lambda: bridge.core.commands_accepted > 5)
    # bus-off: send/recv raise CanOperationError; then the interface refuses to reopen for a while
    FailingBus.state_flags.update(broken=True, refuse_open=True)
    spin_until(ros.executor, lambda: not bridge.transport.connected)
    spin_until(ros.executor, lambda: FailingBus.state_flags["open_fails"] >= 3)
    st = bridge.transport.stats
    assert st["tx_errors"] + st["rx_errors"] >= 1 and st["connect_failures"] >= 3
    spin_until(ros.executor, lambda: any(d.status[0].level == bytes([2]) and "CAN bus down" in d.status[0].message
                                         for d in probe.diags))
    # the node stays alive and (TCU unreachable) drops to the safe state
    spin_until(ros.executor, lambda: bridge.core.timed_out and probe.cmds and probe.cmds[-1] == 0.0)
    FailingBus.state_flags.update(broken=False, refuse_open=False)
    spin_until(ros.executor, lambda: bridge.transport.connected and bridge.transport.stats["reconnects"] >= 1)
    spin_until(ros.executor, lambda: not bridge.core.timed_out and probe.cmds[-1] == pytest.approx(0.4))
    spin_until(ros.executor, lambda: probe.diags[-1].status[0].level != bytes([2]))
    assert int(probe.last_diag_values()["bus_reconnects"]) >= 1
    tcu.close()


def test_bus_off_error_frame_is_counted_and_reconnects(ros):
    ch = unique_channel("errframe")
    bridge = bridge_node(ros, ch, reconnect_backoff_min_s=0.01)
    tx = can.Bus(interface="virtual", channel=ch)
    tx.send(can.Message(arbitration_id=0x004, is_error_frame=True, data=bytes([0, 0x20, 0, 0, 0, 0, 0, 0])))
    spin_until(ros.executor, lambda: bridge.transport.stats["error_passive"] == 1)
    assert bridge.diagnostic_level()[0] == 1  # WARN after error-passive
    tx.send(can.Message(arbitration_id=0x040, is_error_frame=True, data=bytes(8)))
    spin_until(ros.executor, lambda: bridge.transport.stats["bus_off"] == 1)
    spin_until(ros.executor, lambda: bridge.transport.stats["reconnects"] >= 1 and bridge.transport.connected)
    assert bridge.core.receiver.dropped["error_frame"] == 2 and bridge.core.commands_accepted == 0
    tx.shutdown()


def test_bad_parameter_is_one_line_exit_2(ros_domain):
    env = dict(os.environ)
    proc = subprocess.run([sys.executable, "-m", "clutch_sim_ros.nodes.can_bridge_node", "--ros-args",
                           "-p", "interface:=virtual", "-p", "rx_mode:=bogus"], capture_output=True, text=True,
                          timeout=60, env=env, cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert proc.returncode == 2
    lines = [ln for ln in proc.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "rx_mode" in lines[0] and "Traceback" not in proc.stderr
    proc = subprocess.run([sys.executable, "-m", "clutch_sim_ros.nodes.can_bridge_node", "--ros-args",
                           "-p", "interface:=virtual", "-p", "dbc_path:=/nonexistent/bus.dbc"],
                          capture_output=True, text=True, timeout=60, env=env)
    assert proc.returncode == 2 and "/nonexistent/bus.dbc" in proc.stderr and "Traceback" not in proc.stderr


def test_sim_time_cycles_and_timeout_follow_the_clock(ros):
    """use_sim_time: the cyclic frames and the command timeout run on /clock, not on the wall clock."""
    import rclpy
    from rosgraph_msgs.msg import Clock

    ch = unique_channel("simtime")
    bridge = bridge_node(ros, ch, use_sim_time=True)
    assert not bridge.tx_threads  # sim time: frames come from the ROS tick on the sim clock
    clock_node = ros.add(rclpy.create_node("sim_clock"))
    pub_clock = clock_node.create_publisher(Clock, topics.CLOCK, 10)
    tcu = CanTcuTransport("virtual", ch, 500000, False, 0.01, periodic=False)
    spin_until(ros.executor, lambda: pub_clock.get_subscription_count() >= 1)

    def advance_to(t_ns: int) -> None:
        pub_clock.publish(Clock(clock=rclpy.time.Time(nanoseconds=t_ns).to_msg()))
        spin_until(ros.executor, lambda: bridge.get_clock().now().nanoseconds >= t_ns)
        for _ in range(3):
            ros.executor.spin_once(timeout_sec=0.0)

    t_ns = 1_000_000_000
    advance_to(t_ns)
    sent0 = bridge.core.tx_sent["VLV_Pressure"]
    for k in range(200):  # 200 ms of sim time in 1 ms steps, a TCU frame every 10 ms
        if k % 10 == 0:
            tcu.send_current(0.5)
            spin_until(ros.executor, lambda: bridge.core.commands_accepted >= k // 10 + 1)
        t_ns += 1_000_000
        advance_to(t_ns)
    assert abs((bridge.core.tx_sent["VLV_Pressure"] - sent0) - 20) <= 2   # one per 10 ms of *sim* time
    assert bridge.core.timeout_count == 0 and not bridge.core.timed_out
    for _ in range(45):  # the TCU falls silent: 3 cycles (30 ms sim) later the safe state
        t_ns += 1_000_000
        advance_to(t_ns)
    assert bridge.core.timed_out and bridge.core.timeout_count == 1
    tcu.close()
