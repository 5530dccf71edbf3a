"""Shared helpers of the CAN tests: in-process rclpy context, spinning until a condition, failing buses."""
from __future__ import annotations

import itertools
import os
import time
from typing import Callable

import can
import rclpy
from rclpy.parameter import Parameter

_channel = itertools.count()


def unique_channel(tag: str) -> str:
    """A virtual-bus channel name no other test (or xdist worker) shares."""
    return f"{tag}-{os.getpid()}-{next(_channel)}"


def params(**kw) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in kw.items()]


def spin_until(executor, cond: Callable[[], bool], limit_s: float = 10.0, step_s: float = 0.01) -> None:
    """Spin until cond() holds; a generous wall-clock limit only guards against a hang (not a timing assertion)."""
    end = time.monotonic() + limit_s
    while not cond():
        if time.monotonic() > end:
            raise AssertionError(f"condition not met within {limit_s} s")
        executor.spin_once(timeout_sec=step_s)


def spin_for(executor, seconds: float, step_s: float = 0.005) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=step_s)


class FailingBus(can.BusABC):
    """A real python-can Bus whose send/recv raise CanOperationError while `broken` is set (bus-off, unplugged)."""

    state_flags = {"broken": False, "opens": 0, "open_fails": 0, "refuse_open": False}

    def __init__(self, channel: str = "failing", **kwargs):
        if FailingBus.state_flags["refuse_open"]:
            FailingBus.state_flags["open_fails"] += 1
            raise can.CanOperationError("interface down (ENODEV)")
        FailingBus.state_flags["opens"] += 1
        self._inner = can.interface.Bus(interface="virtual", channel=channel)
        self.channel_info = f"failing over virtual {channel}"
        super().__init__(channel=channel, **kwargs)

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        if FailingBus.state_flags["broken"]:
            raise can.CanOperationError("Transmit buffer full / bus-off")
        self._inner.send(msg, timeout)

    def _recv_internal(self, timeout: float | None):
        if FailingBus.state_flags["broken"]:
            time.sleep(min(timeout or 0.0, 0.01))
            raise can.CanOperationError("Bus-off: controller stopped")
        return self._inner._recv_internal(timeout)

    def shutdown(self) -> None:
        self._inner.shutdown()
        super().shutdown()


def failing_factory(interface: str, channel: str, bitrate: int, fd: bool) -> can.BusABC:
    return FailingBus(channel=channel)


class RosContext:
    """rclpy init/shutdown around a test, with a SingleThreadedExecutor for the nodes under test."""

    def __init__(self):
        rclpy.init()
        from rclpy.executors import SingleThreadedExecutor

        self.executor = SingleThreadedExecutor()
        self.nodes = []

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def close(self):
        for n in self.nodes:
            try:
                n.destroy_node()
            except Exception:
                pass
        self.executor.shutdown()
        rclpy.shutdown()
