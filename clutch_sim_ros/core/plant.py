"""The plant front: one `Plant` built from a `ModelConfig`, used offline (`simulate`) and in real time (`Stepper`).

    plant = Plant(load_config())
    res = plant.simulate(Inputs(t, current_A, supply_Pa))     # whole log, SimResult
    stp = plant.stepper(current0=0.0, supply=1e6)             # real-time node use
    stp.step(0.63, 1e6, 1e-3); stp.p_clutch

Both paths run the same compiled kernel (core/kernel.py). Effects in `config.effects` augment it:
in-loop hooks go into the kernel's `aug` vector, input/output transforms wrap the arrays.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..errors import ConfigError, SimulationError
from . import kernel as K
from .effects import get_effect
from .params import ModelConfig

__all__ = ["Inputs", "SimResult", "Plant", "Stepper", "simulate", "STATE_NAMES", "OUTPUT_COLUMNS"]

STATE_NAMES = ("i_f", "x", "v", "p_c", "p_d", "V_cl", "p_v", "q_l", "p_sup", "s_h")
OUTPUT_COLUMNS = ("time_s", "p_clutch_Pa", "p_reduced_Pa", "x_spool_m", "x_piston_m", "q_valve_m3s", "current_A")
_STATUS_TEXT = {
    K.ERR_NEWTON: "Newton iteration failed after the maximum number of step halvings (step-size collapse)",
    K.ERR_NONFINITE: "state became NaN/inf",
    K.ERR_DIVERGED: "state diverged out of the physical envelope",
}


@dataclass(frozen=True)
class Inputs:
    """Plant inputs at the log's time stamps (SI): time [s], current command [A], supply pressure [Pa]."""

    t: np.ndarray
    current: np.ndarray
    supply: np.ndarray

    @classmethod
    def make(cls, t: Sequence[float], current: Sequence[float], supply: float | Sequence[float]) -> "Inputs":
        t = np.ascontiguousarray(t, dtype=np.float64)
        cur = np.ascontiguousarray(current, dtype=np.float64)
        sup = np.full_like(t, float(supply)) if np.ndim(supply) == 0 else np.ascontiguousarray(supply, dtype=np.float64)
        if t.ndim != 1 or cur.shape != t.shape or sup.shape != t.shape:
            raise ValueError("`t`, `current` and `supply` must be 1-D arrays of the same length")
        if t.size < 2:
            raise ValueError("`t` needs at least two samples")
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(cur)) and np.all(np.isfinite(sup))):
            raise ValueError("inputs must be finite")
        if np.any(np.diff(t) <= 0):
            k = int(np.argmax(np.diff(t) <= 0)) + 1
            raise ValueError(f"`t` must increase strictly (sample {k}: {t[k]} after {t[k - 1]})")
        return cls(t, cur, sup)


@dataclass
class SimResult:
    t: np.ndarray
    p_clutch: np.ndarray
    p_reduced: np.ndarray
    x_spool: np.ndarray
    x_piston: np.ndarray
    q_valve: np.ndarray
    current: np.ndarray
    v_spool: np.ndarray
    p_c: np.ndarray
    p_d: np.ndarray
    p_supply: np.ndarray
    p_clutch_true: np.ndarray = field(repr=False, default=None)  # before any sensor-side effect

    def columns(self) -> dict[str, np.ndarray]:
        return {
            "time_s": self.t,
            "p_clutch_Pa": self.p_clutch,
            "p_reduced_Pa": self.p_reduced,
            "x_spool_m": self.x_spool,
            "x_piston_m": self.x_piston,
            "q_valve_m3s": self.q_valve,
            "current_A": self.current,
        }


class Plant:
    """A compiled plant for one `ModelConfig` (base parameters + effects)."""

    def __init__(self, config: ModelConfig, effects: Mapping[str, Mapping[str, float]] | None = None):
        self.config = config
        self.P = config.params.to_array()
        self.effects = {k: dict(v) for k, v in (config.effects if effects is None else effects).items()}
        self.aug = np.zeros(K.NAUG)
        self._effect_objs = []
        for eid, vals in self.effects.items():
            eff = get_effect(eid)
            full = eff.defaults()
            full.update(vals)
            eff.apply_hooks(full, self.aug)
            self._effect_objs.append((eff, full))
        s = config.solver
        self.nsub, self.max_halvings, self.tol, self.maxit = s.substeps, s.max_halvings, s.newton_tol, s.newton_max_iter

    # ---- offline ----------------------------------------------------------------------------
    def effective_current(self, t: np.ndarray, current: np.ndarray) -> np.ndarray:
        for eff, vals in self._effect_objs:
            current = eff.transform_input(vals, t, current)
        return np.ascontiguousarray(current, dtype=np.float64)

    def sensed_pressure(self, t: np.ndarray, p: np.ndarray) -> np.ndarray:
        for eff, vals in self._effect_objs:
            p = eff.transform_output(vals, t, p)
        return p

    def simulate(self, inputs: Inputs) -> SimResult:
        t = inputs.t
        u = self.effective_current(t, inputs.current)
        out = np.zeros((K.NOUT, t.size))
        yf = np.zeros(K.NX)
        st, idx = K.simulate_kernel(self.P, self.aug, t, u, inputs.supply, self.nsub, self.max_halvings,
                                    self.tol, self.maxit, out, yf)
        if st != K.OK:
            raise SimulationError(self._failure_text(st, float(t[max(idx, 0)]), yf))
        p_true = out[K.OUT_P_CLUTCH].copy()
        return SimResult(
            t=t, p_clutch=self.sensed_pressure(t, p_true), p_reduced=out[K.OUT_P_REDUCED], x_spool=out[K.OUT_X],
            x_piston=out[K.OUT_XP], q_valve=out[K.OUT_Q], current=out[K.OUT_I], v_spool=out[K.OUT_V],
            p_c=out[K.OUT_PC], p_d=out[K.OUT_PD], p_supply=out[K.OUT_PSUP], p_clutch_true=p_true,
        )

    @staticmethod
    def _failure_text(status: int, t: float, y: np.ndarray) -> str:
        state = ", ".join(f"{n}={v:.6g}" for n, v in zip(STATE_NAMES, y))
        return f"simulation failed at t = {t:.4f} s: {_STATUS_TEXT.get(status, status)}; state {state}"

    # ---- real time ---------------------------------------------------------------------------
    def stepper(self, current0: float = 0.0, supply: float | None = None) -> "Stepper":
        return Stepper(self, current0, self.P[K.P_S_NOM] if supply is None else supply)


class Stepper:
    """Fixed-step real-time integration: state in place, outputs in place, no allocation per step.

    Input-side effects with memory (dead time, lags) are not applied here; the nodes run the plant with
    its in-loop hooks (see docs/effects.md).
    """

    def __init__(self, plant: Plant, current0: float, supply: float):
        self.plant = plant
        self.y = np.zeros(K.NX)
        self.pr = np.zeros(1)
        self._work = np.zeros((6, K.WS, K.WS))
        self._act = np.zeros(K.NX, dtype=np.int64)
        self._piv = np.zeros(K.NX, dtype=np.int64)
        self.out = np.zeros((K.NOUT, 1))
        self.t = 0.0
        self._u = float(current0)
        self._ps = float(supply)
        st = K.equilibrate(plant.P, plant.aug, self.y, self.pr, self._u, self._ps, self._work, self._act, self._piv)
        if st != K.OK:
            raise SimulationError(Plant._failure_text(st, 0.0, self.y))
        K.write_outputs(plant.P, plant.aug, self.y, self.pr[0], self._u, self._ps, self.out, 0, self._work)

    def step(self, current: float, supply: float, dt: float) -> None:
        """Advance by dt [s] with the current ramped linearly from the previous command to `current`."""
        p = self.plant
        st = K.step_kernel(p.P, p.aug, self.y, self.pr, self.t, dt, self._u, current, self._ps, supply,
                           p.nsub, p.max_halvings, p.tol, p.maxit, self._work, self._act, self._piv, self.out)
        if st != K.OK:
            raise SimulationError(Plant._failure_text(st, self.t, self.y))
        self.t += dt
        self._u = current
        self._ps = supply

    @property
    def p_clutch(self) -> float:
        return float(self.out[K.OUT_P_CLUTCH, 0])

    def output(self, name: int) -> float:
        return float(self.out[name, 0])


def simulate(config: ModelConfig, inputs: Inputs) -> SimResult:
    """Simulate a whole log with the config's plant (and its effects)."""
    return Plant(config).simulate(inputs)


def check_finite_config(config: ModelConfig) -> None:
    arr = config.params.to_array()
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{config.source}: non-finite parameter")
