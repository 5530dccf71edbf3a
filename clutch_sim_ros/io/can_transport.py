"""python-can bus lifetime for the bridge and the virtual TCU: open from parameters, survive bus faults, log.

Why one class: both ends need the same behaviour on a real rig — a bus that can go bus-off or vanish
(`ip link set can0 down`) must not kill the process; it is reported, closed and reopened with exponential
back-off. Received frames reach the owner either through a `can.Notifier` thread (queue + `wake()` callback,
so the owner processes them in its own thread, e.g. an rclpy guard condition) or by polling in the owner's
thread (`use_notifier=False`, deterministic lock-step tests). Every frame in both directions can be written
with python-can's writers (`can.Logger`: `.log` = candump, `.asc` = Vector ASC, `.blf`, `.csv` ...), so a
session can be replayed with `python -m can.player` or read back with `can.LogReader`.
"""

from __future__ import annotations

import collections
import threading
import time
from typing import Any, Callable, Iterable

import can

from ..errors import ConfigError
from .can_codec import classify_error_frame

__all__ = ["CanTransport", "BusFactory", "open_bus"]

BusFactory = Callable[..., can.BusABC]


def open_bus(interface: str, channel: str, bitrate: int, fd: bool, **extra: Any) -> can.BusABC:
    """`can.Bus` from the node parameters (the virtual interface takes the FD flag as its protocol)."""
    kwargs: dict[str, Any] = dict(extra)
    if interface == "virtual":
        if fd:
            kwargs["protocol"] = can.CanProtocol.CAN_FD
    else:
        kwargs["bitrate"] = int(bitrate)
        if fd:
            kwargs["fd"] = True
    return can.Bus(interface=interface, channel=channel, **kwargs)


class _RxListener(can.Listener):
    """Notifier-thread side: queue the frame, wake the owner; on a recv error flag the bus as failed."""

    def __init__(self, transport: "CanTransport"):
        self.transport = transport

    def on_message_received(self, msg: can.Message) -> None:
        self.transport._enqueue(msg)

    def on_error(self, exc: Exception) -> None:
        self.transport._fail(f"recv: {exc}", from_rx_thread=True)


class CanTransport:
    """One CAN bus with reconnect/back-off, optional Notifier, counters and traffic logging."""

    def __init__(
        self,
        interface: str = "socketcan",
        channel: str = "vcan0",
        bitrate: int = 500000,
        fd: bool = False,
        *,
        use_notifier: bool = True,
        wake: Callable[[], None] | None = None,
        log_paths: Iterable[str] = (),
        backoff_initial_s: float = 0.05,
        backoff_max_s: float = 2.0,
        bus_factory: BusFactory | None = None,
        rx_queue_max: int = 100000,
        clock: Callable[[], float] = time.monotonic,
    ):
        if bus_factory is None and interface not in can.VALID_INTERFACES:
            raise ConfigError(
                f"CAN interface {interface!r} unknown to python-can (valid: {', '.join(sorted(can.VALID_INTERFACES))})"
            )
        if backoff_initial_s <= 0 or backoff_max_s < backoff_initial_s:
            raise ConfigError(f"reconnect back-off: need 0 < initial ({backoff_initial_s}) <= max ({backoff_max_s})")
        self.interface, self.channel, self.bitrate, self.fd = interface, str(channel), int(bitrate), bool(fd)
        self.use_notifier = use_notifier
        self.wake = wake
        self.backoff_initial_s, self.backoff_max_s = float(backoff_initial_s), float(backoff_max_s)
        self._factory = bus_factory or open_bus
        self._clock = clock
        self._lock = threading.RLock()
        self._log_lock = threading.Lock()
        self._queue: collections.deque[can.Message] = collections.deque()
        self._rx_queue_max = int(rx_queue_max)
        self.bus: can.BusABC | None = None
        self.notifier: can.Notifier | None = None
        self.connected = False
        self.last_error = ""
        self._failures = 0
        self._next_attempt = 0.0
        self._closed = False
        self.stats: collections.Counter[str] = collections.Counter(
            {
                k: 0
                for k in (
                    "tx_frames",
                    "rx_frames",
                    "tx_errors",
                    "rx_errors",
                    "tx_dropped_disconnected",
                    "error_frames",
                    "bus_off",
                    "error_passive",
                    "error_warning",
                    "bus_error",
                    "restarted",
                    "reconnects",
                    "connect_failures",
                    "rx_overflow",
                )
            }
        )
        self.writers: list[can.Listener] = []
        for path in log_paths:
            if path:
                try:
                    self.writers.append(can.Logger(path))
                except ValueError as exc:  # unknown suffix
                    raise ConfigError(f"CAN log {path}: {exc}") from None
        self._connect()

    # ---- lifetime ----------------------------------------------------------------------------
    def _connect(self) -> bool:
        with self._lock:
            if self._closed:
                return False
            try:
                self.bus = self._factory(self.interface, self.channel, self.bitrate, self.fd)
            except Exception as exc:  # python-can raises CanInterfaceNotImplementedError, OSError, ...
                self.stats["connect_failures"] += 1
                self.last_error = f"open {self.interface}/{self.channel}: {exc}"
                self._schedule_retry()
                return False
            if self.use_notifier:
                self.notifier = can.Notifier(self.bus, [_RxListener(self)], timeout=0.05)
            self.connected = True
            if self._failures:
                self.stats["reconnects"] += 1
            self._failures = 0
            return True

    def _schedule_retry(self) -> None:
        delay = min(self.backoff_initial_s * (2**self._failures), self.backoff_max_s)
        self._failures += 1
        self._next_attempt = self._clock() + delay

    def _teardown(self) -> None:
        notifier, bus = self.notifier, self.bus
        self.notifier, self.bus = None, None
        if notifier is not None:
            try:
                notifier.stop(timeout=0.2)
            except RuntimeError:  # called from the notifier's own thread
                notifier._stopped = True  # noqa: SLF001 - let that thread end by itself
        if bus is not None:
            try:
                bus.shutdown()
            except Exception:  # a broken bus may fail to close; it is gone either way
                pass

    def _fail(self, why: str, *, from_rx_thread: bool = False) -> None:
        """Mark the bus failed; the owner's next `maintain()` tears it down and reconnects with back-off."""
        with self._lock:
            self.stats["rx_errors" if why.startswith("recv") else "tx_errors"] += 1
            self.last_error = why
            if self.connected:
                self.connected = False
                self._schedule_retry()
        if self.wake is not None:
            self.wake()
        if from_rx_thread:
            time.sleep(min(self.backoff_initial_s, 0.05))  # no busy loop on a bus whose recv keeps raising

    def maintain(self) -> bool:
        """Reconnect when failed and the back-off has elapsed. Returns True if the bus is up."""
        with self._lock:
            if self.connected or self._closed:
                return self.connected
            if self.bus is not None or self.notifier is not None:
                self._teardown()
            if self._clock() < self._next_attempt:
                return False
            return self._connect()

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self.connected = False
            self._teardown()
        with self._log_lock:
            for w in self.writers:
                try:
                    w.stop()
                except Exception:
                    pass
            self.writers = []

    # ---- traffic -----------------------------------------------------------------------------
    def _log(self, msg: can.Message) -> None:
        if self.writers:
            with self._log_lock:
                for w in self.writers:
                    w.on_message_received(msg)

    def _account_rx(self, msg: can.Message) -> None:
        self.stats["rx_frames"] += 1
        if msg.is_error_frame:
            self.stats["error_frames"] += 1
            kinds = classify_error_frame(msg.arbitration_id, msg.data)
            for k in kinds:
                if k in self.stats:
                    self.stats[k] += 1
            if "bus_off" in kinds:
                self._fail("bus-off reported by the controller")

    def _enqueue(self, msg: can.Message) -> None:
        self._log(msg)
        self._account_rx(msg)
        if len(self._queue) >= self._rx_queue_max:
            self._queue.popleft()
            self.stats["rx_overflow"] += 1
        self._queue.append(msg)
        if self.wake is not None:
            self.wake()

    def receive_pending(self, max_frames: int = 10000) -> list[can.Message]:
        """Frames received since the last call (notifier queue, or polled from the bus in this thread)."""
        out: list[can.Message] = []
        if self.use_notifier:
            q = self._queue
            while q and len(out) < max_frames:
                out.append(q.popleft())
            return out
        while len(out) < max_frames:
            bus = self.bus
            if bus is None or not self.connected:
                break
            try:
                msg = bus.recv(timeout=0.0)
            except Exception as exc:  # CanOperationError and friends: the bus is broken
                self._fail(f"recv: {exc}")
                break
            if msg is None:
                break
            self._log(msg)
            self._account_rx(msg)
            out.append(msg)
        return out

    def send(self, msg: can.Message) -> bool:
        """Send one frame; never raises on bus trouble (counted, bus flagged for reconnect)."""
        with self._lock:
            bus = self.bus if self.connected else None
        if bus is None:
            self.stats["tx_dropped_disconnected"] += 1
            return False
        if self.fd and not msg.is_fd:
            msg.is_fd = True
        try:
            bus.send(msg)
        except can.CanError as exc:  # CanOperationError (bus-off, ENOBUFS, ...), timeouts
            self._fail(f"send: {exc}")
            return False
        except OSError as exc:
            self._fail(f"send: {exc}")
            return False
        self.stats["tx_frames"] += 1
        if self.writers:
            logged = can.Message(
                timestamp=time.time(),
                arbitration_id=msg.arbitration_id,
                is_extended_id=msg.is_extended_id,
                data=bytes(msg.data),
                is_fd=msg.is_fd,
                is_rx=False,
                channel=self.channel,
            )
            self._log(logged)
        return True

    @property
    def state_text(self) -> str:
        return "connected" if self.connected else f"disconnected ({self.last_error})"

    @property
    def next_attempt_in_s(self) -> float:
        return max(0.0, self._next_attempt - self._clock()) if not self.connected else 0.0
