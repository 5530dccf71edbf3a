"""The wet clutch's built-in input profiles (the plant reference's standard test programme, §6), at 1 kHz.

Each returns (t [s], current [A]) with the current quantised to 1 mA like a bench log; `INPUT_PROFILES` gives
them in the plant-protocol form (t, {input signal: values}) that `clutch-sim simulate --profile` uses.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

__all__ = ["PROFILES", "INPUT_PROFILES", "make_profile", "step_profile", "staircase_profile", "shift_profile"]


def _grid(duration: float, rate: float) -> np.ndarray:
    n = int(round(duration * rate)) + 1
    return np.arange(n) / rate


def step_profile(
    duration: float = 2.0, rate: float = 1000.0, level: float = 0.63, t_on: float = 0.1, t_off: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """630 mA step at t_on, release to 0 at t_off."""
    t = _grid(duration, rate)
    i = np.where((t >= t_on - 1e-9) & (t < t_off - 1e-9), level, 0.0)
    return t, np.round(i, 3)


def staircase_profile(
    duration: float = 3.0,
    rate: float = 1000.0,
    levels: tuple[float, ...] = (0.3, 0.4, 0.5, 0.6, 0.7, 0.8),
    t0: float = 0.1,
) -> tuple[np.ndarray, np.ndarray]:
    """Current staircase up then down, equal dwell per level."""
    seq = list(levels) + list(levels[-2::-1]) + [0.0]
    t = _grid(duration, rate)
    dwell = (duration - t0) / len(seq)
    i = np.zeros_like(t)
    for k, lev in enumerate(seq):
        i[(t >= t0 + k * dwell - 1e-9)] = lev
    return t, np.round(i, 3)


def shift_profile(
    duration: float = 2.0,
    rate: float = 1000.0,
    t0: float = 0.1,
    fill_current: float = 0.9,
    fill_time: float = 0.04,
    hold_current: float = 0.42,
    hold_time: float = 0.08,
    ramp_to: float = 0.70,
    ramp_time: float = 0.30,
    high_hold: float = 0.6,
) -> tuple[np.ndarray, np.ndarray]:
    """TCU-like shift: fast-fill pulse, fill hold, torque-phase ramp, hold, release."""
    t = _grid(duration, rate)
    i = np.zeros_like(t)
    a = t0
    b = a + fill_time
    c = b + hold_time
    d = c + ramp_time
    e = d + high_hold
    i[(t >= a) & (t < b)] = fill_current
    i[(t >= b) & (t < c)] = hold_current
    m = (t >= c) & (t < d)
    i[m] = hold_current + (ramp_to - hold_current) * (t[m] - c) / ramp_time
    i[(t >= d) & (t < e)] = ramp_to
    return t, np.round(i, 3)


PROFILES: dict[str, Callable[..., tuple[np.ndarray, np.ndarray]]] = {
    "step": step_profile,
    "staircase": staircase_profile,
    "shift": shift_profile,
}


def make_profile(name: str, duration: float | None = None, rate: float = 1000.0) -> tuple[np.ndarray, np.ndarray]:
    if name not in PROFILES:
        raise ValueError(f"unknown profile {name!r} (choose from {', '.join(PROFILES)})")
    kw = {"rate": rate}
    if duration is not None:
        kw["duration"] = duration
    return PROFILES[name](**kw)


def _as_inputs(fn):
    def profile(duration: float | None = None, rate: float = 1000.0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        kw = {"rate": rate} if duration is None else {"rate": rate, "duration": duration}
        t, i = fn(**kw)
        return t, {"current_cmd": i}

    profile.__doc__ = fn.__doc__
    return profile


INPUT_PROFILES = {name: _as_inputs(fn) for name, fn in PROFILES.items()}
