"""E2E fault injector: a third process on the TCU bus that plays a faulty TCU while the real one is stopped.

    python test/can/can_fault_injector.py INTERFACE CHANNEL PHASE_S

It listens until it has seen the TCU's command frames and then the bus has gone quiet (the test has stopped the
TCU process), then plays, each for PHASE_S seconds at the command cycle:

* `crc`: TCU_ValveCmd frames with the next alive counter and a 1.5 A set-point but a corrupted CRC byte;
* `frozen`: the TCU's last frame re-sent unchanged (valid CRC, frozen alive counter);
* `silent`: nothing.

Each phase's start and end (system clock, ns) is printed as `phase NAME START END`, so the test can
check what the bridge and the plant did inside each window.
"""
from __future__ import annotations

import sys
import time

import can

from clutch_sim_ros.io.can_codec import MSG_CMD, DriverMode, TcuBus

INJECTED_SETPOINT_A = 1.5
QUIET_S = 0.05          # no TCU frame for this long: the TCU is stopped
CAPTURE_TIMEOUT_S = 120.0


def capture_last_command(bus: can.BusABC, frame_id: int) -> can.Message:
    """The TCU's last command frame, once the bus has been quiet for QUIET_S after at least one of them."""
    last = None
    t_last = time.monotonic()
    t_end = t_last + CAPTURE_TIMEOUT_S
    announced = False
    while time.monotonic() < t_end:
        msg = bus.recv(timeout=0.01)
        if msg is not None and msg.arbitration_id == frame_id and not msg.is_error_frame:
            last, t_last = msg, time.monotonic()
            if not announced:
                print("captured", flush=True)
                announced = True
        elif last is not None and time.monotonic() - t_last > QUIET_S:
            return last
    raise SystemExit("fault injector: no TCU command frame, or the TCU never went quiet")


def play(bus: can.BusABC, frames, period_s: float, duration_s: float) -> tuple[int, int]:
    t0 = time.time_ns()
    t_next = time.monotonic()
    t_end = t_next + duration_s
    while time.monotonic() < t_end:
        frame = next(frames, None)
        if frame is not None:
            bus.send(frame)
        t_next += period_s
        time.sleep(max(t_next - time.monotonic(), 0.0))
    return t0, time.time_ns()


def main(interface: str, channel: str, phase_s: float) -> int:
    tcu_bus = TcuBus(None)
    frame_id = tcu_bus.frame_id(MSG_CMD)
    period = tcu_bus.cycle_s(MSG_CMD)
    with can.Bus(interface=interface, channel=channel) as bus:
        last = capture_last_command(bus, frame_id)
        counter = last.data[1] & 0xF

        def corrupted():
            c = counter
            while True:
                c = (c + 1) & 0xF
                data = bytearray(tcu_bus.encode(MSG_CMD, {"VC_CurrentSetpoint": INJECTED_SETPOINT_A,
                                                          "VC_DriverEnable": 1.0,
                                                          "VC_DriverMode": float(DriverMode.CURRENT_CONTROL)}, c))
                data[0] ^= 0x5A  # the CRC byte
                yield can.Message(arbitration_id=frame_id, is_extended_id=False, data=bytes(data))

        def frozen():
            while True:
                yield can.Message(arbitration_id=frame_id, is_extended_id=False, data=bytes(last.data))

        for name, frames in (("crc", corrupted()), ("frozen", frozen()), ("silent", iter(()))):
            start, end = play(bus, frames, period, phase_s)
            print(f"phase {name} {start} {end}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2], float(sys.argv[3])))
