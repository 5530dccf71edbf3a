"""The AMT clutch actuator's parameters (seed 004), in the kernel's parameter-vector order.

Every spec names where its value comes from (docs/plants/amt_actuator.md lists them): "seed 004 eq. N" when the
seed names the quantity (it gives almost no numbers), "chosen" when the value is a physically plausible choice
for a passenger-car hydraulic AMT clutch actuator, with the reasoning in the doc string.
"""

from __future__ import annotations

from ...core.protocol import ParamSpec

__all__ = ["PARAMS", "DISK_SPRING_NODES", "DISK_SPRING_DEFAULT"]

S4 = "seed 004"
CH = "chosen"

#: disk-spring table nodes: F(u_k), u_k = k (s_max - s_free) / 10, k = 1..10 (F(u_0) = 0 at bearing contact)
DISK_SPRING_NODES = 10
#: Almen-Laszlo Belleville curve u [(h - u)(h - u/2) + t^2] with h/t = 2, 0 .. 2 t over the contact travel,
#: scaled to a 1500 N peak (a degressive diaphragm-spring release-force curve, seed 004 §2.2.2)
DISK_SPRING_DEFAULT = (521.2, 915.0, 1195.6, 1377.2, 1473.9, 1499.8, 1469.1, 1396.0, 1294.6, 1179.1)


def _p(name, nominal, unit, doc, source=CH, rng=None, allow_zero=False):
    return ParamSpec(name, nominal, unit, doc, source, rng, allow_zero=allow_zero)


def _pm(nominal: float, rel: float) -> tuple[float, float]:
    return (nominal * (1.0 - rel), nominal * (1.0 + rel))


PARAMS = (
    # fluid and orifices
    _p("rho", 850.0, "kg/m^3", "hydraulic oil density", f"{S4} eq. 6 (rho; value chosen)"),
    _p(
        "K_oil",
        5.0e8,
        "Pa",
        "effective bulk modulus of cylinder + feed hose (hose compliance included)",
        f"{S4} eq. 10 (K; value chosen)",
        _pm(5.0e8, 0.3),
    ),
    _p("beta_sen", 1.2e9, "Pa", "bulk modulus in the valve's sensing chamber (rigid bore)"),
    _p(
        "C_d",
        0.70,
        "1",
        "discharge coefficient of the metering edges",
        f"{S4} eq. 6 (gamma; value chosen)",
        _pm(0.70, 0.1),
    ),
    _p("dp_tr", 1.0e4, "Pa", "laminar/turbulent transition of the orifice law (finite slope at dp = 0)"),
    # coil and magnet
    _p("tau_i", 2.0e-3, "s", "current-controlled driver: closed-loop lag of the coil current"),
    _p(
        "c_mag",
        9.0,
        "N/A",
        "converter constant c of the magnetic force",
        f"{S4} eq. 2 (c; value chosen)",
        _pm(9.0, 0.1),
    ),
    _p(
        "dL_dx",
        0.4,
        "H/m",
        "inductance gradient (reluctance force 1/2 i^2 dL/dx; small: flat proportional solenoid)",
        f"{S4} eq. 2 (dL/dx; value chosen)",
        allow_zero=True,
    ),
    _p(
        "dither_amp",
        0.0,
        "A",
        "dither amplitude on the coil current (0: no dither)",
        f"{S4} §2.1.1 (dither)",
        allow_zero=True,
    ),
    _p("dither_freq", 200.0, "Hz", "dither frequency", f"{S4} §2.1.1 (dither; value chosen)"),
    # plunger
    _p("m_pl", 0.015, "kg", "plunger + armature mass", f"{S4} eq. 2 (m_plunger; value chosen)"),
    _p("k_pl", 3000.0, "N/m", "plunger spring rate", f"{S4} eq. 2 (k; value chosen)"),
    _p(
        "F_spring0",
        6.472,
        "N",
        "spring preload: eq. 1's p_s A_s - p_r A_r at the nominal supply plus the net "
        "closing force c i0 + 1/2 dL/dx i0^2 of the 600 mA threshold (fail-safe: vents the clutch at 0 A)",
        f"{S4} eq. 1 + §3 (600 mA)",
        _pm(6.472, 0.03),
    ),
    _p("A_s", 2.0e-7, "m^2", "effective area of the supply-port chamber", f"{S4} eq. 1 (A_s; value chosen)"),
    _p("A_r", 2.0e-7, "m^2", "effective area of the release-port chamber", f"{S4} eq. 1 (A_r; value chosen)"),
    _p("A_0", 5.0e-7, "m^2", "output-port area on the plunger", f"{S4} eq. 2 (A_0; value chosen)"),
    _p("A_sl", 1.5e-6, "m^2", "sensing-chamber (slider) area", f"{S4} eq. 2 (A_slider; value chosen)"),
    _p("V_sen", 2.0e-7, "m^3", "sensing-chamber volume"),
    _p("G_sen", 2.0e-14, "m^3/(s Pa)", "laminar damping orifice output port -> sensing chamber"),
    _p("w_pl", 4.0e-3, "m", "metering-area gradient (2 mm^2 open at 0.5 mm)"),
    _p("x_ov", 5.0e-6, "m", "positive overlap of each metering edge (both closed within |x| < x_ov)"),
    _p("x_eps", 1.0e-6, "m", "edge rounding: smooth metering areas (and the middle-position leakage)"),
    _p("x_pl_max", 4.0e-4, "m", "plunger stops at +/- x_pl_max"),
    _p("K_stop_pl", 1.0e6, "N/m", "plunger stop stiffness"),
    _p("D_stop_pl", 50.0, "N s/m", "plunger stop damping"),
    # plunger friction (LuGre: Coulomb + viscous + Stribeck with presliding stick)
    _p(
        "F_c_pl",
        0.12,
        "N",
        "plunger Coulomb friction",
        f"{S4} eq. 2 (F_coulomb; value chosen)",
        (0.06, 0.2),
        allow_zero=True,
    ),
    _p(
        "F_s_pl",
        0.20,
        "N",
        "plunger static (breakaway) friction; 0 switches the plunger friction off",
        f"{S4} eq. 2 (F_stribeck; value chosen)",
        allow_zero=True,
    ),
    _p("v_s_pl", 2.0e-3, "m/s", "Stribeck velocity of the plunger", f"{S4} eq. 2 (F_stribeck; value chosen)"),
    _p("b_pl", 1.0, "N s/m", "viscous plunger friction", f"{S4} eq. 2 (F_prop; value chosen)"),
    _p("sigma0_pl", 2.0e5, "N/m", "bristle (presliding) stiffness: F_s / sigma0 = 1 um stick band"),
    _p("sigma1_pl", 30.0, "N s/m", "bristle damping"),
    _p(
        "v_reg",
        1.0e-7,
        "m/s",
        "regularisation of |v| in the bristle law (the stuck plunger relaxes over ~ F_s / (sigma0 v_reg) = 10 s)",
    ),
    # clutch cylinder and piston
    _p("A_p", 4.909e-4, "m^2", "clutch-cylinder piston area (25 mm bore)", f"{S4} eq. 9 (A_piston; value chosen)"),
    _p(
        "m_p",
        1.0,
        "kg",
        "piston + release bearing + fork, reflected to the piston",
        f"{S4} eq. 9 (m_piston; value chosen)",
    ),
    _p(
        "F_c_p",
        25.0,
        "N",
        "piston seal Coulomb friction",
        f"{S4} eq. 9 (F_friction; value chosen)",
        (15.0, 35.0),
        allow_zero=True,
    ),
    _p(
        "F_s_p", 40.0, "N", "piston seal static friction (Stribeck peak)", f"{S4} eq. 9 (value chosen)", allow_zero=True
    ),
    _p("v_s_p", 5.0e-3, "m/s", "piston Stribeck velocity"),
    _p(
        "b_p",
        3000.0,
        "N s/m",
        "piston viscous friction + feed-hose flow losses reflected to the piston "
        "(damps the 0.6 kHz oil-column mode to zeta ~ 0.4)",
    ),
    _p("v_eps_p", 1.0e-3, "m/s", "piston stick band (tanh regularisation of the friction direction)"),
    _p("s_max", 1.2e-2, "m", "piston stroke to the end stop"),
    _p("K_stop_p", 1.0e7, "N/m", "piston stop stiffness"),
    _p("D_stop_p", 4.0e3, "N s/m", "piston stop damping"),
    _p("s_eps", 2.0e-6, "m", "piston stop smoothing"),
    _p(
        "V_0",
        8.0e-6,
        "m^3",
        "offset volume of the hydraulic feed line",
        f"{S4} eq. 10 (V_0; value chosen)",
        _pm(8.0e-6, 0.25),
    ),
    # clutch counterforce F(s) (seed eq. 9): return spring + disk-spring table over the contact travel
    _p("F_ret0", 50.0, "N", "release-bearing preload spring at s = 0 (keeps the bearing on the fingers' side)"),
    _p("k_ret", 2000.0, "N/m", "release-bearing preload spring rate"),
    _p("s_free", 2.0e-3, "m", "free travel to bearing contact with the disk-spring fingers"),
    *(
        _p(
            f"F_ds_{k:02d}",
            v,
            "N",
            f"disk-spring counterforce at u = {k}/10 of the contact travel",
            f"{S4} §2.2.2 (LUT; Almen-Laszlo shape)",
        )
        for k, v in enumerate(DISK_SPRING_DEFAULT, start=1)
    ),
    _p("F_ds_scale", 1.0, "1", "scale of the disk-spring table (wear, spring tolerance)", CH, (0.85, 1.15)),
    # supply
    _p("p_tank", 0.0, "Pa", "release-port (tank) pressure, gauge", f"{S4} eq. 1 (P_r)", allow_zero=True),
    _p(
        "p_s_nominal",
        5.0e6,
        "Pa",
        "supply (accumulator) pressure when a log carries no p_supply column",
        f"{S4} eq. 1 (P_s; value chosen)",
    ),
)
