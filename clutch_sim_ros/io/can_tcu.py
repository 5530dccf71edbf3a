"""TCU side of the TCU bus: what the virtual TCU (`tcu_controller`, parameter `transport: can`) talks through.

    tcu = CanTcuTransport("socketcan", "vcan0", 500000, False, cycle_s=0.01)
    tcu.send_current(0.63)          # latest set-point; sent every cycle_s with E2E counter + CRC
    fb = tcu.poll()                 # {'p_clutch_Pa', 'p_reduced_Pa', 'p_supply_Pa'} or None
    tcu.close()

Why a cyclic sender: a real TCU fast task transmits its set-point every cycle whether or not it changed; the
valve driver treats a missing cycle as a fault. The cycle runs in python-can's `ThreadBasedCyclicSendTask` with a
`modifier_callback` that stamps counter + CRC into every frame. `periodic=False` instead sends one frame per
`send_current` call (the caller's loop is the cycle — used for lock-step sim-time tests).
"""

from __future__ import annotations

import math
import threading
import time
from typing import Iterable, cast

import can
from can.broadcastmanager import ThreadBasedCyclicSendTask

from ..errors import CodecError, ConfigError
from .can_codec import (
    MSG_CMD,
    MSG_DRIVER,
    MSG_PRESSURE,
    MSG_STATUS,
    DriverMode,
    E2EReceiver,
    E2ESender,
    Qualifier,
    TcuBus,
)
from .can_transport import BusFactory, CanTransport

__all__ = ["CanTcuTransport"]

CURRENT_MAX_A = 2.5  # DBC range of VC_CurrentSetpoint


class _SendProxy:
    """What the cyclic task sends through: the transport (which survives reconnects) instead of one bus."""

    def __init__(self, transport: CanTransport):
        self.transport = transport

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self.transport.maintain()
        self.transport.send(msg)


class CanTcuTransport:
    """Virtual TCU over CAN: cyclic E2E-protected current set-point out, validated plant feedback in."""

    def __init__(
        self,
        interface: str = "socketcan",
        channel: str = "vcan0",
        bitrate: int = 500000,
        fd: bool = False,
        cycle_s: float = 0.01,
        dbc_path: str | None = None,
        *,
        periodic: bool = True,
        bus_factory: BusFactory | None = None,
        log_paths: Iterable[str] = (),
        max_delta_counter: int | None = None,
    ):
        if not (math.isfinite(cycle_s) and 1e-4 <= cycle_s <= 1.0):
            raise ConfigError(f"cycle_s = {cycle_s}: must be within [0.0001, 1] s")
        self.cycle_s = float(cycle_s)
        self.bus = TcuBus(dbc_path)
        self.periodic = periodic
        self.transport = CanTransport(
            interface, channel, bitrate, fd, use_notifier=False, log_paths=log_paths, bus_factory=bus_factory
        )
        self.receiver = E2EReceiver(self.bus, (MSG_PRESSURE, MSG_STATUS, MSG_DRIVER), max_delta_counter)
        self._sender = E2ESender(self.bus, MSG_CMD)
        self._frame_id = self.bus.frame_id(MSG_CMD)
        self._setpoint_lock = threading.Lock()
        self._setpoint: dict[str, float] = {
            "VC_CurrentSetpoint": 0.0,
            "VC_DriverEnable": 0.0,
            "VC_DriverMode": float(DriverMode.OFF),
        }
        self._task: ThreadBasedCyclicSendTask | None = None
        self._feedback: dict[str, float] | None = None
        self._feedback_time: float | None = None
        self._status: dict[str, float] | None = None
        self._driver: dict[str, float] | None = None
        self.frames_sent = 0
        self.clipped = 0

    # ---- TCU -> valve -------------------------------------------------------------------------
    def _values(self, current_A: float, enable: bool) -> dict[str, float]:
        if not math.isfinite(current_A):
            raise CodecError(f"{MSG_CMD}.VC_CurrentSetpoint: current {current_A} A is not finite")
        clipped = min(max(float(current_A), 0.0), CURRENT_MAX_A)
        if clipped != current_A:
            self.clipped += 1
        return {
            "VC_CurrentSetpoint": clipped if enable else 0.0,
            "VC_DriverEnable": 1.0 if enable else 0.0,
            "VC_DriverMode": float(DriverMode.CURRENT_CONTROL if enable else DriverMode.OFF),
        }

    def _stamp(self, msg: can.Message) -> None:
        """modifier_callback of the cyclic task: latest set-point, next counter, CRC."""
        with self._setpoint_lock:
            values = dict(self._setpoint)
        msg.data[:] = self._sender.frame(values)
        self.frames_sent += 1

    def send_current(self, current_A: float, enable: bool = True) -> None:
        """Set the solenoid current [A] (clipped to the DBC range 0..2.5 A); enable=False = driver off (0 A)."""
        values = self._values(current_A, enable)
        with self._setpoint_lock:
            self._setpoint = values
        if not self.periodic:
            self.transport.maintain()
            msg = can.Message(arbitration_id=self._frame_id, is_extended_id=False, data=self._sender.frame(values))
            self.transport.send(msg)
            self.frames_sent += 1
            return
        if self._task is None:
            msg = can.Message(arbitration_id=self._frame_id, is_extended_id=False, data=bytearray(8))
            # (the task only calls bus.send: the proxy stands in for a BusABC)
            self._task = ThreadBasedCyclicSendTask(
                cast(can.BusABC, _SendProxy(self.transport)),
                threading.Lock(),
                msg,
                self.cycle_s,
                on_error=lambda exc: True,
                modifier_callback=self._stamp,
            )

    # ---- valve -> TCU -------------------------------------------------------------------------
    def poll(self) -> dict[str, float] | None:
        """Process received frames; latest validated feedback in Pa (None until the first valid one)."""
        self.transport.maintain()
        for msg in self.transport.receive_pending():
            res = self.receiver.check_message(msg)
            if not res.accepted or res.values is None:  # (accepted frames always carry values)
                continue
            v = res.values
            if res.name == MSG_PRESSURE:
                if int(v["PR_Qualifier"]) != Qualifier.VALID:
                    continue
                self._feedback = {
                    "p_clutch_Pa": v["PR_ClutchPressure"],
                    "p_reduced_Pa": v["PR_ReducedPressure"],
                    "p_supply_Pa": v["PR_SupplyPressure"],
                }
                self._feedback_time = time.monotonic()
            elif res.name == MSG_STATUS:
                self._status = dict(v)
            else:
                self._driver = dict(v)
        return None if self._feedback is None else dict(self._feedback)

    def status(self) -> dict[str, float] | None:
        """Latest validated VLV_Status (SI: spool/piston position in m, coil current in A, status enums)."""
        return None if self._status is None else dict(self._status)

    def driver_status(self) -> dict[str, float] | None:
        """Latest validated VLV_DriverStatus (driver state, fault bits, the bridge's drop counters)."""
        return None if self._driver is None else dict(self._driver)

    def feedback_age_s(self) -> float | None:
        """Wall-clock age of the latest valid pressure frame (None before the first)."""
        return None if self._feedback_time is None else time.monotonic() - self._feedback_time

    @property
    def connected(self) -> bool:
        return self.transport.connected

    def close(self) -> None:
        """Stop the cycle; the latest set-point (e.g. a final `send_current(0.0, False)`) goes out once more."""
        if self._task is not None:
            self._task.stop()
            if self._task.thread is not None:
                self._task.thread.join(timeout=1.0)
            self._task = None
            with self._setpoint_lock:
                values = dict(self._setpoint)
            self.transport.send(
                can.Message(arbitration_id=self._frame_id, is_extended_id=False, data=self._sender.frame(values))
            )
        self.transport.close()

    def __enter__(self) -> "CanTcuTransport":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
