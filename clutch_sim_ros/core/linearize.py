"""Linearisation of any plant at the steady state of constant inputs: A, B, C, D, poles, break frequencies.

    lin = linearize_plant(Plant(config), {"current_cmd": 0.6})
    lin.A, lin.B, lin.C, lin.D, lin.eigenvalues

A is the plant's analytic Jacobian on its active states at the equilibrium; B, C and D are central finite
differences of the right-hand side and of the outputs with respect to the inputs and states (the plant's
outputs may be algebraic in the states, e.g. the wet clutch's pressure inversion). The wet clutch has a richer
form with its charging and discharging B matrices (plants/valve_clutch/linearize.py, seed 001).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from . import integrator as I
from .plant import Plant

__all__ = ["PlantLinearModel", "linearize_plant", "format_plant_report"]


@dataclass
class PlantLinearModel:
    plant: str
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    u0: np.ndarray
    x0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    @property
    def eigenvalues(self) -> np.ndarray:
        ev = np.linalg.eigvals(self.A)
        return ev[np.argsort(-np.abs(ev))]

    def to_dict(self) -> dict[str, Any]:
        ev = self.eigenvalues
        return {
            "plant": self.plant,
            "states": list(self.states),
            "inputs": list(self.inputs),
            "outputs": list(self.outputs),
            "u0": self.u0.tolist(),
            "x0": self.x0.tolist(),
            "A": self.A.tolist(),
            "B": self.B.tolist(),
            "C": self.C.tolist(),
            "D": self.D.tolist(),
            "eigenvalues": [[float(e.real), float(e.imag)] for e in ev],
            "break_frequencies_rad_s": [float(abs(e)) for e in ev],
        }


def linearize_plant(plant: Plant, u: Mapping[str, float] | Sequence[float]) -> PlantLinearModel:
    model = plant.model
    k = plant.kernel
    u0 = plant._input_vector(u)  # noqa: SLF001 - the plant's own input defaults
    y_eq = plant.steady_state(u0)
    D = np.zeros(max(k.nd, 1))
    ws = np.zeros(max(k.nws, 1))
    act = np.zeros(k.nx, dtype=np.int64)
    na = plant.entries.derive_eval(plant.fns, plant.P, plant.aug, D, ws, act)
    act = act[:na]
    w = max(k.nx, I.MIN_STACK)
    f = np.zeros(w)
    J = np.zeros((w, w))
    out = np.zeros((k.nout, 1))
    meas = [j for j, s in enumerate(model.outputs) if s.measured]

    def rhs(y: np.ndarray, uu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        plant.entries.rhs_eval(plant.fns, plant.P, plant.aug, 0.0, y, uu, f[: k.nx], J, D, ws)
        return f[act].copy(), J[np.ix_(act, act)].copy()

    def outputs(y: np.ndarray, uu: np.ndarray) -> np.ndarray:
        plant.entries.outputs_eval(plant.fns, plant.P, plant.aug, 0.0, y, uu, out, 0, D, ws)
        return out[meas, 0].copy()

    _, A = rhs(y_eq, u0)
    B = np.zeros((na, u0.size))
    Dm = np.zeros((len(meas), u0.size))
    for j in range(u0.size):
        h = 1e-6 * max(abs(u0[j]), 1.0)
        up, um = u0.copy(), u0.copy()
        up[j] += h
        um[j] -= h
        B[:, j] = (rhs(y_eq, up)[0] - rhs(y_eq, um)[0]) / (2 * h)
        Dm[:, j] = (outputs(y_eq, up) - outputs(y_eq, um)) / (2 * h)
    C = np.zeros((len(meas), na))
    for c, i in enumerate(act):
        h = 1e-6 * max(abs(y_eq[i]), model.states[i].atol * 1e3)
        yp, ym = y_eq.copy(), y_eq.copy()
        yp[i] += h
        ym[i] -= h
        C[:, c] = (outputs(yp, u0) - outputs(ym, u0)) / (2 * h)
    return PlantLinearModel(
        model.id,
        tuple(model.states[i].name for i in act),
        tuple(s.name for s in model.inputs),
        tuple(model.outputs[j].name for j in meas),
        u0,
        y_eq[act].copy(),
        A,
        B,
        C,
        Dm,
    )


def format_plant_report(lin: PlantLinearModel) -> str:
    lines = [
        f"plant {lin.plant} linearised at " + ", ".join(f"{n} = {v:.6g}" for n, v in zip(lin.inputs, lin.u0)),
        "states: " + ", ".join(f"{n} = {v:.6g}" for n, v in zip(lin.states, lin.x0)),
        "",
        "eigenvalues:",
    ]
    for e in lin.eigenvalues:
        wn = abs(e)
        tc = f"{1e3 / wn:.4g} ms" if wn > 0 else "inf"
        lines.append(
            f"  {e.real:+.5g} {e.imag:+.5g}j   |lambda| {wn:.5g} rad/s ({wn / (2 * np.pi):.4g} Hz), time constant {tc}"
        )
    with np.printoptions(precision=4, linewidth=150):
        lines += [
            "",
            f"A =\n{lin.A}",
            f"B ({', '.join(lin.inputs)}) =\n{lin.B}",
            f"C ({', '.join(lin.outputs)}) =\n{lin.C}",
            f"D =\n{lin.D}",
        ]
    return "\n".join(lines)
