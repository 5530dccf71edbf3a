"""seal_friction — friction of the clutch piston seals.

Physics: the piston's lip seals add a force F_seal opposing the piston motion, so the oil pressure must
exceed (F_r0 + F_seal)/A_p to start the stroke and, on return, the piston moves back only below
(F_r0 - F_seal)/A_p (seed 000's piston force balance, eqs. 16-23). Kernel hooks: AUG_F_SEAL (N)
shifts the stroke/contact thresholds by s F_seal / A_p, with the motion direction s = tanh(Q/Q_eps)
smoothed by AUG_TAU_SEAL = 2 ms, AUG_Q_EPS = 1e-6 m^3/s. Off value: F_seal = 0 (hook inactive).
How it shows in a log: the stroke plateau after the fill sits higher by F_seal / A_p (10 N ~ 0.13 bar)
and the piston-return plateau after the release lower by the same amount — a hysteresis in the
1-2 bar band; the hold levels are unchanged.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

from ..protocol import Hooks
from .base import Effect, EffectParam


class SealFriction(Effect):
    id = "seal_friction"
    title = "clutch-piston seal friction"
    seed = "seed 000 (piston force balance, eqs. 16-23)"
    params = (EffectParam("F_seal_N", 0.0, 0.0, 150.0, "N", "piston seal friction force"),)
    typical: ClassVar[dict[str, float]] = {"F_seal_N": 25.0}
    hooks: ClassVar[tuple[str, ...]] = ("F_seal", "q_eps", "tau_seal")

    def apply_hooks(self, values: Mapping[str, float], hooks: Hooks) -> None:
        fs = float(values["F_seal_N"])
        if fs > 0.0:
            hooks["F_seal"] = fs
            hooks["q_eps"] = 1e-6
            hooks["tau_seal"] = 2e-3
