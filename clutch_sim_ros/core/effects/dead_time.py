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
from typing import ClassVar, Mapping

import numpy as np

from ._discrete import delay
from .base import Effect, EffectParam


class DeadTime(Effect):
    id = "dead_time"
    title = "command dead time"
    seed = "seed 002 (30 ms command lag)"
    params = (EffectParam("delay_s", 0.0, 0.0, 0.05, "s", "transport delay command -> driver"),)
    typical: ClassVar[dict[str, float]] = {"delay_s": 0.008}

    def transform_input(self, values: Mapping[str, float], t: np.ndarray, current: np.ndarray) -> np.ndarray:
        whole, _ = _split(t, float(values["delay_s"]))
        return delay(t, current, whole)

    def transform_output(self, values: Mapping[str, float], t: np.ndarray, pressure: np.ndarray) -> np.ndarray:
        _, rest = _split(t, float(values["delay_s"]))
        return delay(t, pressure, rest)


def _split(t: np.ndarray, d: float) -> tuple[float, float]:
    """(whole samples of d, sub-sample rest) on a uniform grid; (d, 0) otherwise."""
    if d <= 0.0 or t.size < 3:
        return max(d, 0.0), 0.0
    h = (t[-1] - t[0]) / (t.size - 1)
    if h <= 0.0 or np.max(np.abs(np.diff(t) - h)) > 1e-6 * h:
        return d, 0.0
    n = math.floor(d / h + 1e-9)
    return n * h, d - n * h
