"""coil_dynamics — the coil current lags the command (inductance + driver current loop).

Physics: the solenoid is an inductor, L di/dt + R i = u (seed 001 coil equation), driven by a PWM
current controller; the closed current loop behaves like a first-order lag whose time constant is
roughly L / (R + K_p). The nominal plant keeps only the 3 ms force filter (seed 003); seed 002's lesson
is that leaving the solenoid dynamics out forces unphysical Cd values. Model: a first-order lag
tau_coil di/dt = i_cmd - i in front of the nominal 3 ms filter, discretised exactly (first-order
hold) for piecewise-linear commands. Off value: tau_coil = 0 (identity).
How it shows in a log: slower, rounded pressure edges — a longer fill, the rise to the step level
late by ~tau_coil, a slower release; static levels (staircase holds) are unchanged.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

import numpy as np

from ._discrete import LagStream, Stream, first_order_lag
from .base import Effect, EffectParam


class CoilDynamics(Effect):
    id = "coil_dynamics"
    title = "coil / driver current dynamics"
    seed = "seeds 001 (L di/dt + R i = u), 002 (PWM solenoid), 003 (current filter)"
    params = (EffectParam("tau_coil_s", 0.0, 0.0, 0.05, "s", "coil current time constant beyond the 3 ms filter"),)
    typical: ClassVar[dict[str, float]] = {"tau_coil_s": 0.008}
    input_unit: ClassVar[str | None] = "A"

    def transform_input(self, values: Mapping[str, float], t: np.ndarray, current: np.ndarray) -> np.ndarray:
        return first_order_lag(t, current, float(values["tau_coil_s"]))

    def input_stream(self, values: Mapping[str, float]) -> Stream:
        return LagStream(float(values["tau_coil_s"]))
