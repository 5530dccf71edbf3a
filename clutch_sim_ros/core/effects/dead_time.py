"""dead_time — a pure transport delay between the TCU's current command and the valve driver.

Physics: the command reaches the driver late (CAN/bus cycle, driver firmware, PWM period); seed 002
reports a ~30 ms command lag that had to be added to match the measured clutch pressure.
Model: i_valve(t) = i_cmd(t - T_d), T_d in seconds; before the first sample the first value holds. On a
uniform log the whole samples of T_d shift the command exactly and the sub-sample rest is applied to the
simulated pressure (interpolated between samples) instead: the plant is time-invariant (constant supply
set point, at rest at the start), so that is the same delay, but the sampled response becomes a smooth
function of T_d. Delaying the command by a fraction of a sample moves the plant's own sharp edges (fill
end, release) across the sample instants, and the point-sampled cost is a staircase in T_d whose valley
is ~0.1 ms wide near the optimum, narrower than a finite-difference step (seed 22 case_024 stalled at
0.68 % NRMSE there). On a non-uniform log the whole delay interpolates the command.
Off value: T_d = 0 (identity).
How it shows in a log: every command edge answers late by the same time — the fill start, the step
release and the shift ramp are all shifted right by T_d with unchanged shape; the residual is a pair of
opposite-sign spikes at every edge (derivative-shaped), zero in steady holds.
"""

from __future__ import annotations

import math
from typing import Any, ClassVar, Mapping

import numpy as np

from ._discrete import DelayStream, Stream, delay
from .base import Effect, EffectParam

#: why a delay of the command and a delay of the pressure reading are one answer on these logs
SAME_DELAY = (
    "the plant is time-invariant and the logs hold only the commanded current and the pressure, so a delayed "
    "command and a delayed pressure reading leave the same logs (a log of the driven valve current would tell "
    "them apart)"
)


class DeadTime(Effect):
    id = "dead_time"
    title = "command dead time"
    seed = "seed 002 (30 ms command lag)"
    params = (EffectParam("delay_s", 0.0, 0.0, 0.05, "s", "transport delay command -> driver"),)
    typical: ClassVar[dict[str, float]] = {"delay_s": 0.008}
    input_unit: ClassVar[str | None] = "*"
    output_unit: ClassVar[str | None] = "*"

    def transform_input(self, values: Mapping[str, float], t: np.ndarray, current: np.ndarray) -> np.ndarray:
        whole, _ = _split(t, float(values["delay_s"]))
        return delay(t, current, whole)

    def transform_output(self, values: Mapping[str, float], t: np.ndarray, pressure: np.ndarray) -> np.ndarray:
        _, rest = _split(t, float(values["delay_s"]))
        return delay(t, pressure, rest)

    def look_alikes(
        self, values: Mapping[str, float], uncertainty: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, tuple[dict[str, float], str]]:
        return {"sensor_lag": ({"latency_sensor_s": float(values["delay_s"]), "lag_share": 0.0}, SAME_DELAY)}

    # streams: the node steps on a uniform grid, so the split is the offline one at the step size
    def input_stream(self, values: Mapping[str, float]) -> Stream:
        return _SplitDelay(float(values["delay_s"]), whole=True)

    def output_stream(self, values: Mapping[str, float]) -> Stream:
        return _SplitDelay(float(values["delay_s"]), whole=False)


class _SplitDelay(Stream):
    """The whole-sample (input) or sub-sample (output) part of the delay, split at the first step's dt."""

    def __init__(self, d: float, whole: bool):
        self.d, self.whole = d, whole
        self.inner: DelayStream | None = None
        self.x0 = 0.0

    def reset(self, x0: float) -> float:
        self.x0, self.inner = x0, None
        return x0

    def step(self, x: float, dt: float) -> float:
        if self.inner is None:
            n = math.floor(self.d / dt + 1e-9) if dt > 0.0 else 0
            part = n * dt if self.whole else self.d - n * dt
            self.inner = DelayStream(part)
            self.inner.reset(self.x0)
        return self.inner.step(x, dt)


def _split(t: np.ndarray, d: float) -> tuple[float, float]:
    """(whole samples of d, sub-sample rest) on a uniform grid; (d, 0) otherwise."""
    if d <= 0.0 or t.size < 3:
        return max(d, 0.0), 0.0
    h = (t[-1] - t[0]) / (t.size - 1)
    if h <= 0.0 or np.max(np.abs(np.diff(t) - h)) > 1e-6 * h:
        return d, 0.0
    n = math.floor(d / h + 1e-9)
    return n * h, d - n * h
