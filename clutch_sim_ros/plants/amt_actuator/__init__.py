"""`amt_actuator`: seed 004's AMT clutch actuator — a pressure control valve (plunger, magnetic force, sensing
chamber, LuGre friction, optional dither) feeding the dry clutch's release cylinder (piston, seal friction, the
disk spring's counterforce F(s) as a table, pressure build-up with the feed line's offset volume).

The equations live in `kernel.py`, the parameters in `params.py`; docs/plants/amt_actuator.md describes both.
"""

from __future__ import annotations

from typing import Callable, ClassVar, Mapping

import numpy as np

from ...core.protocol import HookSpec, PlantKernel, PlantModel, Signal, StateSpec
from .params import PARAMS
from .profiles import PROFILES

__all__ = ["AmtActuator", "PHASES", "label_phases", "static_threshold", "static_slope", "plot_traces"]

PHASES = ("rest", "fill", "engagement", "hold", "release")
REST, FILL, ENGAGEMENT, HOLD, RELEASE = range(len(PHASES))
CURRENT_OFF = 0.05  # A: at or below it the command counts as off
RATE_HOLD = 2.0e5  # Pa/s: below it the cylinder pressure counts as settled
SPEED_HOLD = 2.0e-3  # m/s: below it the piston counts as at rest


def static_slope(params: Mapping[str, float]) -> float:
    """K = c / (A_0 + A_slider) [Pa/A]: the slope of seed eq. 5 from eq. 4 (without the small dL/dx term)."""
    return float(params["c_mag"]) / (float(params["A_0"]) + float(params["A_sl"]))


def static_threshold(params: Mapping[str, float], p_supply: float | None = None) -> float:
    """i0 [A] where F_mag(i0) equals the net preload F_spring0 - p_s A_s + p_r A_r (seed eqs. 1-5)."""
    ps = float(params["p_s_nominal"] if p_supply is None else p_supply)
    net = float(params["F_spring0"]) - ps * float(params["A_s"]) + float(params["p_tank"]) * float(params["A_r"])
    a, c = 0.5 * float(params["dL_dx"]), float(params["c_mag"])
    return (-c + np.sqrt(c * c + 4.0 * a * net)) / (2.0 * a) if a > 0.0 else net / c


def label_phases(t, current, p_cyl, x_piston, params) -> np.ndarray:
    """Phase index (into PHASES) per sample from the command, the cylinder pressure and the piston travel.

    Without the piston travel (the diagnosis judges the pressure alone) the free travel is where the pressure
    stays below what the release-bearing preload spring needs, F_ret0 / A_p.
    """
    t = np.asarray(t, dtype=np.float64)
    cur = np.asarray(current, dtype=np.float64)
    p = np.asarray(p_cyl, dtype=np.float64)
    dp = np.gradient(p, t)
    if x_piston is None:
        vs = np.zeros(t.size)
        free = p < float(params["F_ret0"]) / float(params["A_p"])
    else:
        vs = np.gradient(np.asarray(x_piston, dtype=np.float64), t)
        free = np.asarray(x_piston) < float(params["s_free"])
    dcur = np.diff(cur, prepend=cur[0])
    direction = np.zeros(cur.size)
    last = 0.0
    for k in range(cur.size):  # direction of the most recent command change
        last = 1.0 if dcur[k] > 1e-6 else (-1.0 if dcur[k] < -1e-6 else last)
        direction[k] = last
    on = cur > CURRENT_OFF
    moving = (np.abs(dp) >= RATE_HOLD) | (np.abs(vs) >= SPEED_HOLD)
    lab = np.full(t.size, HOLD, dtype=np.int64)
    lab[on & free & (direction > 0)] = FILL
    lab[on & ~free & moving & (direction > 0)] = ENGAGEMENT
    lab[moving & (direction < 0)] = RELEASE
    lab[~on & ~moving] = REST
    return lab


class AmtActuator(PlantModel):
    specialise = True  # bundled plant: the integrator compiled with its functions bound (core/specialise.py)
    # the fixed 1 ms step smears the plunger's stick-slip (the 581 Hz bristle mode in presliding): the local-
    # error test refines the steps while it lasts (bench/amt_speed.py: p_cyl NRMSE 0.84 % -> 0.14 %)
    solver_defaults = {"local_error_tol": 1000.0}
    id = "amt_actuator"
    title = "AMT clutch actuator: pressure control valve + clutch release cylinder"
    seed = "seed 004 (Modelica AMT model, §2.1.1 and §2.2)"
    params = PARAMS
    states = (
        StateSpec("i_f", "A", 1e-6, "coil current"),
        StateSpec("x_pl", "m", 1e-9, "plunger position (+: towards the supply edge)"),
        StateSpec("v_pl", "m/s", 1e-6, "plunger velocity"),
        StateSpec("z_pl", "m", 1e-10, "plunger friction bristle deflection (LuGre)"),
        StateSpec("p_sen", "Pa", 1.0, "sensing-chamber pressure"),
        StateSpec("p_cyl", "Pa", 1.0, "cylinder pressure (output port + feed line + cylinder)"),
        StateSpec("s", "m", 1e-9, "piston position"),
        StateSpec("v_p", "m/s", 1e-6, "piston velocity"),
    )
    inputs = (
        Signal("current_cmd", "A", "pressure control valve current command", role="command"),
        Signal("p_supply", "Pa", "supply (accumulator) pressure", role="condition", default_param="p_s_nominal"),
    )
    outputs = (  # order = kernel OUT_*
        Signal("p_cyl", "Pa", "clutch-cylinder pressure", measured=True),
        Signal("x_piston", "m", "clutch-cylinder piston position", measured=True),
        Signal("q_valve", "m^3/s", "valve flow into the cylinder (supply edge - release edge)"),
        Signal("x_plunger", "m", "valve plunger position"),
        Signal("v_plunger", "m/s", "valve plunger velocity"),
        Signal("p_sense", "Pa", "sensing-chamber pressure"),
        Signal("current", "A", "coil current (driver output, without dither)"),
        Signal("F_friction", "N", "plunger friction force (LuGre; the F_coulomb hook not included)"),
        Signal("v_piston", "m/s", "piston velocity"),
        Signal("F_counter", "N", "clutch counterforce F(s) on the piston (seed eq. 9)"),
        Signal("p_supply", "Pa", "supply pressure at the valve"),
    )
    sim_columns: ClassVar[tuple[str, ...]] = (
        "p_cyl",
        "x_piston",
        "q_valve",
        "x_plunger",
        "p_sense",
        "current",
        "F_counter",
    )
    hooks = (
        HookSpec("F_coulomb", "N", "extra Coulomb plunger friction, F = F_c tanh(v / v_eps)"),
        HookSpec("v_eps", "m/s", "smoothing velocity of the extra friction (1e-3 when zero)"),
        HookSpec("G_leak", "m^3/(s Pa)", "laminar leakage cylinder -> tank"),
    )
    phases = PHASES
    envelope = {"x_pl": (-8e-3, 8e-3), "p_cyl": (-1e9, 1e9), "p_sen": (-1e9, 1e9), "s": (-6e-3, 1.8e-2)}
    namespace = "amt"
    profiles: ClassVar[Mapping[str, Callable[..., tuple[np.ndarray, dict[str, np.ndarray]]]]] = PROFILES
    derived: ClassVar[Mapping[str, Callable[[Mapping[str, float]], float]]] = {
        "i0": static_threshold,
        "K_static": static_slope,
    }

    def _load_kernel(self) -> PlantKernel:
        from . import kernel as K

        return PlantKernel(K.NX, K.NOUT, K.ND, K.NWS, K.derive, K.rhs, K.outputs, K.scales, K.active, K.rest, K.check)

    def validate(self, values: Mapping[str, float]) -> str:
        if values["F_s_pl"] > 0.0 and values["F_s_pl"] < values["F_c_pl"]:
            return f"F_s_pl must be 0 (no plunger friction) or >= F_c_pl, got {values['F_s_pl']} < {values['F_c_pl']}"
        if values["F_s_p"] < values["F_c_p"]:
            return f"F_s_p must be >= F_c_p, got {values['F_s_p']} < {values['F_c_p']}"
        if values["s_free"] >= values["s_max"]:
            return f"s_free must be below s_max, got {values['s_free']} >= {values['s_max']}"
        if values["A_sl"] * values["x_pl_max"] >= values["V_sen"]:
            return "V_sen must exceed A_sl x_pl_max (the sensing chamber never empties)"
        return ""

    def label_phases(self, t, inputs, outputs, params):
        return label_phases(t, inputs["current_cmd"], outputs["p_cyl"], outputs.get("x_piston"), params)


def plot_traces(
    t, inputs: Mapping[str, np.ndarray], outputs: Mapping[str, np.ndarray], path: str, title: str = "amt_actuator"
) -> None:
    """Current, cylinder pressure, piston travel and valve flow over time, into an image file."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(4, 1, sharex=True, figsize=(8, 8))
    ax[0].plot(t, inputs["current_cmd"], label="current_cmd")
    if "current" in outputs:
        ax[0].plot(t, outputs["current"], "--", label="coil current")
    ax[0].set_ylabel("current [A]")
    ax[0].legend(loc="upper right")
    ax[1].plot(t, np.asarray(outputs["p_cyl"]) / 1e5)
    ax[1].set_ylabel("p_cyl [bar]")
    ax[2].plot(t, np.asarray(outputs["x_piston"]) * 1e3)
    ax[2].set_ylabel("x_piston [mm]")
    ax[3].plot(t, np.asarray(outputs["q_valve"]) * 6e4)
    ax[3].set_ylabel("q_valve [l/min]")
    ax[3].set_xlabel("time [s]")
    ax[0].set_title(title)
    for a in ax:
        a.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
