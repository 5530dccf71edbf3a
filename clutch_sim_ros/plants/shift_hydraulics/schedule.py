"""Seed 002's application chart (Table 1) as data and a TCU shift scheduler: the duty-cycle programmes of
clutch-to-clutch shifts (fill, hold, ramp; the on-coming clutch fills before the off-going one releases).

The solenoids are normally open: duty 0 = full command pressure (clutch engaged at line pressure), duty 1 =
exhaust (released). Profiles return (t [s], {input: array}) for `Plant.simulate` / `clutch-sim simulate`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ...errors import ConfigError

__all__ = [
    "CLUTCHES",
    "APPLICATION",
    "ShiftTiming",
    "gear_duties",
    "shift_programme",
    "upshift_123",
    "manoeuvre_43234",
    "PROFILES",
]

CLUTCHES = ("LR", "2ND", "UD", "OD")
#: seed 002 Table 1 (forward gears; the REV clutch is not modelled): the clutches applied in each gear
APPLICATION: dict[int, frozenset[str]] = {
    1: frozenset({"UD", "LR"}),
    2: frozenset({"UD", "2ND"}),
    3: frozenset({"UD", "OD"}),
    4: frozenset({"OD", "2ND"}),
}
ENGAGED, RELEASED = 0.0, 1.0


@dataclass(frozen=True)
class ShiftTiming:
    """One clutch-to-clutch shift's duty programme (times from the shift command)."""

    fill_time: float = 0.12  # on-coming: duty 0 (full command pressure) to stroke the piston
    on_hold: float = 0.55  # on-coming: duty after the fill (low pressure, piston at contact)
    on_hold_time: float = 0.10  # on-coming: hold before the ramp
    on_ramp: float = 0.45  # on-coming: ramp from on_hold to 0
    off_step: float = 0.45  # off-going: duty it steps to when the on-coming fill ends (torque holding)
    off_ramp: float = 0.30  # off-going: ramp from off_step to 1 (released)

    def __post_init__(self) -> None:
        for name in ("fill_time", "on_hold_time", "on_ramp", "off_ramp"):
            if getattr(self, name) <= 0.0:
                raise ConfigError(f"shift timing: {name} must be > 0, got {getattr(self, name)}")
        for name in ("on_hold", "off_step"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ConfigError(f"shift timing: {name} must be in [0, 1], got {getattr(self, name)}")


def gear_duties(gear: int) -> dict[str, float]:
    """Steady duty of each solenoid in a gear (Table 1)."""
    if gear not in APPLICATION:
        raise ConfigError(f"gear {gear}: the application chart knows gears {sorted(APPLICATION)}")
    return {c: ENGAGED if c in APPLICATION[gear] else RELEASED for c in CLUTCHES}


def _ramp(t: np.ndarray, t0: float, t1: float, d0: float, d1: float) -> np.ndarray:
    return d0 + (d1 - d0) * np.clip((t - t0) / (t1 - t0), 0.0, 1.0)


def shift_programme(
    t: np.ndarray, start_gear: int, shifts: Sequence[tuple[float, int]], timing: ShiftTiming = ShiftTiming()
) -> dict[str, np.ndarray]:
    """Duty traces for a sequence of shifts [(time of the shift command, target gear), ...] from start_gear.

    Each shift has exactly one off-going and one on-coming clutch (clutch to clutch). The on-coming clutch
    fills (duty 0) and holds; only when its fill ends does the off-going clutch step down and ramp out, while
    the on-coming one ramps in (the overlap)."""
    t = np.asarray(t, dtype=np.float64)
    duty = {c: np.full(t.shape, v) for c, v in gear_duties(start_gear).items()}
    gear = start_gear
    last = -np.inf
    for ts, target in sorted(shifts):
        if ts < last:
            raise ConfigError(f"shift at t = {ts} s: shifts overlap")
        off = APPLICATION[gear] - APPLICATION.get(target, frozenset())
        on = APPLICATION.get(target, frozenset()) - APPLICATION[gear]
        if target not in APPLICATION or len(off) != 1 or len(on) != 1:
            raise ConfigError(f"shift {gear}->{target} at t = {ts} s is not a clutch-to-clutch shift")
        (c_off,), (c_on,) = off, on
        tf = ts + timing.fill_time
        th = tf + timing.on_hold_time
        m = t >= ts
        on_d = np.where(
            t < tf,
            ENGAGED,
            np.where(t < th, timing.on_hold, _ramp(t, th, th + timing.on_ramp, timing.on_hold, ENGAGED)),
        )
        off_d = np.where(t < tf, ENGAGED, _ramp(t, tf, tf + timing.off_ramp, timing.off_step, RELEASED))
        duty[c_on][m] = on_d[m]
        duty[c_off][m] = off_d[m]
        gear = target
        last = th + timing.on_ramp
    return {f"duty_{c}": np.round(v, 3) for c, v in duty.items()}


def _grid(duration: float, rate: float) -> np.ndarray:
    if duration <= 0.0 or rate <= 0.0:
        raise ConfigError(f"profile: duration and rate must be > 0, got {duration}, {rate}")
    return np.arange(int(round(duration * rate)) + 1) / rate


def upshift_123(duration: float | None = None, rate: float = 1000.0):
    """1-2 upshift at 2.5 s, 2-3 at 6 s (seed 002 Figures 15-17)."""
    t = _grid(10.0 if duration is None else duration, rate)
    return t, shift_programme(t, 1, [(2.5, 2), (6.0, 3)])


def manoeuvre_43234(duration: float | None = None, rate: float = 1000.0):
    """4-3-2-3-4 at 1.5, 4, 6.5 and 9 s (seed 002 Figures 18-19)."""
    t = _grid(12.0 if duration is None else duration, rate)
    return t, shift_programme(t, 4, [(1.5, 3), (4.0, 2), (6.5, 3), (9.0, 4)])


PROFILES = {"upshift_123": upshift_123, "manoeuvre_43234": manoeuvre_43234}
