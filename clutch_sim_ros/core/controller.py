"""Virtual TCU: the clutch fill strategy of a production transmission controller, in plain Python (no rclpy).

A shift request (target clutch pressure) runs through four phases, as real TCUs do:

1. FAST_FILL  - a high current pulse for `fast_fill_time_s` so the valve opens fully and the clutch chamber
                fills quickly (stage 1 of the plant, plant reference §5 c: ≈ 50 ms at 630 mA otherwise);
2. FILL_HOLD  - the current that holds the kiss-point pressure `fill_hold_pressure_Pa` (open loop, from the
                feed-forward map) while the piston strokes against the return spring;
3. RAMP       - the set point ramps from the hold pressure to the target in `ramp_time_s`, closed loop;
4. CONTROL    - closed-loop pressure control at the target.

A target ≤ 0 releases the clutch (current to `min_current_A`, phase IDLE).

Closed loop = PI on the pressure error plus a feed-forward from the static current→pressure map of
seed 004 eq. 5, ``P0 = m (i - i0) + n`` for ``i ≥ i0`` (0 below), inverted for the current. Defaults are the
nominal plant's static curve (plant reference §5 e: threshold 0.36 A, slope 19.3 bar/A). Anti-windup by
conditional integration (the integrator freezes while the output is saturated in the error's direction),
so a long fill pulse does not leave a charged integrator behind. Output is limited to
[`min_current_A`, `max_current_A`].

Time comes from the caller (`update(t, p)`): the ROS node passes the pressure message's stamp, so a
sim-time closed loop is deterministic.
"""

from __future__ import annotations

import dataclasses
import enum
import math
from dataclasses import dataclass, field
from typing import Any

from ..errors import ConfigError

__all__ = [
    "Phase",
    "FeedForwardMap",
    "FillProfile",
    "PIGains",
    "ControllerSettings",
    "ShiftController",
    "settings_problem",
]


class Phase(enum.IntEnum):
    """Controller phase; the integer is published in diagnostics."""

    IDLE = 0
    FAST_FILL = 1
    FILL_HOLD = 2
    RAMP = 3
    CONTROL = 4


@dataclass(frozen=True)
class FeedForwardMap:
    """Static valve characteristic ``p = slope (i - threshold) + offset`` for ``i ≥ threshold`` (seed 004 eq. 5)."""

    threshold_A: float = 0.36
    slope_Pa_per_A: float = 19.3e5
    offset_Pa: float = 0.0

    def pressure_for(self, current_A: float) -> float:
        if current_A < self.threshold_A:
            return 0.0
        return self.slope_Pa_per_A * (current_A - self.threshold_A) + self.offset_Pa

    def current_for(self, pressure_Pa: float) -> float:
        """Inverse map; a non-positive set point needs no current above the threshold."""
        if pressure_Pa <= 0.0:
            return 0.0
        return self.threshold_A + max(pressure_Pa - self.offset_Pa, 0.0) / self.slope_Pa_per_A


@dataclass(frozen=True)
class FillProfile:
    """Timings and levels of the fill strategy (SI)."""

    fast_fill_current_A: float = 0.95
    fast_fill_time_s: float = 0.025
    fill_hold_pressure_Pa: float = 1.8e5
    fill_hold_time_s: float = 0.08
    ramp_time_s: float = 0.10


@dataclass(frozen=True)
class PIGains:
    """PI gains on the pressure error [Pa] giving a current correction [A]."""

    kp_A_per_Pa: float = 1.0e-7
    ki_A_per_Pa_s: float = 1.0e-5


@dataclass(frozen=True)
class ControllerSettings:
    """Everything that parameterises the TCU; `settings_problem()` checks it."""

    ff: FeedForwardMap = field(default_factory=FeedForwardMap)
    profile: FillProfile = field(default_factory=FillProfile)
    gains: PIGains = field(default_factory=PIGains)
    min_current_A: float = 0.0
    max_current_A: float = 1.0
    max_target_Pa: float = 25.0e5

    def replace(self, **changes: float) -> "ControllerSettings":
        """A copy with flat field changes routed to the right sub-dataclass (e.g. ``kp_A_per_Pa=1e-7``)."""
        groups: dict[str, Any] = {"ff": self.ff, "profile": self.profile, "gains": self.gains}
        top: dict[str, float] = {}
        per: dict[str, dict[str, float]] = {g: {} for g in groups}
        for name, value in changes.items():
            for gname, obj in groups.items():
                if name in {f.name for f in dataclasses.fields(obj)}:
                    per[gname][name] = value
                    break
            else:
                if name not in {f.name for f in dataclasses.fields(self)} or name in groups:
                    raise ConfigError(f"unknown controller setting {name!r}")
                top[name] = value
        new: dict[str, Any] = {g: dataclasses.replace(obj, **per[g]) for g, obj in groups.items()}
        return dataclasses.replace(self, **new, **top)  # type: ignore[arg-type]

    def flat(self) -> dict[str, float]:
        """All leaf settings by name (the ROS parameter names)."""
        out: dict[str, float] = {}
        for obj in (self.ff, self.profile, self.gains):
            out.update(dataclasses.asdict(obj))
        out.update(min_current_A=self.min_current_A, max_current_A=self.max_current_A, max_target_Pa=self.max_target_Pa)
        return out


def settings_problem(s: ControllerSettings) -> str | None:
    """Why these settings are unusable, or None; used by the node's parameter callback to reject with a reason."""
    for name, value in s.flat().items():
        if not math.isfinite(value):
            return f"{name} must be finite, got {value}"
    positive = ("slope_Pa_per_A", "fast_fill_current_A", "max_current_A", "max_target_Pa")
    for name in positive:
        if s.flat()[name] <= 0.0:
            return f"{name} must be > 0, got {s.flat()[name]}"
    nonneg = (
        "threshold_A",
        "fast_fill_time_s",
        "fill_hold_pressure_Pa",
        "fill_hold_time_s",
        "ramp_time_s",
        "kp_A_per_Pa",
        "ki_A_per_Pa_s",
        "min_current_A",
    )
    for name in nonneg:
        if s.flat()[name] < 0.0:
            return f"{name} must be >= 0, got {s.flat()[name]}"
    if s.min_current_A >= s.max_current_A:
        return f"min_current_A ({s.min_current_A}) must be below max_current_A ({s.max_current_A})"
    if s.max_current_A > 5.0:
        return f"max_current_A {s.max_current_A} A exceeds the 5 A coil rating"
    if s.profile.fast_fill_current_A > s.max_current_A:
        return f"fast_fill_current_A ({s.profile.fast_fill_current_A}) exceeds max_current_A ({s.max_current_A})"
    if s.profile.fill_hold_pressure_Pa > s.max_target_Pa:
        return f"fill_hold_pressure_Pa ({s.profile.fill_hold_pressure_Pa}) exceeds max_target_Pa ({s.max_target_Pa})"
    if s.gains.kp_A_per_Pa > 1e-5 or s.gains.ki_A_per_Pa_s > 1e-3:
        return "PI gains implausibly high (kp <= 1e-5 A/Pa, ki <= 1e-3 A/(Pa s)): the loop would be unstable"
    return None


class ShiftController:
    """Fill strategy + PI pressure control; call `request()` for a shift and `update()` every sample."""

    def __init__(self, settings: ControllerSettings | None = None):
        self.settings = settings or ControllerSettings()
        problem = settings_problem(self.settings)
        if problem:
            raise ConfigError(f"controller settings: {problem}")
        self.phase = Phase.IDLE
        self.target_Pa = 0.0
        self.setpoint_Pa = 0.0
        self.current_A = self.settings.min_current_A
        self.integral_A = 0.0
        self._t_phase = 0.0
        self._pending: tuple[float, float] | None = None  # (target, start time) not yet started
        self._t_last: float | None = None

    def set_settings(self, settings: ControllerSettings) -> None:
        problem = settings_problem(settings)
        if problem:
            raise ConfigError(f"controller settings: {problem}")
        self.settings = settings

    def request(self, target_Pa: float, t_start: float = -math.inf) -> None:
        """Schedule a shift to `target_Pa` (≤ 0 = release) at time `t_start` (default: next update)."""
        if not math.isfinite(target_Pa):
            raise ConfigError(f"shift target must be finite, got {target_Pa}")
        if target_Pa > self.settings.max_target_Pa:
            raise ConfigError(f"shift target {target_Pa:.6g} Pa above max_target_Pa {self.settings.max_target_Pa:.6g}")
        self._pending = (float(target_Pa), float(t_start))

    def _enter(self, phase: Phase, t: float) -> None:
        self.phase = phase
        self._t_phase = t

    def _start(self, target: float, t: float) -> None:
        self.target_Pa = target
        if target <= 0.0:
            self.integral_A = 0.0
            self._enter(Phase.IDLE, t)
        elif self.phase in (Phase.RAMP, Phase.CONTROL):
            # already engaged: ramp from the present set point, keep the integrator
            self._ramp_from = self.setpoint_Pa
            self._enter(Phase.RAMP, t)
        else:
            self.integral_A = 0.0
            self._ramp_from = min(self.settings.profile.fill_hold_pressure_Pa, target)
            self._enter(Phase.FAST_FILL, t)

    def update(self, t: float, p_meas_Pa: float) -> float:
        """One control sample at time t [s] with the measured clutch pressure; returns the current command [A]."""
        s = self.settings
        dt = 0.0 if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        if self._pending is not None and t >= self._pending[1]:
            target, _ = self._pending
            self._pending = None
            self._start(target, t)
        prof = s.profile
        # phase transitions (a zero-length phase is skipped in the same sample)
        if self.phase == Phase.FAST_FILL and t - self._t_phase >= prof.fast_fill_time_s:
            self._enter(Phase.FILL_HOLD, self._t_phase + prof.fast_fill_time_s)
        if self.phase == Phase.FILL_HOLD and t - self._t_phase >= prof.fill_hold_time_s:
            self._enter(Phase.RAMP, self._t_phase + prof.fill_hold_time_s)
        if self.phase == Phase.RAMP and t - self._t_phase >= prof.ramp_time_s:
            self._enter(Phase.CONTROL, self._t_phase + prof.ramp_time_s)

        if self.phase == Phase.IDLE:
            self.setpoint_Pa = 0.0
            u = s.min_current_A
        elif self.phase == Phase.FAST_FILL:
            self.setpoint_Pa = self._ramp_from
            u = prof.fast_fill_current_A
        elif self.phase == Phase.FILL_HOLD:
            self.setpoint_Pa = self._ramp_from
            u = s.ff.current_for(self._ramp_from)
        else:
            if self.phase == Phase.RAMP and prof.ramp_time_s > 0.0:
                frac = min(max((t - self._t_phase) / prof.ramp_time_s, 0.0), 1.0)
                self.setpoint_Pa = self._ramp_from + (self.target_Pa - self._ramp_from) * frac
            else:
                self.setpoint_Pa = self.target_Pa
            u = self._pi(self.setpoint_Pa, p_meas_Pa, dt)
        self.current_A = min(max(u, s.min_current_A), s.max_current_A)
        return self.current_A

    def _pi(self, sp: float, p: float, dt: float) -> float:
        s = self.settings
        err = sp - p
        u_ff = s.ff.current_for(sp)
        u_unsat = u_ff + s.gains.kp_A_per_Pa * err + self.integral_A
        trial = self.integral_A + s.gains.ki_A_per_Pa_s * err * dt
        # conditional integration: do not integrate further into a saturated output
        saturated_high = u_unsat >= s.max_current_A and err > 0.0
        saturated_low = u_unsat <= s.min_current_A and err < 0.0
        if not (saturated_high or saturated_low):
            self.integral_A = trial
        return u_ff + s.gains.kp_A_per_Pa * err + self.integral_A
