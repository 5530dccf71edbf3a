"""solenoid_dynamics — the solenoid valve's orifices and the command chamber set the command pressure.

Physics (seed 002, "validation including solenoid dynamics"): the PWM solenoid fills and empties the pressure
control valve's command chamber through its inlet seat and exhaust orifice; the orifice flows (square roots of
the pressure drops), the chamber's compliance and the control-valve spool's displacement flow make the command
pressure a nonlinear, line-pressure dependent function of the duty, with its own rise and decay. A model that
lets the command pressure follow (1 - duty) p_line through a fixed lag (the seed's first attempt,
`solenoid_model: 0`) leaves this out, and its calibration compensates with unphysical discharge coefficients
(seed 002 Table 2: Cd 0.85 in, 0.15 out) that do not hold at another operating point.
Model: hook `sol_share` in [0, 1.5] blends the command-chamber rate of the fixed lag (0) with the solenoid model
(1, eqs. 1-9 with the plant's solenoid parameters, which the seed did not retune); the strength at 1 IS the
plant's solenoid model, so a fitted share near 1 says the missing physics is the solenoid model as it is.
Off value: sol_share = 0 (the lag model unchanged). Only for plants with a `sol_share` hook (shift_hydraulics
with solenoid_model = 0).
How it shows in a log: the clutch-pressure plateaus of the part duties sit off the lag model's linear
duty-to-pressure line (higher for low duty, lower for high), the fill and the release edges are shaped by the
orifices (a slower decay towards exhaust), and the error changes with the line pressure.
"""

from __future__ import annotations

from typing import ClassVar, Mapping

from ..protocol import Hooks
from .base import Effect, EffectParam


class SolenoidDynamics(Effect):
    id = "solenoid_dynamics"
    title = "solenoid valve + command-chamber dynamics"
    seed = "seed 002 (Tables 2-3: without the solenoid dynamics the tuned values are unphysical)"
    params = (
        EffectParam(
            "sol_share",
            0.0,
            0.0,
            1.5,
            "1",
            "share of the solenoid + command-chamber physics in the command pressure (1: the solenoid model; "
            "above 1 the blend is extrapolated, so a fit can show that 1 lies inside its interval)",
        ),
    )
    typical: ClassVar[dict[str, float]] = {"sol_share": 0.5}
    hooks: ClassVar[tuple[str, ...]] = ("sol_share",)

    def apply_hooks(self, values: Mapping[str, float], hooks: Hooks) -> None:
        hooks["sol_share"] = float(values["sol_share"])
