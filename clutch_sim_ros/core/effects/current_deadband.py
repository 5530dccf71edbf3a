"""current_deadband — the driver ignores the first milliamps of the command.

Physics: a current driver with an offset/deadband (PWM minimum duty, current-sense offset) delivers
i = sign(i_cmd) max(|i_cmd| - i_db, 0); seed 004's current-to-pressure law has a threshold current i0,
and the driver's part of it shifts the whole static curve. Off value: i_db = 0 (identity).
How it shows in a log: a constant pressure offset below the nominal static curve in every hold
(about slope * i_db, slope ~19 bar/A -> 0.02 A ~ 0.4 bar), a later fill start on small commands; the
calibrated F_0 / k_a run to their bounds trying to absorb it.
"""
from __future__ import annotations

from typing import ClassVar, Mapping

import numpy as np

from .base import Effect, EffectParam


class CurrentDeadband(Effect):
    id = "current_deadband"
    title = "driver current deadband"
    seed = "seed 004 (threshold current i0 of the current-to-pressure law)"
    params = (EffectParam("deadband_A", 0.0, 0.0, 0.15, "A", "command current lost in the driver deadband"),)
    typical: ClassVar[dict[str, float]] = {"deadband_A": 0.035}

    def transform_input(self, values: Mapping[str, float], t: np.ndarray, current: np.ndarray) -> np.ndarray:
        db = float(values["deadband_A"])
        if db <= 0.0:
            return current
        return np.sign(current) * np.maximum(np.abs(current) - db, 0.0)
