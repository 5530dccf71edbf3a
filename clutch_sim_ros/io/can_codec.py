"""TCU bus codec: the DBC (`config/can/tcu_bus.dbc`) via cantools, SI at the edge, AUTOSAR E2E profile 2.

Why a separate, ROS-free module: the bridge node, the virtual TCU transport, the tests and the benchmark all
need exactly the same frame layout and the same receive checks, and the checks must be testable as plain
functions.

E2E: AUTOSAR E2E **profile 2** (E2E_P02), as implemented by `cantools.autosar.end_to_end`:
byte 0 = CRC-8 (AUTOSAR polynomial 0x2F, init 0xFF, xor-out 0xFF) over bytes 1..DLC-1 followed by
DataIDList[counter]; byte 1 low nibble = 4-bit sequence (alive) counter 0..15. The 16-entry DataIDList of each
message is the DBC message attribute `E2EDataIDList`. cantools computes/verifies the CRC (`apply_profile2_crc`,
`check_profile2_crc`); the counter bookkeeping (E2E_P02Check) is done here:
delta = (counter - last) mod 16: 0 -> `counter_repeat`, 1..MaxDeltaCounter -> accepted, larger -> `counter_jump`
(dropped; the receiver re-synchronises on it, so the next in-sequence frame is accepted again).

Receive-check order (first failure wins, each counted under its reason): error/remote frame, unknown ID (not in
the DBC, or an extended ID), not for this receiver, wrong DLC, CRC mismatch, counter repeat/jump, signal out of
the DBC range (or an undefined enum value). Only `RxResult.accepted` frames carry values.
"""

from __future__ import annotations

import math
import os
import sys
from collections import Counter
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Iterable, Mapping, cast

import cantools
import cantools.autosar
from cantools.database.can.formats.arxml.end_to_end_properties import AutosarEnd2EndProperties
from cantools.database.can.formats.arxml.message_specifics import AutosarMessageSpecifics

from ..errors import CodecError, ConfigError

__all__ = [
    "MSG_CMD",
    "MSG_PRESSURE",
    "MSG_STATUS",
    "MSG_DRIVER",
    "DriverMode",
    "DriverState",
    "Qualifier",
    "SpoolStatus",
    "PistonStatus",
    "RX_REASONS",
    "RxResult",
    "E2EConfig",
    "TcuBus",
    "E2ESender",
    "E2EReceiver",
    "check_frame",
    "counter_delta",
    "default_dbc_path",
    "classify_error_frame",
    "UNIT_TO_SI",
]

MSG_CMD = "TCU_ValveCmd"
MSG_PRESSURE = "VLV_Pressure"
MSG_STATUS = "VLV_Status"
MSG_DRIVER = "VLV_DriverStatus"

# DBC unit -> factor to SI (the DBC speaks rig units, the code SI).
UNIT_TO_SI: dict[str, float] = {"": 1.0, "bar": 1e5, "mbar": 1e2, "mm": 1e-3, "A": 1.0, "mA": 1e-3, "s": 1.0}

RX_REASONS = (
    "error_frame",
    "remote_frame",
    "unknown_id",
    "not_rx",
    "wrong_dlc",
    "crc",
    "counter_repeat",
    "counter_jump",
    "out_of_range",
)


class DriverMode(IntEnum):
    OFF = 0
    CURRENT_CONTROL = 1
    DIAGNOSTIC = 2


class DriverState(IntEnum):
    OFF = 0
    ACTIVE = 1
    SAFE_STATE = 2
    FAULT = 3


class Qualifier(IntEnum):
    VALID = 0
    INIT = 1
    STALE = 2


class SpoolStatus(IntEnum):
    TANK_OPEN = 0
    SUPPLY_OPEN = 1
    AT_STOP = 2


class PistonStatus(IntEnum):
    RETRACTED = 0
    STROKING = 1
    CONTACT = 2


def default_dbc_path() -> str:
    """The bundled DBC: source checkout first, then the ament share directory of an installed package."""
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    candidates = [
        os.path.join(here, "config", "can", "tcu_bus.dbc"),
        os.path.join(sys.prefix, "share", "clutch_sim_ros", "config", "can", "tcu_bus.dbc"),
    ]
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if prefix:
            candidates.append(os.path.join(prefix, "share", "clutch_sim_ros", "config", "can", "tcu_bus.dbc"))
    for c in candidates:
        if os.path.isfile(c):
            return c
    raise ConfigError(f"tcu_bus.dbc not found (looked in {', '.join(candidates)})")


@dataclass(frozen=True)
class E2EConfig:
    """Profile-2 settings of one message, read from the DBC attributes."""

    data_ids: tuple[int, ...]
    max_delta_counter: int
    timeout_cycles: int
    crc_signal: str
    counter_signal: str


@dataclass(frozen=True)
class RxResult:
    """Outcome of the receive checks for one frame; `values` (SI) only when accepted."""

    accepted: bool
    reason: str  # "ok" or one of RX_REASONS
    name: str | None = None
    values: Mapping[str, float] | None = None
    counter: int | None = None
    lost: int = 0  # frames skipped by an accepted counter delta > 1


def counter_delta(received: int, last: int) -> int:
    """E2E_P02 DeltaCounter: (received - last) mod 16."""
    return (received - last) & 0xF


def _decode_numbers(msg: cantools.database.can.Message, data: bytes) -> Mapping[str, float]:
    """msg.decode without choices: every value a number (cantools types it as any decode result)."""
    return cast(Mapping[str, float], msg.decode(bytes(data), decode_choices=False, scaling=True))


class TcuBus:
    """The TCU bus database: cantools messages + E2E config; encode/decode in SI units."""

    def __init__(self, dbc_path: str | None = None):
        self.path = dbc_path or default_dbc_path()
        try:
            # (a "dbc" file loads as a CAN database, never the diagnostics one of load_file's union)
            self.db = cast(
                cantools.database.can.Database,
                cantools.database.load_file(self.path, database_format="dbc", strict=True),
            )
        except FileNotFoundError:
            raise ConfigError(f"{self.path}: DBC file not found") from None
        except Exception as exc:  # cantools raises parser-specific errors; give one clear line
            raise ConfigError(f"{self.path}: cannot load DBC: {exc}") from None
        self.by_id = {m.frame_id: m for m in self.db.messages if not m.is_extended_frame}
        self.by_name = {m.name: m for m in self.db.messages}
        self.e2e: dict[str, E2EConfig] = {}
        for m in self.db.messages:
            self.e2e[m.name] = self._e2e_config(m)
        for needed in (MSG_CMD, MSG_PRESSURE, MSG_STATUS, MSG_DRIVER):
            if needed not in self.by_name:
                raise ConfigError(f"{self.path}: message {needed} missing")

    # ---- DBC attributes ---------------------------------------------------------------------
    def _attr(self, msg, name: str):
        attrs = msg.dbc.attributes if msg.dbc is not None else {}
        if name in attrs:
            return attrs[name].value
        definition = self.db.dbc.attribute_definitions.get(name) if self.db.dbc is not None else None
        return None if definition is None else definition.default_value

    def _e2e_config(self, msg) -> E2EConfig:
        where = f"{self.path}: message {msg.name}"
        profile = self._attr(msg, "E2EProfile")
        if profile != "P02":
            raise ConfigError(f"{where}: attribute E2EProfile = {profile!r}, only 'P02' is supported")
        raw = str(self._attr(msg, "E2EDataIDList") or "")
        try:
            ids = tuple(int(x, 0) for x in raw.split(",") if x.strip())
        except ValueError:
            raise ConfigError(f"{where}: attribute E2EDataIDList = {raw!r} is not a list of integers") from None
        if len(ids) != 16 or not all(0 <= i <= 255 for i in ids):
            raise ConfigError(f"{where}: attribute E2EDataIDList needs 16 values 0..255, got {len(ids)}")
        sig = {s.name: s for s in msg.signals}
        crc = [s for s in sig.values() if s.name.endswith("_CRC")]
        ctr = [s for s in sig.values() if s.name.endswith("_AliveCounter")]
        if len(crc) != 1 or crc[0].start != 0 or crc[0].length != 8 or crc[0].byte_order != "little_endian":
            raise ConfigError(f"{where}: profile 2 needs one *_CRC signal at 0|8@1+")
        if len(ctr) != 1 or ctr[0].start != 8 or ctr[0].length != 4 or ctr[0].byte_order != "little_endian":
            raise ConfigError(f"{where}: profile 2 needs one *_AliveCounter signal at 8|4@1+")
        if msg.length < 2:
            raise ConfigError(f"{where}: DLC {msg.length} too short for profile 2")
        # hand the data IDs to cantools' own E2E helpers (they read msg.autosar.e2e)
        props = AutosarEnd2EndProperties()
        props.category = "PROFILE_02"
        props.data_ids = list(ids)
        props.payload_length = msg.length
        spec = AutosarMessageSpecifics()
        spec.e2e = props
        msg.autosar = spec
        return E2EConfig(
            data_ids=ids,
            max_delta_counter=int(self._attr(msg, "E2EMaxDeltaCounter") or 1),
            timeout_cycles=int(self._attr(msg, "E2ETimeoutCycles") or 3),
            crc_signal=crc[0].name,
            counter_signal=ctr[0].name,
        )

    def cycle_s(self, name: str) -> float:
        """GenMsgCycleTime of a message in seconds."""
        ms = self.by_name[name].cycle_time
        if not ms:
            raise ConfigError(f"{self.path}: message {name} has no GenMsgCycleTime")
        return ms * 1e-3

    def frame_id(self, name: str) -> int:
        return self.by_name[name].frame_id

    # ---- encode / decode -------------------------------------------------------------------
    def encode(self, name: str, values_si: Mapping[str, float], counter: int, *, saturate: bool = False) -> bytes:
        """Encode one E2E-protected frame. Missing signals are 0; `saturate` clips to the DBC range
        (a sensor saturates) instead of raising CodecError."""
        msg = self.by_name[name]
        e2e = self.e2e[name]
        phys: dict[str, float] = {}
        for s in msg.signals:
            if s.name == e2e.crc_signal:
                phys[s.name] = 0
                continue
            if s.name == e2e.counter_signal:
                phys[s.name] = int(counter) & 0xF
                continue
            v = float(values_si.get(s.name, 0.0))
            if not math.isfinite(v):
                raise CodecError(f"{name}.{s.name}: value {v} is not finite")
            v /= UNIT_TO_SI.get(s.unit or "", 1.0)
            lo = s.minimum if s.minimum is not None else -math.inf
            hi = s.maximum if s.maximum is not None else math.inf
            if saturate:
                v = min(max(v, lo), hi)
            elif not lo - 1e-9 <= v <= hi + 1e-9:
                raise CodecError(f"{name}.{s.name}: {v:g} {s.unit or ''} outside the DBC range [{lo:g}, {hi:g}]")
            phys[s.name] = v
        try:
            data = msg.encode(phys, scaling=True, strict=True)
        except Exception as exc:
            raise CodecError(f"{name}: cannot encode: {exc}") from None
        out = cantools.autosar.apply_profile2_crc(data, msg)
        assert out is not None  # _e2e_config guarantees profile-2 protection
        return bytes(out)

    def decode(self, name: str, data: bytes) -> dict[str, float]:
        """Decode to SI (enums as their integer value). No E2E checks: use `check_frame` for received data."""
        msg = self.by_name[name]
        try:
            raw = _decode_numbers(msg, data)
        except Exception as exc:
            raise CodecError(f"{name}: cannot decode {bytes(data).hex()}: {exc}") from None
        return {s.name: float(raw[s.name]) * UNIT_TO_SI.get(s.unit or "", 1.0) for s in msg.signals}

    def in_range(self, name: str, data: bytes) -> bool:
        """All signals inside their DBC [min, max] and enum signals on a defined value."""
        msg = self.by_name[name]
        return self._raw_in_range(msg, _decode_numbers(msg, data))

    @staticmethod
    def _raw_in_range(msg, raw: Mapping[str, float]) -> bool:
        for s in msg.signals:
            v = float(raw[s.name])
            if s.choices and int(v) not in s.choices:
                return False
            half_lsb = 0.5 * abs(s.scale)
            if s.minimum is not None and v < s.minimum - half_lsb:
                return False
            if s.maximum is not None and v > s.maximum + half_lsb:
                return False
        return True

    def decode_checked(self, name: str, data: bytes) -> dict[str, float] | None:
        """Decode once; SI values if every signal is inside its DBC range, else None."""
        msg = self.by_name[name]
        raw = _decode_numbers(msg, data)
        if not self._raw_in_range(msg, raw):
            return None
        return {s.name: float(raw[s.name]) * UNIT_TO_SI.get(s.unit or "", 1.0) for s in msg.signals}

    def crc_ok(self, name: str, data: bytes) -> bool:
        return bool(cantools.autosar.check_profile2_crc(bytes(data), self.by_name[name]))


def check_frame(
    bus: TcuBus,
    frame_id: int,
    data: bytes,
    last_counter: int | None,
    *,
    accept: Iterable[str],
    is_extended_id: bool = False,
    is_remote_frame: bool = False,
    is_error_frame: bool = False,
    max_delta_counter: int | None = None,
) -> tuple[RxResult, int | None]:
    """Pure receive check of one frame. Returns (result, new last counter of that message).

    `accept`: message names this receiver consumes; other DBC messages are `not_rx`.
    """
    if is_error_frame:
        return RxResult(False, "error_frame"), last_counter
    if is_remote_frame:
        return RxResult(False, "remote_frame"), last_counter
    msg = None if is_extended_id else bus.by_id.get(frame_id)
    if msg is None:
        return RxResult(False, "unknown_id"), last_counter
    name = msg.name
    if name not in accept:
        return RxResult(False, "not_rx", name), last_counter
    data = bytes(data)
    if len(data) != msg.length:
        return RxResult(False, "wrong_dlc", name), last_counter
    if not bus.crc_ok(name, data):
        return RxResult(False, "crc", name), last_counter
    e2e = bus.e2e[name]
    counter = data[1] & 0xF
    lost = 0
    if last_counter is not None:
        delta = counter_delta(counter, last_counter)
        limit = e2e.max_delta_counter if max_delta_counter is None else max_delta_counter
        if delta == 0:
            return RxResult(False, "counter_repeat", name, counter=counter), last_counter
        if delta > limit:
            return RxResult(False, "counter_jump", name, counter=counter), counter  # re-synchronise
        lost = delta - 1
    values = bus.decode_checked(name, data)
    if values is None:
        return RxResult(False, "out_of_range", name, counter=counter), counter
    return RxResult(True, "ok", name, values, counter, lost), counter


class E2EReceiver:
    """Stateful wrapper over `check_frame`: last counter per message and drop counters per reason."""

    def __init__(self, bus: TcuBus, accept: Iterable[str], max_delta_counter: int | None = None):
        self.bus = bus
        self.accept = frozenset(accept)
        self.max_delta_counter = max_delta_counter
        self.last_counter: dict[str, int | None] = {n: None for n in self.accept}
        self.dropped: Counter[str] = Counter({r: 0 for r in RX_REASONS})
        self.accepted = 0
        self.lost = 0

    def check(
        self,
        frame_id: int,
        data: bytes,
        *,
        is_extended_id: bool = False,
        is_remote_frame: bool = False,
        is_error_frame: bool = False,
    ) -> RxResult:
        msg = None if is_extended_id else self.bus.by_id.get(frame_id)
        key = msg.name if msg is not None else None
        res, new_last = check_frame(
            self.bus,
            frame_id,
            data,
            self.last_counter.get(key) if key is not None else None,
            accept=self.accept,
            is_extended_id=is_extended_id,
            is_remote_frame=is_remote_frame,
            is_error_frame=is_error_frame,
            max_delta_counter=self.max_delta_counter,
        )
        if key in self.last_counter:
            self.last_counter[key] = new_last
        if res.accepted:
            self.accepted += 1
            self.lost += res.lost
        else:
            self.dropped[res.reason] += 1
        return res

    def check_message(self, msg) -> RxResult:
        """Check a python-can Message."""
        return self.check(
            msg.arbitration_id,
            msg.data,
            is_extended_id=msg.is_extended_id,
            is_remote_frame=msg.is_remote_frame,
            is_error_frame=msg.is_error_frame,
        )

    def reset(self) -> None:
        """Forget the counters' history (e.g. after a reconnect): the next frame is accepted as the first."""
        for k in self.last_counter:
            self.last_counter[k] = None

    @property
    def dropped_total(self) -> int:
        return sum(self.dropped.values())


@dataclass
class E2ESender:
    """Alive counter per message; `frame()` gives the next protected payload."""

    bus: TcuBus
    name: str
    counter: int = field(default=15)  # first frame carries counter 0

    def frame(self, values_si: Mapping[str, float], *, saturate: bool = False) -> bytes:
        self.counter = (self.counter + 1) & 0xF
        return self.bus.encode(self.name, values_si, self.counter, saturate=saturate)


# ---- SocketCAN error frames (linux/can/error.h) -------------------------------------------------
_CAN_ERR_TX_TIMEOUT = 0x001
_CAN_ERR_LOSTARB = 0x002
_CAN_ERR_CRTL = 0x004
_CAN_ERR_PROT = 0x008
_CAN_ERR_TRX = 0x010
_CAN_ERR_ACK = 0x020
_CAN_ERR_BUSOFF = 0x040
_CAN_ERR_BUSERROR = 0x080
_CAN_ERR_RESTARTED = 0x100
_CRTL_RX_WARNING, _CRTL_TX_WARNING, _CRTL_RX_PASSIVE, _CRTL_TX_PASSIVE, _CRTL_ACTIVE = 0x04, 0x08, 0x10, 0x20, 0x40


def classify_error_frame(arbitration_id: int, data: bytes | bytearray) -> set[str]:
    """Names of the conditions a SocketCAN error frame reports: bus_off, error_passive, error_warning,
    bus_error, restarted, error_active (why: the bridge counts them and reconnects on bus-off)."""
    data = bytes(data) + bytes(8)
    out: set[str] = set()
    if arbitration_id & _CAN_ERR_BUSOFF:
        out.add("bus_off")
    if arbitration_id & (
        _CAN_ERR_BUSERROR | _CAN_ERR_PROT | _CAN_ERR_TRX | _CAN_ERR_ACK | _CAN_ERR_TX_TIMEOUT | _CAN_ERR_LOSTARB
    ):
        out.add("bus_error")
    if arbitration_id & _CAN_ERR_RESTARTED:
        out.add("restarted")
    if arbitration_id & _CAN_ERR_CRTL:
        ctrl = data[1]
        if ctrl & (_CRTL_RX_PASSIVE | _CRTL_TX_PASSIVE):
            out.add("error_passive")
        if ctrl & (_CRTL_RX_WARNING | _CRTL_TX_WARNING):
            out.add("error_warning")
        if ctrl & _CRTL_ACTIVE:
            out.add("error_active")
    return out or {"bus_error"}
