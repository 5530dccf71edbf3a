"""leakage — laminar leakage from the clutch chamber to tank (piston seals, rotating seal rings).

Physics: Hagen-Poiseuille gap flow Q = G_leak p_clutch out of the clutch node (seed 000 blames its flow
mismatch on leakage left out). Kernel hook: AUG_G_LEAK in m^3/(s Pa) (1e-11 ~ 0.3 l/min at 5 bar).
Off value: G_leak = 0.
How it shows in a log: the valve has to keep feeding the leak, so the regulated hold pressure sags
below the nominal static curve, more at higher pressure (an offset growing with p); after release the
pressure decays faster; fill and edges almost unchanged.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

from ..protocol import Hooks
from .base import Effect, EffectParam


class Leakage(Effect):
    id = "leakage"
    title = "clutch leakage to tank"
    seed = "seed 000 (leakage left out explains the flow mismatch)"
    params = (EffectParam("G_leak", 0.0, 0.0, 2.0e-10, "m^3/(s Pa)", "laminar leakage conductance clutch -> tank"),)
    typical: ClassVar[dict[str, float]] = {"G_leak": 1.0e-11}
    hooks: ClassVar[tuple[str, ...]] = ("G_leak",)

    def apply_hooks(self, values: Mapping[str, float], hooks: Hooks) -> None:
        hooks["G_leak"] = float(values["G_leak"])
