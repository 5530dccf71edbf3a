"""dead_time — a pure transport delay between the TCU's current command and the valve driver.

Physics: the command reaches the driver late (CAN/bus cycle, driver firmware, PWM period); seed 002
reports a ~30 ms command lag that had to be added to match the measured clutch pressure.
Model: i_valve(t) = i_cmd(t - T_d), T_d in seconds, sub-sample delays by linear interpolation of the
piecewise-linear command (exact at the sample instants); before the first sample the first value holds.
Off value: T_d = 0 (identity).
How it shows in a log: every command edge answers late by the same time — the fill start, the step
release and the shift ramp are all shifted right by T_d with unchanged shape; the residual is a pair of
opposite-sign spikes at every edge (derivative-shaped), zero in steady holds.
"""
from __future__ import annotations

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
        return delay(t, current, float(values["delay_s"]))
