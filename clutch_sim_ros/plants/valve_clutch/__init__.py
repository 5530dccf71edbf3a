"""`valve_clutch`: the solenoid pressure-reducing valve feeding a wet clutch (shared/plant-reference.md, seeds
000/001/003). The equations live in `kernel.py`; this module declares the plant to the protocol.
"""

from __future__ import annotations

from typing import Callable, ClassVar, Mapping

import numpy as np

from ...core.protocol import HookSpec, ParamSpec, PlantKernel, PlantModel, Signal, StateSpec
from . import phases as _phases
from . import profiles as _profiles

__all__ = ["ValveClutch", "PARAMS", "PARAM_NAMES", "PARAM_INDEX", "HOOKS"]

_REF = "plant reference §4"


def _p(name, nominal, unit, doc, source=_REF, rng=None, allow_zero=False):
    return ParamSpec(name, nominal, unit, doc, source, rng, allow_zero=allow_zero)


def _pm(nominal: float, rel: float) -> tuple[float, float]:
    return (nominal * (1.0 - rel), nominal * (1.0 + rel))


# order = the kernel's parameter vector layout (kernel.RHO ... kernel.P_S_NOM)
PARAMS = (
    _p("rho", 850.0, "kg/m^3", "ATF density"),
    _p("beta", 1.6e9, "Pa", "bulk modulus, valve sensing chambers", "seeds 001/003 beta_e"),
    _p("dp_tr", 5.0e3, "Pa", "laminar transition of the orifice law N8", "seed 002 eq. 48 idea"),
    _p("tau_f", 3.0e-3, "s", "coil-current low-pass filter", "seed 003"),
    _p("k_a", 2.64e-3, "N m^2/A^2", "magnetic force constant", "seed 001 eq. 1 (x 0.53)", (2.508e-3, 2.772e-3)),
    _p("k_b", 1.0e-2, "m", "magnetic air-gap offset", "seed 001"),
    _p("M_v", 25.0e-3, "kg", "spool + armature mass", "seed 001"),
    _p("K_e", 5000.0, "N/m", "spring + flow-force rate"),
    _p("F_0", 1.62, "N", "spring preload", "seed 004 eq. 1", (1.458, 1.782)),
    _p("c_v", 2.0, "N s/m", "viscous spool damping", "seed 002 Bpcv", (1.8, 2.2)),
    _p("x_max", 1.0e-3, "m", "hard stops at +/- x_max", "seeds 001/003"),
    _p("K_stop", 1.0e6, "N/m", "stop contact stiffness", "seed 000 eq. 3"),
    _p("D_stop", 100.0, "N s/m", "stop contact damping"),
    _p("A_C", 1.20e-5, "m^2", "sensing chamber C area"),
    _p("A_D", 0.48e-5, "m^2", "sensing chamber D area"),
    _p("V_C", 7.53e-7, "m^3", "chamber C volume", "seed 003 table"),
    _p("V_D", 1.04e-6, "m^3", "chamber D volume", "seed 003 table"),
    _p("G_C", 3.9e-12, "m^3/(s Pa)", "laminar restrictor to chamber C"),
    _p("G_D", 5.4e-12, "m^3/(s Pa)", "laminar restrictor to chamber D"),
    _p("w", 3.0e-3, "m", "metering area gradient", "seed 001"),
    _p("C_d", 0.70, "1", "discharge coefficient", "seed 002", (0.644, 0.756)),
    _p("A_leak", 3.0e-8, "m^2", "edge leakage area", "seed 000 eq. 11"),
    _p("A_p", 7.75e-4, "m^2", "clutch piston area", "seed 001 A_L"),
    _p("V_dead", 4.0e-6, "m^3", "fill volume (stage 1)", _REF, (3.6e-6, 4.4e-6)),
    _p("p_fill", 5.0e3, "Pa", "end-of-fill pressure", "seed 000 stage 1"),
    _p("V0", 2.0e-5, "m^3", "clutch chamber volume", "seed 001 V_L"),
    _p("k_s", 3.0e8, "Pa", "effective bulk modulus of the clutch circuit", "seed 000 k_s"),
    _p("F_r0", 93.0, "N", "reset-spring preload"),
    _p("k_r", 2.0e4, "N/m", "reset-spring rate"),
    _p("x_c", 2.0e-3, "m", "piston stroke to plate contact"),
    _p("k_pack", 6.0e5, "N/m", "plate-pack stiffness (stage 4)", _REF, (5.4e5, 6.6e5)),
    _p("w_s", 500.0, "Pa", "stage blending width"),
    _p("p_t", 0.0, "Pa", "tank pressure (gauge)", allow_zero=True),
    _p(
        "p_s_nominal",
        1.0e6,
        "Pa",
        "supply used when a log carries no p_supply column",
        "config/valve_clutch.yaml (not in the reference table)",
    ),
)

#: parameter names in the kernel's order, and their indices
PARAM_NAMES: tuple[str, ...] = tuple(p.name for p in PARAMS)
PARAM_INDEX: dict[str, int] = {n: k for k, n in enumerate(PARAM_NAMES)}

HOOKS = (
    HookSpec("F_coulomb", "N", "Coulomb spool friction, F = -F_c tanh(v / v_eps)"),
    HookSpec("v_eps", "m/s", "friction smoothing velocity (1e-3 when zero)"),
    HookSpec("G_leak", "m^3/(s Pa)", "laminar leakage clutch node -> tank"),
    HookSpec("R_sup", "Pa s/m^3", "supply-line resistance (supply node active when > 0)"),
    HookSpec("tau_sup", "s", "supply-node time constant R_sup C_sup"),
    HookSpec("I_line", "Pa s^2/m^3", "line inertance valve -> clutch (line states active when > 0)"),
    HookSpec("R_line", "Pa s/m^3", "line resistance"),
    HookSpec("C_valve", "m^3/Pa", "valve-chamber compliance when the line is active"),
    HookSpec("V_air", "m^3", "free entrained-air volume at atmospheric pressure (isothermal)"),
    HookSpec("p_atm", "Pa", "atmospheric pressure (absolute reference of the air term)"),
    HookSpec("F_seal", "N", "piston seal friction (shifts stroke thresholds by F_seal / A_p)"),
    HookSpec("q_eps", "m^3/s", "flow at which the seal-friction direction saturates"),
    HookSpec("tau_seal", "s", "direction-state time constant"),
)


class ValveClutch(PlantModel):
    specialise = True  # bundled plant: the integrator compiled with its functions bound (core/specialise.py)
    id = "valve_clutch"
    title = "solenoid pressure-reducing valve + wet clutch"
    seed = "seeds 000/001/003, shared/plant-reference.md"
    params = PARAMS
    states = (
        StateSpec("i_f", "A", 1e-6, "low-pass-filtered coil current"),
        StateSpec("x", "m", 1e-9, "spool displacement"),
        StateSpec("v", "m/s", 1e-6, "spool velocity"),
        StateSpec("p_c", "Pa", 1.0, "sensing chamber C pressure"),
        StateSpec("p_d", "Pa", 1.0, "sensing chamber D pressure"),
        StateSpec("V_cl", "m^3", 1e-15, "clutch-node oil volume (tolerance: 1 Pa x C_cl)"),
        StateSpec("p_v", "Pa", 1.0, "valve-chamber pressure (line_dynamics only)"),
        StateSpec("q_l", "m^3/s", 1e-10, "line flow (line_dynamics only)"),
        StateSpec("p_sup", "Pa", 1.0, "supply-node pressure (supply_sag only)"),
        StateSpec("s_h", "1", 1e-6, "piston-motion direction (seal_friction only)"),
    )
    inputs = (
        Signal("current_cmd", "A", "solenoid current command", role="command", topic="current_cmd"),
        Signal(
            "p_supply",
            "Pa",
            "supply pressure at the valve inlet (set point: the log's median)",
            role="condition",
            default_param="p_s_nominal",
            topic="supply_cmd",
        ),
    )
    outputs = (  # order = the kernel's OUT_* layout
        Signal("p_clutch", "Pa", "clutch pressure", measured=True, topic="pressure"),
        Signal("p_reduced", "Pa", "valve controlled-chamber pressure", topic="reduced_pressure"),
        Signal("x_spool", "m", "spool displacement"),
        Signal("x_piston", "m", "clutch piston stroke"),
        Signal("q_valve", "m^3/s", "valve flow Q_s - Q_t"),
        Signal("current", "A", "filtered coil current"),
        Signal("v_spool", "m/s", "spool velocity"),
        Signal("p_c", "Pa", "sensing chamber C pressure"),
        Signal("p_d", "Pa", "sensing chamber D pressure"),
        Signal("p_supply", "Pa", "pressure at the valve supply port", topic="supply_pressure"),
    )
    #: outputs `clutch-sim simulate` writes (the SIM.csv columns of the plant reference, as before the port)
    sim_columns: ClassVar[tuple[str, ...]] = ("p_clutch", "p_reduced", "x_spool", "x_piston", "q_valve", "current")
    hooks = HOOKS
    phases = _phases.PHASES
    envelope = {"x": (-20e-3, 20e-3), "p_c": (-1e9, 1e9), "p_d": (-1e9, 1e9), "p_v": (-1e9, 1e9)}
    namespace = "clutch"
    state_outputs = ("x_spool", "x_piston", "q_valve", "current", "v_spool")  # topics.STATE_FIELDS
    config_file = "valve_clutch.yaml"
    profiles: ClassVar[Mapping[str, Callable[..., tuple[np.ndarray, dict[str, np.ndarray]]]]] = _profiles.INPUT_PROFILES
    derived: ClassVar[Mapping[str, Callable[[Mapping[str, float]], float]]] = {
        "p_pre": _phases.prestress_pressure,
        "p_con": _phases.contact_pressure,
    }

    def _load_kernel(self) -> PlantKernel:
        from . import kernel as K

        return PlantKernel(K.NX, K.NOUT, K.ND, K.NWS, K.derive, K.rhs, K.outputs, K.scales, K.active, K.rest, K.check)

    def reference_simulate(self, plant, inputs, rtol=1e-9, method="Radau"):
        """The plant reference's own form: Radau on the six equations with p_r as a state (§3)."""
        from .reference import reference_simulate

        return reference_simulate(plant, inputs, rtol=rtol, method=method)

    def validate(self, values):
        if values["A_C"] <= values["A_D"]:
            return f"A_C must exceed A_D (net feedback area), got {values['A_C']} <= {values['A_D']}"
        return ""

    def label_phases(self, t, inputs, outputs, params):
        return _phases.label_phases(t, inputs["current_cmd"], outputs["p_clutch"], params)
