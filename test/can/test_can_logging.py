"""Traffic logging through python-can writers (candump .log, Vector .asc), read back with can.LogReader and
replayed with can.player onto a virtual bus where a second receiver accepts the replayed commands;
transport reconnect/back-off without ROS."""
from __future__ import annotations

import sys
import threading

import can
import can.player
import pytest

from clutch_sim_ros.errors import ConfigError
from clutch_sim_ros.io.can_codec import MSG_CMD, MSG_PRESSURE, E2EReceiver, TcuBus
from clutch_sim_ros.io.can_tcu import CanTcuTransport
from clutch_sim_ros.io.can_transport import CanTransport
from clutch_sim_ros.nodes.can_bridge_node import BridgeCore

from .can_helpers import FailingBus, failing_factory, unique_channel

BUS = TcuBus()


def run_session(channel: str, log_paths: list[str], n_cycles: int = 30) -> None:
    """A lock-step bridge core + TCU exchanging commands and pressure frames, the bridge side logged."""
    bridge_tp = CanTransport("virtual", channel, use_notifier=False, log_paths=log_paths)
    core = BridgeCore(BUS)
    tcu = CanTcuTransport("virtual", channel, 500000, False, 0.01, periodic=False)
    for k in range(n_cycles):
        t = 0.01 * k
        tcu.send_current(0.4 + 0.01 * k)
        core.on_frames(bridge_tp.receive_pending(), t)
        core.set_pressure("p_clutch", 1e5 * k / 10, t)
        core.set_pressure("p_reduced", 1e5, t)
        core.set_pressure("p_supply", 1e6, t)
        for msg in core.due_frames(t):
            bridge_tp.send(msg)
        tcu.poll()
    assert core.commands_accepted == n_cycles and tcu.poll() is not None
    tcu.close()
    bridge_tp.close()


@pytest.mark.parametrize("suffix", [".log", ".asc"])
def test_log_written_read_back_and_replayed(tmp_path, suffix):
    path = str(tmp_path / f"session{suffix}")
    run_session(unique_channel("log"), [path])
    frames = list(can.LogReader(path))
    cmd = [f for f in frames if f.arbitration_id == BUS.frame_id(MSG_CMD)]
    prs = [f for f in frames if f.arbitration_id == BUS.frame_id(MSG_PRESSURE)]
    assert len(cmd) == 30 and len(prs) >= 30
    rx = E2EReceiver(BUS, [MSG_CMD])
    setpoints = [rx.check_message(f).values["VC_CurrentSetpoint"] for f in cmd]  # E2E intact after the file
    assert setpoints == pytest.approx([0.4 + 0.01 * k for k in range(30)], abs=1e-9)
    for direction in (cmd, prs):  # each direction in time order (ASC stores stamps relative to the start)
        stamps = [f.timestamp for f in direction]
        assert stamps == sorted(stamps) and stamps[-1] > stamps[0]
    if suffix == ".asc":
        assert {f.is_rx for f in frames} == {True, False}  # direction is kept (Rx commands, Tx pressures)

    # replay with python-can's own player onto a virtual bus: a receiver accepts every replayed command
    ch = unique_channel("replay")
    listener = can.Bus(interface="virtual", channel=ch)
    argv = sys.argv
    sys.argv = ["can.player", "-i", "virtual", "-c", ch, "--ignore-timestamps", path]
    try:
        can.player.main()
    finally:
        sys.argv = argv
    rx2 = E2EReceiver(BUS, [MSG_CMD])
    got = []
    while (m := listener.recv(timeout=0.0)) is not None:
        res = rx2.check_message(m)
        if res.accepted:
            got.append(res.values["VC_CurrentSetpoint"])
    listener.shutdown()
    assert got == pytest.approx(setpoints, abs=1e-9)
    assert rx2.dropped["not_rx"] == len(frames) - len(cmd)  # the bridge's own frames are not commands


def test_unknown_log_suffix_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="session.xyz"):
        CanTransport("virtual", unique_channel("x"), log_paths=[str(tmp_path / "session.xyz")])


def test_transport_survives_failing_bus_and_backs_off():
    FailingBus.state_flags.update(broken=False, opens=0, open_fails=0, refuse_open=True)
    now = [0.0]
    tp = CanTransport("failing", unique_channel("fail"), bus_factory=failing_factory, use_notifier=False,
                      backoff_initial_s=0.1, backoff_max_s=0.4, clock=lambda: now[0])
    assert not tp.connected and tp.stats["connect_failures"] == 1
    attempts = []
    for step in range(40):  # 2 s of fake time in 50 ms steps: retries at 0.1, 0.3, 0.7, 1.1, 1.5, 1.9 s
        now[0] = 0.05 * (step + 1)
        before = tp.stats["connect_failures"]
        tp.maintain()
        if tp.stats["connect_failures"] > before:
            attempts.append(round(now[0], 2))
    assert attempts == [0.1, 0.3, 0.7, 1.1, 1.5, 1.9]   # exponential back-off, capped at 0.4 s
    msg = can.Message(arbitration_id=0xA0, is_extended_id=False, data=bytes(8))
    assert tp.send(msg) is False and tp.stats["tx_dropped_disconnected"] == 1
    FailingBus.state_flags["refuse_open"] = False
    now[0] = 2.5
    assert tp.maintain() and tp.stats["reconnects"] == 1
    assert tp.send(msg) is True
    FailingBus.state_flags["broken"] = True
    assert tp.send(msg) is False and not tp.connected and tp.stats["tx_errors"] == 1
    assert tp.receive_pending() == []
    FailingBus.state_flags["broken"] = False
    now[0] = 2.6
    assert tp.maintain() and tp.stats["reconnects"] == 2
    tp.close()


def test_notifier_recv_error_does_not_spin_or_kill_the_process():
    FailingBus.state_flags.update(broken=False, opens=0, open_fails=0, refuse_open=False)
    woke = threading.Event()
    tp = CanTransport("failing", unique_channel("nfail"), bus_factory=failing_factory, use_notifier=True,
                      wake=woke.set, backoff_initial_s=0.01)
    FailingBus.state_flags["broken"] = True
    assert woke.wait(5.0)          # the Notifier thread reported the recv error to the owner
    assert not tp.connected and tp.stats["rx_errors"] >= 1
    FailingBus.state_flags["broken"] = False
    import time
    end = time.monotonic() + 5.0
    while not tp.maintain() and time.monotonic() < end:
        time.sleep(0.01)
    assert tp.connected and tp.stats["reconnects"] == 1
    tp.close()


def test_unknown_interface_is_a_config_error():
    with pytest.raises(ConfigError, match="virtaul"):
        CanTransport("virtaul", "vcan0")


def test_tcu_close_transmits_the_final_setpoint():
    """The controller node ends with send_current(0.0, False) + close(): that disable frame must go out."""
    ch = unique_channel("close")
    listener = can.Bus(interface="virtual", channel=ch)
    tcu = CanTcuTransport("virtual", ch, 500000, False, 0.01)
    tcu.send_current(0.5)
    first = listener.recv(timeout=5.0)
    assert first is not None and BUS.decode(MSG_CMD, first.data)["VC_CurrentSetpoint"] == pytest.approx(0.5)
    tcu.send_current(0.0, False)
    tcu.close()
    rx = E2EReceiver(BUS, [MSG_CMD])
    last = None
    while (m := listener.recv(timeout=0.0)) is not None:
        res = rx.check_message(m)
        assert res.accepted  # the cyclic frames and the final one form one valid E2E sequence
        last = res.values
    listener.shutdown()
    assert last["VC_DriverEnable"] == 0 and last["VC_CurrentSetpoint"] == 0.0
