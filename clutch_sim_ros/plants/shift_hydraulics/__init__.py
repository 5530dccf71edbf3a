"""`shift_hydraulics`: seed 002's shift hydraulic system of a clutch-to-clutch stepped automatic transmission —
four PWM solenoid valves, pressure control valves, clutches with accumulators, the pump and the line-pressure
regulator (Watechagit & Srinivasan, SAE 2001). The equations live in `kernel.py`, the parameters in
`params.py`, the application chart and the TCU shift scheduler in `schedule.py`; docs/plants/shift_hydraulics.md.
"""

from __future__ import annotations

from typing import Callable, ClassVar, Mapping

import numpy as np

from ...core.protocol import HookSpec, ParamSpec, PlantKernel, PlantModel, Signal, StateSpec
from . import kernel as K
from . import schedule as _schedule
from .params import PARAMS, PSI

__all__ = ["ShiftHydraulics", "PSI", "plot_shift"]

_BLOCK = (
    ("phi", "Wb", "solenoid flux (switched PWM only)"),
    ("x_sol", "m", "solenoid plunger displacement (switched PWM only)"),
    ("v_sol", "m/s", "plunger velocity (switched PWM only)"),
    ("p_cmd", "Pa", "command-chamber pressure"),
    ("x_pcv", "m", "pressure-control-valve spool"),
    ("v_pcv", "m/s", "control-valve spool velocity"),
    ("p_feed", "Pa", "feeding-chamber pressure"),
    ("p_clutch", "Pa", "clutch + accumulator pressure"),
    ("x_clutch", "m", "clutch piston"),
    ("v_clutch", "m/s", "clutch piston velocity"),
    ("x_acc", "m", "accumulator piston"),
    ("v_acc", "m/s", "accumulator piston velocity"),
    ("p_cmd_lag", "Pa", "command pressure of the fixed-lag model (solenoid_model = 0 only)"),
)
_SHARED = (
    ("p_line", "Pa", "line pressure (regulator main chamber)"),
    ("x_rv", "m", "regulator spool"),
    ("v_rv", "m/s", "regulator spool velocity"),
    ("p_B", "Pa", "regulator B-chamber pressure"),
)


def _states() -> tuple[StateSpec, ...]:
    # the kernel's error scales are the tolerances
    isc = K._ISC_BLOCK * K.NCL + K._ISC_SHARED  # noqa: SLF001
    rows = [(f"{n}_{c}", u, d) for c in K.CLUTCHES for n, u, d in _BLOCK] + list(_SHARED)
    return tuple(StateSpec(n, u, 1.0 / isc[k], d) for k, (n, u, d) in enumerate(rows))


def _outputs() -> tuple[Signal, ...]:
    out = [
        Signal(f"p_{c}", "Pa", f"{c} clutch pressure", measured=True, topic=f"clutch_{c.lower()}/pressure")
        for c in K.CLUTCHES
    ]
    out.append(Signal("p_line", "Pa", "line pressure", measured=True, topic="line_pressure"))
    out += [
        Signal(f"p_cmd_{c}", "Pa", f"{c} command pressure", topic=f"clutch_{c.lower()}/command_pressure")
        for c in K.CLUTCHES
    ]
    out += [Signal(f"x_clutch_{c}", "m", f"{c} clutch piston position") for c in K.CLUTCHES]
    out += [Signal(f"x_acc_{c}", "m", f"{c} accumulator piston position") for c in K.CLUTCHES]
    out += [Signal(f"i_sol_{c}", "A", f"{c} solenoid current (cycle mean when averaged)") for c in K.CLUTCHES]
    return tuple(out)


class ShiftHydraulics(PlantModel):
    specialise = True  # bundled plant: the integrator compiled with its functions bound (core/specialise.py)
    id = "shift_hydraulics"
    title = "shift hydraulics of a clutch-to-clutch automatic transmission (4 PWM solenoids, line regulator)"
    seed = "seed 002 (Watechagit & Srinivasan, SAE 2001)"
    params: ClassVar[tuple[ParamSpec, ...]] = PARAMS
    states: ClassVar[tuple[StateSpec, ...]] = _states()
    inputs: ClassVar[tuple[Signal, ...]] = tuple(
        Signal(
            f"duty_{c}",
            "1",
            f"{c} solenoid PWM duty cycle (0 = off: normally open, full pressure)",
            role="command",
            topic=f"clutch_{c.lower()}/duty",
        )
        for c in K.CLUTCHES
    ) + (
        Signal(
            "n_pump",
            "rad/s",
            "pump (engine) speed",
            role="condition",
            default_param="n_pump_nominal",
            topic="pump_speed",
        ),
    )
    outputs: ClassVar[tuple[Signal, ...]] = _outputs()
    hooks: ClassVar[tuple[HookSpec, ...]] = (
        HookSpec(
            "sol_share",
            "1",
            "share of the solenoid + command-chamber physics when solenoid_model = 0 (effect solenoid_dynamics)",
        ),
    )
    envelope = {"p": (-1e8, 1e8)}
    namespace = "shift"
    config_file = "shift_hydraulics.yaml"
    profiles: ClassVar[Mapping[str, Callable[..., tuple[np.ndarray, dict[str, np.ndarray]]]]] = _schedule.PROFILES

    def _load_kernel(self) -> PlantKernel:
        return PlantKernel(K.NX, K.NOUT, K.ND, K.NWS, K.derive, K.rhs, K.outputs, K.scales, K.active, K.rest, K.check)

    def validate(self, values):
        if values["A_cmd"] <= values["A_fb"] * 0.5:
            return f"A_cmd must exceed A_fb / 2 (control-valve gain), got {values['A_cmd']} <= {values['A_fb']} / 2"
        if values["solenoid_model"] not in (0.0, 1.0):
            return f"solenoid_model must be 0 (fixed lag) or 1 (solenoid model), got {values['solenoid_model']}"
        return ""

    def plot(self, result, path: str, measured=None, title: str = "") -> None:
        """The `clutch-sim simulate --plot` picture: the shifts found in the result (seed 002 Figs. 15-19)."""
        plot_shift(result, path)


def plot_shift(result, path: str) -> None:
    """Figures like seed 002's 15-19: the two clutch pressures of each shift and the line pressure [psi]."""
    from .plot import plot_shift as _plot

    _plot(result, path)
