"""line_dynamics — a hydraulic line with inertance between the valve and the clutch.

Physics: the oil column of a line of length L and bore A has inertance I = rho L / A and resistance R
(laminar: 128 mu L / (pi d^4)); the valve then regulates its own chamber (compliance C_valve), not the
clutch, and the oil column rings against the chamber (seed 000 blames pipe dynamics for its mismatch).
Kernel hooks: AUG_I_LINE (Pa s^2/m^3, line states active when > 0), AUG_R_LINE (Pa s/m^3), AUG_C_VALVE
(m^3/Pa, fixed at its default unless fitted). Off value: I_line = 0 (one hydraulic node, nominal).
How it shows in a log: delayed/oscillatory fill onset, an overshoot and ringing (tens to hundreds of Hz,
damped by R_line) after fast command edges — the fast-fill pulse and the step — and a pressure drop
R_line * Q while oil flows; static holds unchanged.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

from ..protocol import Hooks
from .base import Effect, EffectParam


class LineDynamics(Effect):
    id = "line_dynamics"
    title = "valve-to-clutch line inertance"
    seed = "seed 000 (pipe dynamics left out); seed 002 (hydraulic lines)"
    params = (
        EffectParam("I_line", 0.0, 0.0, 3.0e8, "Pa s^2/m^3", "line inertance rho L / A"),
        EffectParam("R_line", 5.0e8, 0.0, 2.0e10, "Pa s/m^3", "line resistance"),
        EffectParam("C_valve", 5.0e-15, 1.0e-16, 1.0e-12, "m^3/Pa", "valve-chamber compliance", log_scale=True),
    )
    typical: ClassVar[dict[str, float]] = {"I_line": 4.0e7, "R_line": 1.0e9, "C_valve": 5.0e-15}
    hooks: ClassVar[tuple[str, ...]] = ("I_line", "R_line", "C_valve")

    def apply_hooks(self, values: Mapping[str, float], hooks: Hooks) -> None:
        inert = float(values["I_line"])
        if inert > 0.0:
            hooks["I_line"] = inert
            hooks["R_line"] = float(values["R_line"])
            hooks["C_valve"] = float(values["C_valve"])
