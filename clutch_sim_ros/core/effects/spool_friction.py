"""spool_friction — Coulomb friction of the valve spool in its sleeve.

Physics: seal/sleeve contact adds a velocity-direction force F = -F_c tanh(v / v_eps) to the spool
force balance N4 (seed 004 models Coulomb, viscous and Stribeck friction with dither). Kernel hooks:
AUG_F_COULOMB (N) and AUG_V_EPS (m/s): the tanh regularisation lets the spool creep at ~v_eps F/F_c, so
v_eps sets how long it sticks (1e-4 m/s: a real hysteresis over 0.2 s holds; 1e-3: it creeps back to the
frictionless level within ~10 ms). Off value: F_c = 0 (hook inactive).
How it shows in a log: hysteresis of the static current-pressure curve — on a staircase the
pressure levels reached going up lie above those going down by about 2 F_c / (A_C - A_D)
(0.1 N ~ 0.14 bar each way); small sticky offsets in holds, otherwise edges unchanged.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

from ..protocol import Hooks
from .base import Effect, EffectParam


class SpoolFriction(Effect):
    id = "spool_friction"
    title = "spool Coulomb friction"
    seed = "seed 004 (Coulomb / viscous / Stribeck valve friction)"
    params = (
        EffectParam("F_coulomb_N", 0.0, 0.0, 2.0, "N", "Coulomb friction force on the spool"),
        EffectParam(
            "v_eps_mps",
            1.0e-4,
            1.0e-5,
            1.0e-2,
            "m/s",
            "creep velocity of the regularised friction law (below it the spool sticks)",
            log_scale=True,
        ),
    )
    typical: ClassVar[dict[str, float]] = {"F_coulomb_N": 0.15, "v_eps_mps": 1.0e-4}
    hooks: ClassVar[tuple[str, ...]] = ("F_coulomb", "v_eps")

    def apply_hooks(self, values: Mapping[str, float], hooks: Hooks) -> None:
        fc = float(values["F_coulomb_N"])
        if fc > 0.0:
            hooks["F_coulomb"] = fc
            hooks["v_eps"] = float(values["v_eps_mps"])
