"""Clutch phases from the plant's own simulated stage, so residuals can be said to show "in the fill" etc.

The stage follows the simulated clutch pressure against the stage thresholds of plant reference N12
(p_pre = F_r0/A_p where the piston starts to stroke, p_con = (F_r0 + k_r x_c)/A_p where the plates touch)
together with the direction of the last command change and the pressure rate:

    fill        p < p_pre, command on and last raised       (stage 1: filling the dead volume)
    stroke      p_pre <= p < p_con, not being released      (stage 3: piston travels)
    engagement  p >= p_con and the pressure still moving    (stage 4: plates compress, pressure builds)
    hold        p >= p_con and settled (|dp/dt| small)
    release     pressure falling after the command was lowered
    rest        p < p_pre with the command off
"""

from __future__ import annotations

from typing import Mapping

import numpy as np

__all__ = ["prestress_pressure", "contact_pressure", "PHASES", "label_phases", "command_direction", "phase_names"]

PHASES = ("rest", "fill", "stroke", "engagement", "hold", "release")
REST, FILL, STROKE, ENGAGEMENT, HOLD, RELEASE = range(len(PHASES))
RATE_HOLD = 3.0e5  # Pa/s below which the pressure counts as settled (3 bar/s)
CURRENT_OFF = 0.05  # A: command at or below this counts as "off"


def prestress_pressure(params: Mapping[str, float]) -> float:
    """p_pre = F_r0 / A_p (N12): the piston starts to stroke."""
    return float(params["F_r0"]) / float(params["A_p"])


def contact_pressure(params: Mapping[str, float]) -> float:
    """p_con = (F_r0 + k_r x_c) / A_p (N12): the plates touch."""
    return (float(params["F_r0"]) + float(params["k_r"]) * float(params["x_c"])) / float(params["A_p"])


def command_direction(current: np.ndarray) -> np.ndarray:
    """Direction of the most recent command change per sample: +1 raised, -1 lowered, 0 never changed."""
    cur = np.asarray(current, dtype=np.float64)
    dcur = np.diff(cur, prepend=cur[0])
    direction = np.zeros(cur.size)
    last = 0.0
    for k in range(cur.size):
        if dcur[k] > 1e-6:
            last = 1.0
        elif dcur[k] < -1e-6:
            last = -1.0
        direction[k] = last
    return direction


def _smooth(y: np.ndarray, n: int) -> np.ndarray:
    if n <= 1 or y.size < n:
        return y
    k = np.ones(n) / n
    pad = np.pad(y, (n // 2, n - 1 - n // 2), mode="edge")
    return np.convolve(pad, k, mode="valid")


def label_phases(t: np.ndarray, current: np.ndarray, p_sim: np.ndarray, params: Mapping[str, float]) -> np.ndarray:
    """Phase index (into PHASES) per sample from the simulated pressure and the command."""
    t = np.asarray(t, dtype=np.float64)
    dt = float(np.median(np.diff(t))) if t.size > 1 else 1e-3
    p = np.asarray(p_sim, dtype=np.float64)  # the stage from the pressure itself, the rate smoothed over 5 ms
    dp = np.gradient(_smooth(p, max(1, int(round(0.005 / dt)))), t)
    cur = np.asarray(current, dtype=np.float64)
    direction = command_direction(cur)
    margin = 2.0 * float(params["w_s"])
    p_pre, p_con = prestress_pressure(params), contact_pressure(params)
    lab = np.full(t.size, HOLD, dtype=np.int64)
    on = cur > CURRENT_OFF
    low = p < p_pre - margin
    mid = (~low) & (p < p_con - margin)
    high = ~(low | mid)
    falling = dp < -RATE_HOLD
    moving = np.abs(dp) >= RATE_HOLD
    lab[low & on] = FILL
    lab[low & ~on] = REST
    lab[low & on & (direction < 0) & ~moving] = HOLD  # a low hold step on the way down of a staircase
    lab[mid] = STROKE
    lab[high & moving] = ENGAGEMENT
    lab[high & ~moving] = HOLD
    lab[(mid | high) & (direction < 0) & (dp < 0) & (~on | falling)] = RELEASE
    lab[falling & (direction < 0)] = RELEASE  # a fall after a raise is the overshoot settling, not a release
    return lab


def phase_names(labels: np.ndarray) -> list[str]:
    return [PHASES[k] for k in labels]
