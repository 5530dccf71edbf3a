"""The rig's concealed effects: richer physical forms than the diagnosis candidates, with random strengths.

Each entry draws its physical parameters from ranges chosen so the mismatch against the nominal plant is
visible above the 0.01-0.03 bar sensor noise yet realistic for a transmission bench. The packed vector
`E` (float64[NE]) and the integer code feed the rig's compiled right-hand side (truth/rig.py); the
`equivalent` dict is a rough first-order equivalent in the candidate's terms, for scoring only.

    id               truth form (rig)                                         candidate (core/effects)
    dead_time        CAN transport delay, per-message jitter, linear hold      pure delay
    coil_dynamics    L(x) di/dt + i dL/dx v + R i = V, PI current loop, V_bat   first-order lag
                     saturation (averaged PWM driver), L(x) from the force law
    spool_friction   Stribeck + Coulomb + extra viscous, tanh-regularised      Coulomb
    leakage          laminar + turbulent orifice (sqrt(p)) leak                laminar
    supply_sag       regulator droop with pump flow limit + gas accumulator    R-C supply node
    line_dynamics    two-segment line: 2 inertances, distributed compliance    one R-I segment
                     with hose-wall damping, laminar + turbulent loss
    entrained_air    polytropic free air with pressure-driven dissolution      isothermal fixed air
    current_deadband driver hysteresis (play) + deadband with a rounded knee    play + sharp deadband
    sensor_lag       second-order sensor (natural frequency, damping)          first-order lag + delay
    seal_friction    Stribeck seal friction with a lagged friction state       Coulomb, direction state
    sensor_resonance the transducer on a stub line: a lightly damped            (none: rig-only physics)
                     Helmholtz resonance, 30-50 Hz, damping ratio 0.04-0.12
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["TruthEffect", "TRUTH_EFFECTS", "NE", "CODES", "N_EXTRA", "OUT_OF_CATALOGUE"]

NE = 8
NONE, DEAD, COIL, SPOOL, LEAK, SUPPLY, LINE, AIR, DEADBAND, SENSOR, SEAL, RESONANCE = range(12)
CODES = {"none": NONE, "dead_time": DEAD, "coil_dynamics": COIL, "spool_friction": SPOOL, "leakage": LEAK,
         "supply_sag": SUPPLY, "line_dynamics": LINE, "entrained_air": AIR, "current_deadband": DEADBAND,
         "sensor_lag": SENSOR, "seal_friction": SEAL, "sensor_resonance": RESONANCE}
# rig-only physics, in no catalogue of the diagnosis (the benchmark's out-of-catalogue kind)
OUT_OF_CATALOGUE = ("sensor_resonance",)
# extra ODE states each form adds to the six nominal ones
N_EXTRA = {NONE: 0, DEAD: 0, COIL: 2, SPOOL: 0, LEAK: 0, SUPPLY: 1, LINE: 4, AIR: 1, DEADBAND: 0, SENSOR: 2, SEAL: 1,
           RESONANCE: 2}

RHO = 850.0
MU = 0.02          # Pa s, ATF around 60 C
P_ATM = 1.01325e5


@dataclass(frozen=True)
class TruthEffect:
    id: str
    form: str
    draw: Callable[[np.random.Generator, float], dict[str, float]]   # (rng, k_a) -> physical parameters
    pack: Callable[[dict[str, float]], np.ndarray]
    equivalent: Callable[[dict[str, float]], dict[str, float]]


def _u(rng: np.random.Generator, lo: float, hi: float) -> float:
    return float(rng.uniform(lo, hi))


def _vec(*vals: float) -> np.ndarray:
    e = np.zeros(NE)
    e[:len(vals)] = vals
    return e


# ---- dead time ------------------------------------------------------------------------------
def _draw_dead(rng, _ka):
    return {"delay_s": _u(rng, 0.004, 0.015), "jitter_s": _u(rng, 0.0002, 0.0006)}


# ---- coil -------------------------------------------------------------------------------------
def _draw_coil(rng, _ka):
    L0 = _u(rng, 0.02, 0.05)
    R = _u(rng, 4.0, 6.0)
    tau_cl = _u(rng, 0.004, 0.012)        # closed current-loop time constant L0 / K_p
    kp = L0 / tau_cl
    return {"L0_H": L0, "R_ohm": R, "Kp_V_per_A": kp, "Ki_V_per_As": kp * R / L0, "V_bat_V": _u(rng, 12.0, 14.0),
            "tau_loop_s": tau_cl}


def _pack_coil(d):
    return _vec(d["L0_H"], d["R_ohm"], d["Kp_V_per_A"], d["Ki_V_per_As"], d["V_bat_V"])


# ---- spool friction -------------------------------------------------------------------------
def _draw_spool(rng, _ka):
    fc = _u(rng, 0.08, 0.25)
    return {"F_coulomb_N": fc, "F_static_N": fc * _u(rng, 1.2, 1.6), "v_stribeck_mps": _u(rng, 0.002, 0.005),
            "c_extra_Nspm": _u(rng, 0.0, 1.0), "v_eps_mps": 2e-4}


def _pack_spool(d):
    return _vec(d["F_coulomb_N"], d["F_static_N"], d["v_stribeck_mps"], d["c_extra_Nspm"], d["v_eps_mps"])


# ---- leakage ----------------------------------------------------------------------------------
def _draw_leak(rng, _ka):
    return {"G_laminar": _u(rng, 0.5e-12, 3.0e-12), "A_orifice_m2": _u(rng, 0.6e-7, 2.0e-7)}


def _eq_leak(d):
    q5 = d["G_laminar"] * 5e5 + 0.7 * d["A_orifice_m2"] * math.sqrt(2 * 5e5 / RHO)
    return {"G_leak": q5 / 5e5}


# ---- supply -----------------------------------------------------------------------------------
def _draw_supply(rng, _ka):
    return {"R_droop": _u(rng, 1.5e9, 4.0e9), "Q_pump_max_m3s": _u(rng, 1.2e-4, 2.5e-4),
            "V_gas_m3": _u(rng, 0.8e-5, 2.5e-5), "precharge_frac": _u(rng, 0.5, 0.7), "n_poly": 1.4}


def _pack_supply(d):
    return _vec(d["R_droop"], d["Q_pump_max_m3s"], d["V_gas_m3"], d["precharge_frac"], d["n_poly"])


def _eq_supply(d):
    pabs = 1e6 + P_ATM
    p0 = d["precharge_frac"] * pabs
    c = d["V_gas_m3"] * (p0 / pabs) ** (1 / d["n_poly"]) / (d["n_poly"] * pabs)
    return {"R_sup": d["R_droop"], "tau_sup_s": d["R_droop"] * c}


# ---- line -------------------------------------------------------------------------------------
def _draw_line(rng, _ka):
    length = _u(rng, 0.4, 1.0)
    dia = _u(rng, 0.004, 0.0055)
    area = math.pi * dia * dia / 4
    beta_hose = _u(rng, 3e8, 8e8)
    inert = RHO * length / area
    c_line = area * length / beta_hose
    return {"length_m": length, "diameter_m": dia, "I_total": inert,
            # steady laminar loss x an unsteady-friction / fittings factor
            "R_total": _u(rng, 2.0, 4.0) * 128 * MU * length / (math.pi * dia ** 4),
            "C_valve": 3.0e-6 / 1.0e9, "C_line": c_line,
            "R_turb": _u(rng, 1.0, 3.0) * RHO / (2 * area * area),
            # hose-wall (Kelvin-Voigt) damping of the distributed compliance, ~0.3 of the line impedance
            "R_wall": _u(rng, 0.2, 0.4) * math.sqrt(inert / c_line)}


def _pack_line(d):
    return _vec(d["I_total"], d["R_total"], d["C_valve"], d["C_line"], d["R_turb"], d["R_wall"])


def _eq_line(d):
    return {"I_line": d["I_total"], "R_line": d["R_total"], "C_valve": d["C_valve"] + d["C_line"] / 2}


# ---- entrained air ----------------------------------------------------------------------------
def _draw_air(rng, _ka):
    return {"V_air0_m3": _u(rng, 0.5e-6, 1.5e-6), "n_poly": _u(rng, 1.0, 1.3), "solubility": _u(rng, 0.1, 0.4),
            "tau_dissolve_s": _u(rng, 0.3, 1.5)}


def _pack_air(d):
    return _vec(d["V_air0_m3"], d["n_poly"], d["solubility"], d["tau_dissolve_s"])


# ---- deadband ---------------------------------------------------------------------------------
def _draw_deadband(rng, _ka):
    return {"deadband_A": _u(rng, 0.025, 0.045), "hysteresis_half_A": _u(rng, 0.003, 0.01),
            "knee_A": _u(rng, 0.002, 0.008)}


# ---- sensor -----------------------------------------------------------------------------------
def _draw_sensor(rng, _ka):
    return {"f_n_Hz": _u(rng, 25.0, 60.0), "zeta": _u(rng, 0.55, 0.9)}


def _pack_sensor(d):
    return _vec(2 * math.pi * d["f_n_Hz"], d["zeta"])


def _eq_sensor(d):
    # the second-order sensor's low-frequency group delay 2 zeta / omega_n is the candidate's total latency
    return {"latency_sensor_s": 2 * d["zeta"] / (2 * math.pi * d["f_n_Hz"])}


# ---- sensor stub-line resonance (out of catalogue) ------------------------------------------
def _draw_resonance(rng, _ka):
    return {"f_n_Hz": _u(rng, 30.0, 50.0), "zeta": _u(rng, 0.04, 0.12)}


# ---- seal -------------------------------------------------------------------------------------
def _draw_seal(rng, _ka):
    fc = _u(rng, 12.0, 35.0)
    return {"F_coulomb_N": fc, "F_static_N": fc * _u(rng, 1.2, 1.7), "v_stribeck_mps": _u(rng, 0.005, 0.02),
            "c_visc_Nspm": _u(rng, 0.0, 100.0), "tau_s": _u(rng, 0.001, 0.003), "v_eps_mps": 1e-3}


def _pack_seal(d):
    return _vec(d["F_coulomb_N"], d["F_static_N"], d["v_stribeck_mps"], d["c_visc_Nspm"], d["tau_s"], d["v_eps_mps"])


_EMPTY = lambda d: _vec()  # noqa: E731 - input-side forms need no E vector

TRUTH_EFFECTS: dict[str, TruthEffect] = {
    "dead_time": TruthEffect("dead_time", "CAN-like transport delay with per-message jitter", _draw_dead, _EMPTY,
                             lambda d: {"delay_s": d["delay_s"] + d["jitter_s"] / 2}),
    "coil_dynamics": TruthEffect("coil_dynamics", "magnetic-circuit coil L(x) with back-EMF, PI current loop, "
                                 "voltage saturation (averaged PWM driver)", _draw_coil, _pack_coil,
                                 lambda d: {"tau_coil_s": d["tau_loop_s"]}),
    "spool_friction": TruthEffect("spool_friction", "Stribeck + Coulomb + viscous spool friction", _draw_spool,
                                  _pack_spool, lambda d: {"F_coulomb_N": d["F_coulomb_N"], "v_eps_mps": d["v_eps_mps"]}),
    "leakage": TruthEffect("leakage", "laminar + turbulent orifice leakage to tank", _draw_leak,
                           lambda d: _vec(d["G_laminar"], d["A_orifice_m2"]), _eq_leak),
    "supply_sag": TruthEffect("supply_sag", "regulator droop, pump flow limit and gas accumulator at the valve port",
                              _draw_supply, _pack_supply, _eq_supply),
    "line_dynamics": TruthEffect("line_dynamics", "two-segment line: inertance, distributed compliance "
                                 "with hose-wall damping, laminar + turbulent loss", _draw_line, _pack_line, _eq_line),
    "entrained_air": TruthEffect("entrained_air", "polytropic free air with pressure-driven dissolution", _draw_air,
                                 _pack_air, lambda d: {"V_air": d["V_air0_m3"]}),
    "current_deadband": TruthEffect("current_deadband", "driver hysteresis (play) and a deadband with a rounded "
                                    "knee", _draw_deadband, _EMPTY,
                                    lambda d: {"deadband_A": d["deadband_A"],
                                               "hysteresis_half_A": d["hysteresis_half_A"]}),
    "sensor_lag": TruthEffect("sensor_lag", "second-order pressure sensor", _draw_sensor, _pack_sensor, _eq_sensor),
    "sensor_resonance": TruthEffect("sensor_resonance", "transducer on a stub line: lightly damped Helmholtz "
                                    "resonance (rig-only physics)", _draw_resonance, _pack_sensor, lambda d: {}),
    "seal_friction": TruthEffect("seal_friction", "Stribeck piston-seal friction with a lagged friction state",
                                 _draw_seal, _pack_seal, lambda d: {"F_seal_N": d["F_coulomb_N"]}),
}
