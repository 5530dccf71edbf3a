"""supply_sag — the supply pressure at the valve port sags while the clutch fills.

Physics: the line-pressure circuit (pump, regulator, accumulator, seed 002) is not an ideal source:
a supply-line resistance R_sup feeds a supply node of compliance C_sup = tau_sup / R_sup at the valve
port, so a large fill flow pulls the port pressure down for ~tau_sup. Kernel hooks: AUG_R_SUP (Pa s/m^3,
node active when > 0) and AUG_TAU_SUP (s). Off value: R_sup = 0 (ideal supply, tau_sup irrelevant).
How it shows in a log: a slower fill and a lower, later first pressure rise on the step and the
fast-fill pulse (largest flows), recovering within a few tau_sup; holds unchanged. The logged supply
sensor sits upstream at the regulator, so p_supply itself does not show the sag.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

from ..protocol import Hooks
from .base import Effect, EffectParam


class SupplySag(Effect):
    id = "supply_sag"
    title = "supply-line resistance and supply node"
    seed = "seed 002 (line-pressure regulator, accumulator)"
    params = (
        EffectParam("R_sup", 0.0, 0.0, 2.0e10, "Pa s/m^3", "supply-line resistance (1e9 ~ 1 bar per 6 l/min)"),
        EffectParam("tau_sup_s", 0.02, 1.0e-3, 0.5, "s", "supply-node time constant R_sup C_sup", log_scale=True),
    )
    typical: ClassVar[dict[str, float]] = {"R_sup": 3.0e9, "tau_sup_s": 0.05}
    hooks: ClassVar[tuple[str, ...]] = ("R_sup", "tau_sup")

    def apply_hooks(self, values: Mapping[str, float], hooks: Hooks) -> None:
        r = float(values["R_sup"])
        if r > 0.0:
            hooks["R_sup"] = r
            hooks["tau_sup"] = float(values["tau_sup_s"])
