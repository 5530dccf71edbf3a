"""Built-in input profiles of the AMT clutch actuator (1 kHz, current quantised to 1 mA like a bench log).

engage  ~2 s: rest, a step to the fill current (the piston crosses the free travel and touches the disk
        spring), a ramp through the disk spring's peak to the end stop (the clutch opens), hold, a ramp
        down and the release to 0 A (the disk spring pushes the piston home: the clutch closes again)
ramp    a slow triangle 0.5 A -> 1.6 A -> 0.5 A (the static law's hysteresis; 8 s by default)
"""

from __future__ import annotations

import numpy as np

__all__ = ["engage_profile", "ramp_profile", "PROFILES"]


def _grid(duration: float, rate: float) -> np.ndarray:
    return np.arange(int(round(duration * rate)) + 1) / rate


def engage_profile(duration: float | None = None, rate: float = 1000.0) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Clutch actuation: 0.1 s rest, 0.80 A fill step, ramp to 1.45 A over 0.4 s, hold, ramp down, release."""
    t = _grid(2.0 if duration is None else duration, rate)
    knots_t = np.array([0.0, 0.1, 0.1, 0.25, 0.65, 1.2, 1.5, 1.5, 1e9])
    knots_i = np.array([0.0, 0.0, 0.80, 0.80, 1.45, 1.45, 0.80, 0.0, 0.0])
    return t, {"current_cmd": np.round(_piecewise(t, knots_t, knots_i), 3)}


def ramp_profile(
    duration: float | None = None, rate: float = 1000.0, lo: float = 0.5, hi: float = 1.6
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Slow triangle lo -> hi -> lo (A) after 0.2 s at lo, then 0.2 s at lo; 8 s by default."""
    T = 8.0 if duration is None else duration
    t = _grid(T, rate)
    half = 0.5 * (T - 0.4)
    knots_t = np.array([0.0, 0.2, 0.2 + half, 0.2 + 2 * half, 1e9])
    knots_i = np.array([lo, lo, hi, lo, lo])
    return t, {"current_cmd": np.round(_piecewise(t, knots_t, knots_i), 3)}


def _piecewise(t: np.ndarray, knots_t: np.ndarray, knots_i: np.ndarray) -> np.ndarray:
    """Piecewise-linear through the knots; a repeated knot time is a step (the later value from that time on)."""
    out = np.empty_like(t)
    for k, tk in enumerate(t):
        j = int(np.searchsorted(knots_t, tk, side="right")) - 1
        j = min(max(j, 0), knots_t.size - 2)
        t0, t1 = knots_t[j], knots_t[j + 1]
        out[k] = knots_i[j] if t1 <= t0 else knots_i[j] + (knots_i[j + 1] - knots_i[j]) * (tk - t0) / (t1 - t0)
    return out


PROFILES = {"engage": engage_profile, "ramp": ramp_profile}
