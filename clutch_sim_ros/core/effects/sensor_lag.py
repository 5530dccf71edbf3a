"""sensor_lag — the clutch-pressure sensor (and its anti-alias filter) is not instantaneous.

Physics: a pressure transducer with its signal conditioning reports a low-passed, late pressure. The
measurement chain is modelled first-order-plus-dead-time, the classic reduced form of a higher-order
chain (diaphragm + anti-alias filter + ADC/digital-filter latency), by its total latency T_s (the chain's
low-frequency group delay, the figure a sensor data sheet calls response delay) and the share s of it
that is first-order lag:

    tau = s T_s,   T_d = (1 - s) T_s,   tau dp_meas/dt = p_clutch(t - T_d) - p_meas

applied to the simulated pressure after the plant (output side; exact first-order-hold lag, sub-sample
delay by interpolation); seed 003's measurements go through such a chain. The transport part matters: a
well-damped second-order sensor (zeta ~ 0.7) has an almost linear phase, i.e. it is mostly delay and only
a little lag, which a pure first-order lag (s = 1) cannot reproduce. Off value: T_s = 0 (identity, whatever s).
How it shows in a log: every fast pressure edge is rounded and late (fill jump, step rise, release),
with no change of the static levels and — unlike dead_time/coil_dynamics — the lag also rounds the
plant's own fast features (the stroke knee, the overshoot peak is lower).
"""

from __future__ import annotations

from typing import Any, ClassVar, Mapping

import numpy as np

from ._discrete import Chain, DelayStream, LagStream, Stream, delay, first_order_lag
from .base import Effect, EffectParam
from .dead_time import SAME_DELAY


class SensorLag(Effect):
    id = "sensor_lag"
    title = "pressure-sensor lag"
    seed = "seed 003 (measurement chain)"
    params = (
        EffectParam("latency_sensor_s", 0.0, 0.0, 0.05, "s", "total measurement-chain latency (lag + delay)"),
        EffectParam("lag_share", 1.0, 0.0, 1.0, "1", "share of the latency that is first-order lag"),
    )
    typical: ClassVar[dict[str, float]] = {"latency_sensor_s": 0.005, "lag_share": 0.5}
    # no lag share: a pure delay, which from the pressure alone is the command dead time (time-invariant plant)
    nests: ClassVar[dict[str, dict[str, float]]] = {"dead_time": {"lag_share": 0.0}}
    output_unit: ClassVar[str | None] = "*"

    @staticmethod
    def split(values: Mapping[str, float]) -> tuple[float, float]:
        """(tau, transport delay) in seconds."""
        total = max(float(values["latency_sensor_s"]), 0.0)
        share = min(max(float(values.get("lag_share", 1.0)), 0.0), 1.0)
        return share * total, (1.0 - share) * total

    def transform_output(self, values: Mapping[str, float], t: np.ndarray, pressure: np.ndarray) -> np.ndarray:
        tau, late = self.split(values)
        return first_order_lag(t, delay(t, pressure, late), tau)

    def output_stream(self, values: Mapping[str, float]) -> Stream:
        tau, late = self.split(values)
        return Chain(DelayStream(late), LagStream(tau))

    def reduce_to(self, simpler: str, values: Mapping[str, float]) -> dict[str, float]:
        if simpler != "dead_time":
            raise KeyError(simpler)
        return {"delay_s": float(values["latency_sensor_s"])}

    def look_alikes(
        self, values: Mapping[str, float], uncertainty: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, tuple[dict[str, float], str]]:
        """Its transport part is a command dead time on these logs, when the fit tells that part from zero
        (the lag share's interval does not reach 1)."""
        tau, late = self.split(values)
        if late <= 0.0 or uncertainty.get("lag_share", {}).get("ci95_reaches_max", True):
            return {}
        return {
            "dead_time": (
                {"delay_s": late},
                f"its {late * 1e3:.3g} ms transport part is a delayed pressure reading; {SAME_DELAY}",
            )
        }

    def describe(self, values: Mapping[str, float]) -> str:
        tau, late = self.split(values)
        return f"{super().describe(values)} (lag {tau * 1e3:.3g} ms after a {late * 1e3:.3g} ms delay)"
