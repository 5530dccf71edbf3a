"""sensor_lag — the clutch-pressure sensor (and its anti-alias filter) is not instantaneous.

Physics: a pressure transducer with its signal conditioning reports a low-passed pressure,
tau_s dp_meas/dt = p_clutch - p_meas, applied to the simulated pressure after the plant (output side,
first-order hold exact discretisation); seed 003's measurements go through such a chain. Off value:
tau_s = 0 (identity).
How it shows in a log: every fast pressure edge is rounded and late (fill jump, step rise, release),
with no change of the static levels and — unlike dead_time/coil_dynamics — the lag also rounds the
plant's own fast features (the stroke knee, the overshoot peak is lower).
"""
from __future__ import annotations

from typing import ClassVar, Mapping

import numpy as np

from ._discrete import first_order_lag
from .base import Effect, EffectParam


class SensorLag(Effect):
    id = "sensor_lag"
    title = "pressure-sensor lag"
    seed = "seed 003 (measurement chain)"
    params = (EffectParam("tau_sensor_s", 0.0, 0.0, 0.05, "s", "sensor first-order time constant"),)
    typical: ClassVar[dict[str, float]] = {"tau_sensor_s": 0.005}

    def transform_output(self, values: Mapping[str, float], t: np.ndarray, pressure: np.ndarray) -> np.ndarray:
        return first_order_lag(t, pressure, float(values["tau_sensor_s"]))
