"""current_deadband — the driver ignores the first milliamps of the command, with hysteresis.

Physics: a current driver with a deadband (PWM minimum duty, current-sense offset) and hysteresis (the
magnetic hysteresis of the coil/armature and the driver's switching hysteresis) delivers

    z = play_r(i_cmd),    i = sign(z) max(|z| - i_db, 0)

where play_r is the play (backlash) operator of half-width r: z follows i_cmd only once it is more than r
away, so a rising command switches on at i_db + r and a falling one off at i_db - r. r is capped at i_db,
because the driver switches off at zero command (with r > i_db the play would hold a residual current
at zero command); the play starts centred on the first sample (the log starts in steady state). seed 004's
current-to-pressure law has a threshold current i0, and the driver's part of it shifts the whole static
curve. Off value: i_db = 0 (identity whatever r, as r <= i_db); r = 0 is the plain deadband.
How it shows in a log: a constant pressure offset below the nominal static curve in every hold (about
slope * i_db, slope ~19 bar/A -> 0.02 A ~ 0.4 bar), a later fill start on small commands; on a staircase
the holds reached going up lie about 2 r * slope below those reached going down at the same command
(0.005 A ~ 0.2 bar), and after each reversal the pressure waits for the command to cross the play. The
calibrated F_0 / k_a run to their bounds trying to absorb the offset, and cannot absorb the up/down gap.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

import numpy as np
from numba import njit

from ._discrete import Stream
from .base import Effect, EffectParam


@njit(cache=True)
def _play_deadband_kernel(u, r, db, y):
    z = u[0]  # centred in the play: the log starts in steady state
    for k in range(u.shape[0]):
        if u[k] > z + r:
            z = u[k] - r
        elif u[k] < z - r:
            z = u[k] + r
        if z > db:
            y[k] = z - db
        elif z < -db:
            y[k] = z + db
        else:
            y[k] = 0.0


def play_deadband(current: np.ndarray, deadband: float, half_play: float) -> np.ndarray:
    """Deadband of half-width `deadband` after a play of half-width `half_play` (capped at `deadband`).

    Exact at the samples for a command piecewise linear between them (the play is rate independent).
    """
    if deadband <= 0.0:
        return current
    u = np.ascontiguousarray(current, dtype=np.float64)
    y = np.empty_like(u)
    _play_deadband_kernel(u, min(max(half_play, 0.0), deadband), deadband, y)
    return y


class CurrentDeadband(Effect):
    id = "current_deadband"
    title = "driver current deadband with hysteresis"
    seed = "seed 004 (threshold current i0 of the current-to-pressure law)"
    params = (
        EffectParam("deadband_A", 0.0, 0.0, 0.15, "A", "command current lost in the driver deadband"),
        EffectParam(
            "hysteresis_half_A",
            0.0,
            0.0,
            0.03,
            "A",
            "half-width of the driver/magnetic play: switch-on at deadband + h, switch-off at deadband - h "
            "(capped at deadband_A)",
        ),
    )
    typical: ClassVar[dict[str, float]] = {"deadband_A": 0.035, "hysteresis_half_A": 0.006}
    input_unit: ClassVar[str | None] = "A"

    def transform_input(self, values: Mapping[str, float], t: np.ndarray, current: np.ndarray) -> np.ndarray:
        return play_deadband(current, float(values["deadband_A"]), float(values["hysteresis_half_A"]))

    def input_stream(self, values: Mapping[str, float]) -> Stream:
        return PlayDeadbandStream(float(values["deadband_A"]), float(values["hysteresis_half_A"]))


class PlayDeadbandStream(Stream):
    """`play_deadband` one sample at a time (the same play and deadband)."""

    def __init__(self, deadband: float, half_play: float):
        self.db = deadband
        self.r = min(max(half_play, 0.0), deadband)
        self.z = 0.0

    def reset(self, x0: float) -> float:
        self.z = x0
        return self.step(x0, 0.0)

    def step(self, x: float, dt: float) -> float:
        if self.db <= 0.0:
            return x
        if x > self.z + self.r:
            self.z = x - self.r
        elif x < self.z - self.r:
            self.z = x + self.r
        if self.z > self.db:
            return self.z - self.db
        if self.z < -self.db:
            return self.z + self.db
        return 0.0
