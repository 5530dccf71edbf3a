"""Reference solutions: scipy's stiff solvers on a plant's own compiled right-hand side and Jacobian.

The same equations as the fast path (the plant's `kernel.rhs`), a different integration scheme: `solve_ivp`
(Radau by default) at a tight tolerance, restarted at the inputs' break points (where the piecewise-linear
inputs change slope), from the steady state of the first input. A plant may supply its own reference form
(`PlantModel.reference_simulate`, e.g. the wet clutch integrates the plant reference's pressure form).

    ref = reference_simulate(Plant(config), inputs, rtol=1e-9)     # {'t', <output>: array, ..., 'nfev'}
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import SimulationError
from . import integrator as I
from .plant import Inputs, Plant

__all__ = ["reference_simulate", "generic_reference"]


def reference_simulate(
    plant: Plant, inputs: Inputs, rtol: float = 1e-9, method: str = "Radau"
) -> dict[str, np.ndarray]:
    """Tight-tolerance solution at the inputs' time stamps; outputs by name plus 'nfev'."""
    own = getattr(plant.model, "reference_simulate", None)
    if own is not None:
        return own(plant, inputs, rtol=rtol, method=method)
    return generic_reference(plant, inputs, rtol=rtol, method=method)


def generic_reference(
    plant: Plant, inputs: Inputs, rtol: float = 1e-9, method: str = "Radau", atol_scale: float = 1.0
) -> dict[str, np.ndarray]:
    """solve_ivp on the plant's kernel (active states only; absolute tolerances from the state specs)."""
    k = plant.kernel
    t = inputs.t
    U = plant.effective_inputs(t, inputs.matrix(plant.model, plant.config.params))
    D = np.zeros(max(k.nd, 1))
    ws = np.zeros(max(k.nws, 1))
    act = np.zeros(k.nx, dtype=np.int64)
    na = plant.entries.derive_eval(plant.fns, plant.P, plant.aug, D, ws, act)
    act = act[:na]
    y_full = plant.steady_state(U[0])
    f = np.zeros(max(k.nx, I.MIN_STACK))
    J = np.zeros((max(k.nx, I.MIN_STACK),) * 2)
    atol = np.array([plant.model.states[i].atol for i in act]) * atol_scale
    nin = U.shape[1]
    u_buf = np.zeros(nin)

    def u_at(tt: float) -> np.ndarray:
        for j in range(nin):
            u_buf[j] = np.interp(tt, t, U[:, j])
        return u_buf

    def full(z: np.ndarray) -> np.ndarray:
        y_full[act] = z
        return y_full

    def fun(tt, z):
        plant.entries.rhs_eval(plant.fns, plant.P, plant.aug, tt, full(z), u_at(tt), f[: k.nx], J, D, ws)
        return f[act].copy()

    def jac(tt, z):
        plant.entries.rhs_eval(plant.fns, plant.P, plant.aug, tt, full(z), u_at(tt), f[: k.nx], J, D, ws)
        return J[np.ix_(act, act)].copy()

    out = np.zeros((k.nout, t.size))
    z = y_full[act].copy()
    plant.entries.outputs_eval(plant.fns, plant.P, plant.aug, t[0], full(z), U[0], out, 0, D, ws)
    d2 = np.sum(np.abs(np.diff(U, 2, axis=0)) / (np.max(np.abs(U), axis=0) + 1e-300), axis=1)
    brk = np.unique(np.concatenate(([0], np.nonzero(d2 > 1e-12)[0] + 1, [t.size - 1])))
    nfev = 0
    for a, b in zip(brk[:-1], brk[1:]):
        sol = solve_ivp(fun, (t[a], t[b]), z, method=method, jac=jac, rtol=rtol, atol=atol, t_eval=t[a : b + 1])
        if not sol.success:
            raise SimulationError(f"reference solver failed between t = {t[a]:.4f} and {t[b]:.4f} s: {sol.message}")
        for c, kk in enumerate(range(a, b + 1)):
            plant.entries.outputs_eval(plant.fns, plant.P, plant.aug, t[kk], full(sol.y[:, c]), U[kk], out, kk, D, ws)
        z = sol.y[:, -1]
        nfev += sol.nfev
    res: dict[str, np.ndarray] = {"t": t, "nfev": np.array(nfev)}
    for j, sig in enumerate(plant.model.outputs):
        res[sig.name] = plant.sense(sig, t, out[j]) if sig.measured else out[j]
    return res
