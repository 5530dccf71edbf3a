"""Generic missing-physics effects for any single-input/single-output base model, and their registry.

Each effect is a signal transform applied in series with the user's model — on the input it drives
(`where="input"`) or on the output its sensor reports (`where="output"`) — with 1-3 physical parameters
with bounds. Bounds that depend on the data (time base, input range) come from a `SignalScale`, so the
same catalogue fits a 1 kHz clutch log and a 50 Hz bench staircase. An effect with every parameter at
its "off" value (zero delay, zero width, very fast lag/line) leaves the model unchanged.

Catalogue (ids):
  dead_time               pure input transport delay (valve electronics, CAN/bus latency, pipe transport)
  sensor_lag              first-order lag of the output sensor / its filter
  input_deadband          dead zone of the input (valve overlap, pre-load of a spring, current threshold)
  input_deadband_backlash dead zone followed by a play operator (overlap + spool/vane friction)
  backlash                friction / hysteresis as a play (backlash) operator on the input
  asymmetric_gain         direction-dependent gain (differential cylinder area ratio, asymmetric valve lands)
  output_saturation       non-proportional gain: soft saturation of the output (pump/relief flow limit)
  line_dynamics           compliance-inertance resonance in series with the output (2nd order, wn, zeta)
  input_line_dynamics     the same resonant element in series with the input (valve/line before the plant)

Rig-specific candidates: build an `Effect(...)` and `register_effect(effect)` (or pass it in
`extra_effects=` to `diagnose`); see docs/byom.md.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping, Sequence

import numpy as np
from scipy.signal import lfilter, lfilter_zi

from ..core.effects.base import SignalEffect
from ..errors import ConfigError
from .model import Param

__all__ = ["SignalScale", "Effect", "register_effect", "registered_ids", "catalogue", "get_effect",
           "play_operator", "deadzone"]

ApplyFn = Callable[[np.ndarray, np.ndarray, Mapping[str, float]], np.ndarray]
ParamsFn = Callable[["SignalScale"], Sequence[Param]]


@dataclass(frozen=True)
class SignalScale:
    """What data-dependent bounds need: sample period, duration, input range and the time unit's name."""

    dt: float
    duration: float
    u_min: float
    u_max: float
    time_unit: str = "s"
    y_abs_max: float = 1.0

    @property
    def u_span(self) -> float:
        return max(self.u_max - self.u_min, 1e-12)

    @property
    def u_zero(self) -> float:
        """The input's natural zero: 0 when the input range contains it, else its lower end."""
        return 0.0 if self.u_min <= 0.0 <= self.u_max else self.u_min

    @classmethod
    def from_signals(cls, t: np.ndarray, u: np.ndarray, time_unit: str = "s",
                     y: np.ndarray | None = None) -> "SignalScale":
        t = np.asarray(t, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        y_abs = float(np.max(np.abs(y))) if y is not None and np.size(y) else 1.0
        return cls(dt=float(np.median(np.diff(t))), duration=float(t[-1] - t[0]), u_min=float(np.min(u)),
                   u_max=float(np.max(u)), time_unit=time_unit, y_abs_max=max(y_abs, 1e-12))


#: a candidate effect: the package's one effect interface (`core.effects.base.SignalEffect`, an `Effect` whose
#: transform is one function on the input or the output and whose bounds may follow the data):
#: `Effect(id, title, where, apply, params, physics, explain, make_apply)`; `bind(scale)` before use
Effect = SignalEffect


# ---------------------------------------------------------------------------------------------- signal kernels
def _play_loop(x: np.ndarray, half: float) -> np.ndarray:
    y = np.empty_like(x)
    s = x[0]
    for k in range(x.size):
        v = x[k]
        if v - s > half:
            s = v - half
        elif s - v > half:
            s = v + half
        y[k] = s
    return y


try:  # the play operator is a sequential loop: compile it when numba is there (it is in requirements)
    from numba import njit

    _play_loop = njit(cache=True)(_play_loop)  # type: ignore[assignment]
except ImportError:  # pragma: no cover - numba is a dependency, plain Python still works
    pass


def play_operator(x: np.ndarray, width: float) -> np.ndarray:
    """Backlash / play operator of total width `width`: the output follows the input only once the input
    has crossed the play; it starts centred on x[0]. Rate-independent hysteresis (Coulomb-like friction)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    if width <= 0.0:
        return x.copy()
    return _play_loop(x, 0.5 * float(width))


def deadzone(x: np.ndarray, half_width: float, center: float) -> np.ndarray:
    """Dead zone of half-width `half_width` around `center`; outside it the input passes shifted by the
    half-width, so the slope is kept and `center` maps to itself."""
    x = np.asarray(x, dtype=np.float64)
    d = x - center
    out = np.where(d > half_width, d - half_width, np.where(d < -half_width, d + half_width, 0.0))
    return center + out


def _shift(x: np.ndarray, t: np.ndarray, delay: float) -> np.ndarray:
    if delay <= 0.0:
        return np.asarray(x, dtype=np.float64).copy()
    return np.interp(t - delay, t, x, left=x[0])


def _first_order(x: np.ndarray, dt: float, tau: float) -> np.ndarray:
    """tau*y' + y = x discretised exactly for a signal that moves within the sample (no extra sample of
    delay, so tau -> 0 gives back x), starting at rest at x[0]."""
    a = math.exp(-dt / max(tau, 1e-300))
    b, den = np.array([1.0 - a]), np.array([1.0, -a])
    return lfilter(b, den, x, zi=lfilter_zi(b, den) * x[0])[0]


def _zoh_second_order(dt: float, wn: float, zeta: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation of wn^2 / (s^2 + 2 zeta wn s + wn^2) in closed form (modal, complex), as
    (b, a) without the leading zero of b. Cheaper than scipy's cont2discrete by ~1000x."""
    if abs(zeta - 1.0) < 1e-6:  # (near-)repeated pole: the modal form needs distinct eigenvalues
        from scipy.linalg import expm

        m = np.zeros((3, 3))
        m[0, 1], m[1, 0], m[1, 1], m[1, 2] = 1.0, -wn * wn, -2.0 * zeta * wn, 1.0
        em = expm(m * dt)
        ad, bd = em[:2, :2], em[:2, 2]
    else:
        root = np.sqrt(complex(zeta * zeta - 1.0))
        lam = np.array([-zeta * wn + wn * root, -zeta * wn - wn * root])
        v = np.array([[1.0, 1.0], lam])
        vinv = np.linalg.inv(v)
        e = np.exp(lam * dt)
        ad = ((v * e) @ vinv).real
        bd = ((v * ((e - 1.0) / lam)) @ vinv @ np.array([0.0, 1.0])).real
    c = np.array([wn * wn, 0.0])
    adj0 = np.array([[-ad[1, 1], ad[0, 1]], [ad[1, 0], -ad[0, 0]]])
    b = np.array([c @ bd, c @ adj0 @ bd])
    a = np.array([1.0, -(ad[0, 0] + ad[1, 1]), ad[0, 0] * ad[1, 1] - ad[0, 1] * ad[1, 0]])
    return b, a


def _second_order(x: np.ndarray, dt: float, wn: float, zeta: float) -> np.ndarray:
    """wn^2 / (s^2 + 2 zeta wn s + wn^2), unit static gain, at rest at x[0]: the exact ZOH discretisation
    advanced by its one sample of hold delay (so a very fast element gives back x, like sensor_lag)."""
    b, a = _zoh_second_order(dt, wn, zeta)
    return lfilter(b, a, x, zi=lfilter_zi(b, a) * x[0])[0]


def _dt(t: np.ndarray) -> float:
    return float(t[1] - t[0]) if t.size > 1 else 1.0


# ---------------------------------------------------------------------------------------------- the catalogue
def _p_dead_time(s: SignalScale) -> list[Param]:
    return [Param("delay", 0.0, 0.0, min(0.25 * s.duration, 60.0 * s.dt), s.time_unit,
                  "transport delay of the input")]


def _p_lag(s: SignalScale) -> list[Param]:
    lo, hi = 0.05 * s.dt, max(0.1 * s.duration, 10 * s.dt)
    return [Param("tau", lo, lo, hi, s.time_unit, "sensor/filter time constant", log_scale=True)]


def _p_deadband(s: SignalScale) -> list[Param]:
    c = s.u_zero
    return [Param("half_width", 0.0, 0.0, 0.3 * s.u_span, "input unit", "half-width of the dead zone"),
            Param("center", c, c - 0.2 * s.u_span, c + 0.2 * s.u_span, "input unit", "centre of the dead zone")]


def _p_backlash(s: SignalScale) -> list[Param]:
    return [Param("width", 0.0, 0.0, 0.3 * s.u_span, "input unit", "total play of the backlash operator")]


def _p_deadband_backlash(s: SignalScale) -> list[Param]:
    return _p_deadband(s)[:1] + _p_backlash(s) + _p_deadband(s)[1:]


def _p_asym(s: SignalScale) -> list[Param]:
    return [Param("ratio", 1.0, 0.2, 5.0, "-", "gain above the input zero / gain below it", log_scale=True)]


def _p_line(s: SignalScale) -> list[Param]:
    unit = "rad/" + s.time_unit
    wmin = 2 * math.pi * 2.0 / max(s.duration, 1e-12)
    wmax = 0.8 * math.pi / s.dt
    return [Param("wn", wmax, wmin, wmax, unit, "natural frequency of the compliance-inertance resonance",
                  log_scale=True),
            Param("zeta", 0.7, 0.005, 2.0, "-", "damping ratio", log_scale=True)]


def _p_saturation(s: SignalScale) -> list[Param]:
    return [Param("y_sat", 20.0 * s.y_abs_max, 0.25 * s.y_abs_max, 20.0 * s.y_abs_max, "output unit",
                  "output level the soft saturation tends to", log_scale=True)]


def _asym_apply(s: SignalScale) -> ApplyFn:
    z = s.u_zero
    return lambda x, t, v: np.where(x > z, z + (x - z) * v["ratio"], x)


def _explain_line(v: Mapping[str, float], s: SignalScale) -> str:
    f = v["wn"] / (2 * math.pi)
    per = 1.0 / f if f > 0 else float("inf")
    return (f"a lightly damped compliance-inertance resonance (line/load) with wn = {v['wn']:.3g} rad/{s.time_unit} "
            f"(f = {f:.3g} 1/{s.time_unit}, period {per:.3g} {s.time_unit}) and damping ratio zeta = {v['zeta']:.3g}")


_BUILTIN: list[Effect] = [
    Effect("dead_time", "dead time (input delay)", "input",
           lambda x, t, v: _shift(x, t, v["delay"]), _p_dead_time,
           "transport delay between command and plant: electronics, bus latency, fluid transport",
           lambda v, s: f"a dead time of {v['delay']:.3g} {s.time_unit} on the input"),
    Effect("sensor_lag", "sensor lag (first-order output lag)", "output",
           lambda x, t, v: _first_order(x, _dt(t), v["tau"]), _p_lag,
           "the sensor (or its anti-alias filter) reports a first-order-lagged output",
           lambda v, s: f"a first-order sensor lag with tau = {v['tau']:.3g} {s.time_unit}"),
    Effect("input_deadband", "input deadband", "input",
           lambda x, t, v: deadzone(x, v["half_width"], v["center"]), _p_deadband,
           "no response until the input leaves a band: valve overlap, spring pre-load, current threshold",
           lambda v, s: (f"an input deadband of half-width {v['half_width']:.3g} (total {2 * v['half_width']:.3g}) "
                         f"input units around {v['center']:.3g}")),
    Effect("input_deadband_backlash", "input deadband with backlash hysteresis", "input",
           lambda x, t, v: play_operator(deadzone(x, v["half_width"], v["center"]), v["width"]),
           _p_deadband_backlash,
           "valve overlap followed by friction-induced play: a dead zone and a direction-dependent offset",
           lambda v, s: (f"an input deadband of half-width {v['half_width']:.3g} input units around {v['center']:.3g} "
                         f"followed by backlash hysteresis of total width {v['width']:.3g} input units")),
    Effect("backlash", "friction / hysteresis (backlash play on the input)", "input",
           lambda x, t, v: play_operator(x, v["width"]), _p_backlash,
           "Coulomb friction of a spool/vane or mechanical play: the plant follows the input only after "
           "the input reverses by the play width (rate-independent hysteresis)",
           lambda v, s: f"friction/backlash hysteresis of total width {v['width']:.3g} input units"),
    Effect("asymmetric_gain", "direction-dependent (asymmetric) gain", "input",
           lambda x, t, v: x, _p_asym,  # the real transform needs the input's zero: make_apply
           "unequal effective areas (differential cylinder) or asymmetric valve lands: the gain for "
           "inputs above the zero differs from below",
           lambda v, s: (f"a direction-dependent gain: the gain for inputs above {s.u_zero:.3g} is {v['ratio']:.3g} "
                         f"times the gain below it"),
           make_apply=_asym_apply),
    Effect("output_saturation", "non-proportional gain (soft output saturation)", "output",
           lambda x, t, v: v["y_sat"] * np.tanh(x / v["y_sat"]), _p_saturation,
           "the output stops growing in proportion: pump delivery or relief-valve flow limit, valve flow "
           "saturation, leakage that grows with load pressure (y_sat * tanh(y / y_sat))",
           lambda v, s: (f"a non-proportional gain: the output saturates softly towards {v['y_sat']:.3g} output units "
                         f"(flow limit; y_sat*tanh(y/y_sat))")),
    Effect("line_dynamics", "line dynamics (compliance-inertance resonance at the output)", "output",
           lambda x, t, v: _second_order(x, _dt(t), v["wn"], v["zeta"]), _p_line,
           "oil compliance and line/load inertance form a lightly damped 2nd-order element between the "
           "modelled quantity and the sensor", _explain_line),
    Effect("input_line_dynamics", "line dynamics (compliance-inertance resonance at the input)", "input",
           lambda x, t, v: _second_order(x, _dt(t), v["wn"], v["zeta"]), _p_line,
           "a lightly damped 2nd-order element (supply line, valve spool-spring) before the modelled plant",
           lambda v, s: "at the input, " + _explain_line(v, s)),
]


_REGISTRY: dict[str, Effect] = {}


def register_effect(effect: Effect, *, replace_existing: bool = False) -> Effect:
    """Add a (rig-specific) candidate to the catalogue every later diagnosis considers."""
    if effect.id in _REGISTRY and not replace_existing:
        raise ConfigError(f"effect id {effect.id!r} is already registered (pass replace_existing=True)")
    _REGISTRY[effect.id] = effect
    return effect


for _e in _BUILTIN:
    register_effect(_e)


def registered_ids() -> list[str]:
    return list(_REGISTRY)


def get_effect(effect_id: str) -> Effect:
    try:
        return _REGISTRY[effect_id]
    except KeyError:
        raise ConfigError(f"unknown effect {effect_id!r}; known: {', '.join(_REGISTRY)}") from None


def catalogue(scale: SignalScale, ids: Sequence[str] | None = None, extra: Sequence[Effect] = ()) -> list[Effect]:
    """The candidates bound to the data scale: `ids` from the registry (default all) plus `extra`."""
    chosen = [get_effect(i) for i in ids] if ids is not None else list(_REGISTRY.values())
    seen = {e.id for e in chosen}
    for e in extra:
        if e.id in seen:
            raise ConfigError(f"extra effect id {e.id!r} clashes with a catalogue effect")
        chosen.append(e)
        seen.add(e.id)
    return [e.bind(scale) for e in chosen]
