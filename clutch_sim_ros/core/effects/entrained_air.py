"""entrained_air — free air entrained in the clutch oil (isothermal gas compliance).

Physics: a free-air volume V_air (at atmospheric pressure) in the clutch circuit compresses as
V = V_air p_atm / (p + p_atm) (isothermal), adding the compliance V_air p_atm / (p + p_atm)^2 to the
four-stage C_cl(p) (seed 000's effective bulk modulus k_s look-up stands for this). Kernel hooks:
AUG_V_AIR (m^3), AUG_P_ATM = 101325 Pa. Off value: V_air = 0.
How it shows in a log: the clutch takes more oil before pressure builds — a longer fill/stroke and a
softer, slower rise through engagement (most visible at low pressure, 0-3 bar, on the step and the
shift's fast-fill); release slower at low pressure; static levels unchanged.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

from ..protocol import Hooks
from .base import Effect, EffectParam


class EntrainedAir(Effect):
    id = "entrained_air"
    title = "entrained free air"
    seed = "seed 000 (effective bulk modulus k_s of the clutch circuit)"
    params = (EffectParam("V_air", 0.0, 0.0, 5.0e-6, "m^3", "free air volume at atmospheric pressure"),)
    typical: ClassVar[dict[str, float]] = {"V_air": 1.0e-6}
    hooks: ClassVar[tuple[str, ...]] = ("V_air", "p_atm")

    def apply_hooks(self, values: Mapping[str, float], hooks: Hooks) -> None:
        va = float(values["V_air"])
        if va > 0.0:
            hooks["V_air"] = va
            hooks["p_atm"] = 1.01325e5
