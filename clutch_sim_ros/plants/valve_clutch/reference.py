"""Reference solution: scipy's Radau on the plant reference's six equations, exactly as written (§3).

The sixth state is p_r itself (dp_r/dt = Q_in / C_cl(p_r)); the right-hand side and its Jacobian come
from the same compiled kernel as the fast path (`kernel.rhs_pressure_form`), so the two differ only in
the integration scheme. Integration restarts at the command's break points (§3, "Integration"), and the
initial state is the 30 s constant-input integration from the rest state of §3.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ...core.plant import Inputs, Plant
from ...errors import SimulationError
from . import kernel as K

__all__ = ["reference_simulate", "reference_initial_state"]


def _fun_jac(plant: Plant, inputs: Inputs):
    P, aug = plant.P, plant.aug
    t_s, u_s, ps_s = inputs.t, inputs.current, inputs.supply
    f6 = np.zeros(6)
    J6 = np.zeros((6, 6))

    def u_at(t: float) -> tuple[float, float]:
        return float(np.interp(t, t_s, u_s)), float(np.interp(t, t_s, ps_s))

    def fun(t, z):
        u, ps = u_at(t)
        K.rhs_pressure_form(P, aug, z, u, ps, f6, J6)
        return f6.copy()

    def jac(t, z):
        u, ps = u_at(t)
        K.rhs_pressure_form(P, aug, z, u, ps, f6, J6)
        return J6.copy()

    return fun, jac


def _atol(n: int = 6) -> np.ndarray:
    return np.array([1e-6, 1e-9, 1e-6, 1.0, 1.0, 1.0])[:n]


def reference_initial_state(plant: Plant, current: float, supply: float, rtol: float = 1e-9) -> np.ndarray:
    """§3 initial condition: 30 s at constant input from i_f = 0, x = -x_max - F_0/K_stop, v = 0, p = 0."""
    P = plant.P
    z0 = np.array([0.0, -P[K.X_MAX] - P[K.F_0] / P[K.K_STOP], 0.0, 0.0, 0.0, 0.0])
    inp = Inputs.make([0.0, 30.0], [current, current], [supply, supply])
    fun, jac = _fun_jac(plant, inp)
    sol = solve_ivp(fun, (0.0, 30.0), z0, method="Radau", jac=jac, rtol=rtol, atol=_atol())
    if not sol.success:
        raise SimulationError(f"reference equilibrium failed: {sol.message}")
    return sol.y[:, -1]


def reference_simulate(
    plant: Plant, inputs: Inputs, rtol: float = 1e-9, method: str = "Radau"
) -> dict[str, np.ndarray]:
    """Tight-tolerance solution at the inputs' time stamps; returns {'p_clutch', 'x_spool', 'nfev', ...}."""
    if plant.aug[[K.AUG_I_LINE, K.AUG_R_SUP, K.AUG_F_SEAL]].any():
        raise ValueError("the reference solver covers the six-state plant only (no line/supply/seal hooks)")
    t = inputs.t
    z = reference_initial_state(plant, float(inputs.current[0]), float(inputs.supply[0]), rtol)
    fun, jac = _fun_jac(plant, inputs)
    # break points: where the piecewise-linear command (or supply) changes slope
    d2 = np.abs(np.diff(inputs.current, 2)) + np.abs(np.diff(inputs.supply, 2)) / 1e6
    brk = np.concatenate(([0], np.nonzero(d2 > 1e-12)[0] + 1, [t.size - 1]))
    brk = np.unique(brk)
    p = np.empty(t.size)
    x = np.empty(t.size)
    p[0], x[0] = z[5], z[1]
    nfev = 0
    for a, b in zip(brk[:-1], brk[1:]):
        sol = solve_ivp(
            fun,
            (t[a], t[b]),
            z,
            method=method,
            jac=jac,
            rtol=rtol,
            atol=_atol(),
            t_eval=t[a : b + 1],
            dense_output=False,
        )
        if not sol.success:
            raise SimulationError(f"reference solver failed between t = {t[a]:.4f} and {t[b]:.4f} s: {sol.message}")
        p[a : b + 1] = sol.y[5]
        x[a : b + 1] = sol.y[1]
        z = sol.y[:, -1]
        nfev += sol.nfev
    return {"t": t, "p_clutch": p, "x_spool": x, "nfev": np.array(nfev)}
