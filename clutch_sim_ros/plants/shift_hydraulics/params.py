"""The shift_hydraulics parameters, one by one with their source (docs/plants/shift_hydraulics.md explains
the choices). Order = the kernel's parameter vector: the shared ones, then one block per clutch."""

from __future__ import annotations

import math

from ...core.protocol import ParamSpec
from . import kernel as K

PSI = 6894.757293168  # Pa per psi
S002 = "seed 002"
CHOSEN = "chosen (docs/plants/shift_hydraulics.md)"


def _p(name, nominal, unit, doc, source=CHOSEN, rng=None, allow_zero=False, vmax=math.inf):
    return ParamSpec(name, nominal, unit, doc, source, rng, allow_zero=allow_zero, max=vmax)


SHARED = (
    _p("rho", 850.0, "kg/m^3", "ATF density", "typical ATF at 40-80 C"),
    _p("mu", 0.02, "Pa s", "ATF dynamic viscosity (laminar orifice regime)", "typical ATF at ~40 C"),
    _p("beta", 1.4e9, "Pa", "effective bulk modulus of the oil", "typical mineral ATF with little air"),
    _p("delta_lam", 0.2, "1", "laminar orifice factor delta", f"{S002} eq. 48 (Merritt, round orifice)"),
    _p("eps_lift", 5e-6, "m", "metering-edge smoothing; leak gap eps/2 at zero lift", CHOSEN),
    _p("K_stop", 1e6, "N/m", "stop stiffness of the valve spools and the plunger", CHOSEN),
    _p("D_stop", 20.0, "N s/m", "stop damping of the valve spools and the plunger", CHOSEN),
    _p("eps_stop", 1e-6, "m", "stop contact smoothing", CHOSEN),
    _p("pwm_freq", 50.0, "Hz", "PWM carrier frequency of the solenoid drivers", "INVECS-II duty solenoids (~50 Hz)"),
    _p(
        "pwm_switched",
        0.0,
        "1",
        "1: switched coil voltage (resolve the carrier: solver.substeps); 0: cycle-averaged",
        CHOSEN,
        allow_zero=True,
        vmax=1.0,
    ),
    _p("V_bat", 12.0, "V", "driver supply voltage", "vehicle battery"),
    _p("R_coil", 3.0, "Ohm", "coil resistance R (eq. 1)", "typical PWM transmission solenoid"),
    _p("N_coil", 150.0, "1", "coil turns N (eq. 1)", CHOSEN),
    _p("A_pole", 5e-5, "m^2", "air-gap cross section A (eqs. 4-5), 8 mm pole", CHOSEN),
    _p("g_res", 5e-4, "m", "residual (non-magnetic) gap when pulled in; 1.5 T at the pulled-in flux", CHOSEN),
    _p("x_sol_max", 3e-4, "m", "plunger stroke x_solp,max (eq. 2)", CHOSEN),
    _p("m_sol", 5e-3, "kg", "plunger mass m_solp (eq. 7)", CHOSEN),
    _p("B_sol", 2.0, "N s/m", "plunger damping B_solp (eq. 7)", CHOSEN),
    _p("K_sol", 1e4, "N/m", "inner spring rate K_solp (eq. 7)", CHOSEN),
    _p("F_sol0", 5.0, "N", "inner spring preload (holds the exhaust shut at zero current)", CHOSEN),
    _p("d_sol_in", 1.5e-3, "m", "inlet seat diameter (curtain area pi d lift, eq. 8)", CHOSEN),
    _p("d_sol_ex", 1.5e-3, "m", "exhaust orifice diameter (curtain area pi d lift, eq. 9)", CHOSEN),
    _p("Cd_sol", 0.61, "1", "solenoid orifice discharge coefficient", f"{S002} (sharp edge, not re-tuned)"),
    _p("V_cmd", 1e-6, "m^3", "command chamber + passage volume", CHOSEN),
    _p("A_cmd", 1.3e-4, "m^2", "control-valve command-chamber area", CHOSEN),
    _p("A_fb", 1.0e-4, "m^2", "control-valve feedback area (feeding chamber)", CHOSEN),
    _p("m_pcv", 1e-2, "kg", "control-valve spool mass", CHOSEN),
    _p("K_pcv", 2e3, "N/m", "control-valve spring rate", CHOSEN),
    _p("F_pcv0", 5.0, "N", "control-valve spring preload", CHOSEN),
    _p("w_pcv", 4e-3, "m", "control-valve metering width (notched land)", CHOSEN),
    _p("x_pcv_max", 1e-3, "m", "control-valve spool stops at +/-", CHOSEN),
    _p("V_feed", 5e-6, "m^3", "feeding chamber volume", CHOSEN),
    _p("theta_jet", math.radians(69.0), "rad", "jet angle of the steady flow forces (eqs. 37-38)", "Merritt 69 deg"),
    _p("d_inc", 2e-3, "m", "supply orifice to clutch and accumulator", CHOSEN),
    _p("m_c", 0.5, "kg", "clutch piston mass", CHOSEN),
    _p("K_c", 1e5, "N/m", "clutch return spring rate", CHOSEN),
    _p("F_c0", 300.0, "N", "clutch return spring preload", CHOSEN),
    _p("V_c0", 2e-5, "m^3", "clutch + accumulator node dead volume", CHOSEN),
    _p("K_pack", 5e7, "N/m", "stiffness of the piston stops (plate pack / housing)", CHOSEN),
    _p("D_pack", 2e3, "N s/m", "damping of the piston stops", CHOSEN),
    _p("A_a", 1e-3, "m^2", "accumulator piston area", CHOSEN),
    _p("m_a", 5e-2, "kg", "accumulator piston mass", CHOSEN),
    _p("K_a", 2e4, "N/m", "accumulator spring rate", CHOSEN),
    _p("F_a0", 200.0, "N", "accumulator spring preload (strokes from 2 bar)", CHOSEN),
    _p("x_a_max", 1e-2, "m", "accumulator stroke", CHOSEN),
    _p("D_pump", 1.6e-6, "m^3/rad", "pump displacement (10 cm^3/rev)", CHOSEN),
    _p("C_pump_leak", 5e-11, "m^3/(s Pa)", "pump internal leakage", CHOSEN),
    _p("n_pump_nominal", 2000.0 * math.pi / 30.0, "rad/s", "pump speed when a log carries none (2000 rpm)", CHOSEN),
    _p("V_line", 5e-5, "m^3", "line-pressure main chamber + passages", CHOSEN),
    _p("m_rv", 2e-2, "kg", "regulator spool mass M_rv (eq. 48)", CHOSEN),
    _p(
        "B_rv",
        200.0,
        "N s/m",
        "regulator spool damping B_rv (eq. 48): damps the line-pressure loop (Routh)",
        f"{S002} tuned; value chosen",
    ),
    _p("K_rv", 1e4, "N/m", "regulator spring rate K_rv (eq. 48)", CHOSEN),
    _p("F_rv_ini", 145.0, "N", "regulator spring preload F_srv,ini (eq. 48): 150 psi set point", f"{S002} 150 psi"),
    _p("dA_B", 1e-4, "m^2", "B-chamber land area difference (eq. 45): 90 psi in 3rd/4th", f"{S002} 90 psi"),
    _p("dA_C", 1e-4, "m^2", "C-chamber land area difference (eq. 46)", CHOSEN),
    _p("dA_D", 5e-5, "m^2", "D-chamber land area difference (eq. 47)", CHOSEN),
    _p("w_ex1", 2e-2, "m", "exhaust port 1 width", CHOSEN),
    _p("x_ex1", 5e-4, "m", "exhaust port 1 overlap", CHOSEN),
    _p("w_ex2", 1e-2, "m", "exhaust port 2 width", CHOSEN),
    _p("x_ex2", 2e-3, "m", "exhaust port 2 overlap", CHOSEN),
    _p("C_ex1", 0.61, "1", "discharge coefficient C_Ex1", f"{S002} tuned; sharp-edge value"),
    _p("C_ex2", 0.61, "1", "discharge coefficient C_Ex2", f"{S002} tuned; sharp-edge value"),
    _p("x_rv_max", 5e-3, "m", "regulator spool stroke", CHOSEN),
    _p("V_B", 2e-6, "m^3", "B chamber volume (eq. 44)", CHOSEN),
    _p("d_B", 1e-3, "m", "orifice at the B-chamber entrance (A_OD,B)", CHOSEN),
    _p("C_rvB", 0.61, "1", "discharge coefficient C_rv,B", f"{S002} tuned; sharp-edge value"),
    _p("A_sw_OD", 1e-5, "m^2", "switch-valve area, OD side (eq. 42)", CHOSEN),
    _p("A_sw_line", 4e-6, "m^2", "switch-valve area, line side (eq. 42): opens at 40 % of line", CHOSEN),
    _p(
        "A_sw_B",
        0.0,
        "m^2",
        "switch-valve holding land fed by the B chamber (latch; 0 = none)",
        CHOSEN,
        allow_zero=True,
    ),
    _p("dp_sw", 2e4, "Pa", "smoothing width of the switch valve", CHOSEN),
    _p(
        "solenoid_model",
        1.0,
        "1",
        "1: solenoid valve + command-chamber flows (eqs. 1-9); 0: the command pressure follows (1 - duty) p_line "
        "through tau_cmd_lag, or with pwm_switched = 1 p_line / 0 with each pulse (seed 002's first attempt; the "
        "effect solenoid_dynamics restores the model)",
        f"{S002} (validation without / with solenoid dynamics)",
        allow_zero=True,
        vmax=1.0,
    ),
    _p(
        "tau_cmd_lag",
        0.01,
        "s",
        "command-pressure lag when solenoid_model = 0: half a PWM period (a cycle mean of the switched pressure)",
        CHOSEN,
    ),
)

# per clutch: piston area and stroke chosen (brakes LR/2ND larger); damping and discharge coefficients from
# seed 002 Table 3 (2ND clutch, with solenoid dynamics), the same for the other clutches ("similar results")
_AREA = {"LR": 6e-3, "2ND": 5e-3, "UD": 4e-3, "OD": 4e-3}
_STROKE = {"LR": 1.5e-3, "2ND": 1.2e-3, "UD": 1.5e-3, "OD": 1.5e-3}


def _clutch_params(c: str) -> tuple[ParamSpec, ...]:
    t3 = f"{S002} Table 3 (2ND)"
    return (
        _p(f"A_c_{c}", _AREA[c], "m^2", f"{c} clutch piston area", CHOSEN),
        _p(f"x_c_max_{c}", _STROKE[c], "m", f"{c} clutch piston stroke to plate contact", CHOSEN),
        _p(f"B_c_{c}", 8e3, "N s/m", f"{c} clutch damping Bc (Table 3: 8 x 10^3)", t3, (2e3, 3e4)),
        _p(f"B_a_{c}", 89.0, "N s/m", f"{c} accumulator damping Ba (Table 3: 0.089 x 10^3)", t3, (20.0, 400.0)),
        _p(f"Cd_inc_{c}", 0.7, "1", f"{c} discharge coefficient into clutch/accumulator", t3, (0.5, 0.85)),
        _p(f"Cd_inf_{c}", 0.61, "1", f"{c} discharge coefficient into the control valve", t3, (0.5, 0.85)),
        _p(f"Cd_exf_{c}", 0.61, "1", f"{c} discharge coefficient of the control-valve exhaust", t3, (0.15, 0.85)),
        _p(f"B_pcv_{c}", 0.015, "N s/m", f"{c} control-valve spool friction Bpcv", t3, (0.01, 5.0)),
    )


PARAMS: tuple[ParamSpec, ...] = SHARED + tuple(p for c in K.CLUTCHES for p in _clutch_params(c))
assert tuple(p.name for p in SHARED) == K.SHARED_NAMES
assert all(p.name.rsplit("_", 1)[0] == n for c in K.CLUTCHES for p, n in zip(_clutch_params(c), K.CLUTCH_NAMES))
assert len(PARAMS) == K.NPARAM
