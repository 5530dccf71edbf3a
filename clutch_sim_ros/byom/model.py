"""Bring-your-own base model: the small interface a user's rig model implements.

Real rigs are not our nominal clutch plant, so the diagnosis (which effect is missing?) must run on any
single-output model. A base model is its parameters with bounds plus ONE of

* `simulate(params, t, u) -> y`: the user integrates (any method, any language behind it), or
* `rhs(t, x, u, params) -> dx/dt` with `output(t, x, u, params) -> y` and `x0(params, u0) -> x`:
  we integrate it (fixed-step RK4 with the input held over each sample, or scipy `solve_ivp`).

`t` is a uniformly sampled time vector [s] (or [sample] when the data carry no time base), `u` is
`(n,)` for one input or `(n, n_inputs)`, `y` is the one measured output `(n,)`. `params` is a plain
`dict[name -> float]`. Everything is SI at the edges the user chooses; the model does not know units.
"""
from __future__ import annotations

from typing import Callable, Mapping, Sequence

import numpy as np

from ..core.bounded import Bounded
from ..errors import ConfigError, SimulationError

__all__ = ["Param", "BaseModel", "SimulateFn", "RhsFn", "OutputFn", "X0Fn"]

SimulateFn = Callable[[Mapping[str, float], np.ndarray, np.ndarray], np.ndarray]
RhsFn = Callable[[float, np.ndarray, np.ndarray, Mapping[str, float]], np.ndarray]
OutputFn = Callable[[float, np.ndarray, np.ndarray, Mapping[str, float]], float]
X0Fn = Callable[[Mapping[str, float], np.ndarray], np.ndarray]


#: a base model's parameter: the package's one bounded-parameter type, `Param(name, value, min, max, unit,
#: doc, log_scale=False)`; the value must lie within the bounds, `log_scale` for parameters spanning decades
Param = Bounded


class BaseModel:
    """A user's base model (see the module docstring). Construct with `simulate=` or with `rhs=`+`output=`."""

    def __init__(self, name: str, params: Sequence[Param], *, simulate: SimulateFn | None = None,
                 rhs: RhsFn | None = None, output: OutputFn | None = None, x0: X0Fn | Sequence[float] | None = None,
                 inputs: Sequence[str] = ("u",), output_name: str = "y", output_unit: str = "",
                 solver: str = "rk4", substeps: int = 1, doc: str = "") -> None:
        if (simulate is None) == (rhs is None):
            raise ConfigError(f"model {name}: give exactly one of simulate= or rhs= (+ output=)")
        if rhs is not None and (output is None or x0 is None):
            raise ConfigError(f"model {name}: an ODE model needs output= and x0= as well as rhs=")
        if solver not in ("rk4", "euler", "scipy"):
            raise ConfigError(f"model {name}: solver must be rk4, euler or scipy, got {solver!r}")
        if int(substeps) < 1:
            raise ConfigError(f"model {name}: substeps must be >= 1, got {substeps}")
        names = [p.name for p in params]
        if len(set(names)) != len(names):
            raise ConfigError(f"model {name}: duplicate parameter names {names}")
        self.name = name
        self.params: tuple[Param, ...] = tuple(params)
        self.inputs = tuple(inputs)
        self.output_name = output_name
        self.output_unit = output_unit
        self.solver = solver
        self.substeps = int(substeps)
        self.doc = doc
        self._simulate = simulate
        self._rhs = rhs
        self._output = output
        self._x0 = x0

    # ------------------------------------------------------------------------------------------
    def values(self) -> dict[str, float]:
        """The nominal parameter values."""
        return {p.name: float(p.value) for p in self.params}

    def with_values(self, values: Mapping[str, float]) -> "BaseModel":
        """A copy whose nominal values are `values` (e.g. the calibrated ones), bounds unchanged."""
        new = BaseModel.__new__(BaseModel)
        new.__dict__.update(self.__dict__)
        new.params = tuple(p.replace(value=float(values.get(p.name, p.value))) for p in self.params)
        return new

    def simulate(self, params: Mapping[str, float], t: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Free-run simulation: the output at every sample of `t` for the input `u`."""
        t = np.asarray(t, dtype=np.float64)
        u = np.asarray(u, dtype=np.float64)
        if self._simulate is not None:
            y = np.asarray(self._simulate(params, t, u), dtype=np.float64)
        else:
            y = self._integrate(params, t, u)
        if y.shape != (t.size,):
            raise SimulationError(f"model {self.name}: simulate returned shape {y.shape}, expected ({t.size},)")
        if not np.all(np.isfinite(y)):
            k = int(np.argmax(~np.isfinite(y)))
            raise SimulationError(f"model {self.name}: non-finite output at t={t[k]:.6g} with params {dict(params)}")
        return y

    # ------------------------------------------------------------------------------------------
    def _initial_state(self, params: Mapping[str, float], u0: np.ndarray) -> np.ndarray:
        x0 = self._x0(params, u0) if callable(self._x0) else self._x0
        return np.array(x0, dtype=np.float64).ravel()

    def _integrate(self, params: Mapping[str, float], t: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Integrate rhs with the input held constant over each sample interval (zero-order hold)."""
        assert self._rhs is not None and self._output is not None
        urows = u.reshape(t.size, -1)
        x = self._initial_state(params, urows[0])
        y = np.empty(t.size)
        y[0] = float(self._output(t[0], x, urows[0], params))
        if self.solver == "scipy":
            return self._integrate_scipy(params, t, urows, x, y)
        f = self._rhs
        for k in range(t.size - 1):
            uk = urows[k]
            h = (t[k + 1] - t[k]) / self.substeps
            tk = t[k]
            for _ in range(self.substeps):
                if self.solver == "euler":
                    x = x + h * np.asarray(f(tk, x, uk, params), dtype=np.float64)
                else:
                    k1 = np.asarray(f(tk, x, uk, params), dtype=np.float64)
                    k2 = np.asarray(f(tk + h / 2, x + h / 2 * k1, uk, params), dtype=np.float64)
                    k3 = np.asarray(f(tk + h / 2, x + h / 2 * k2, uk, params), dtype=np.float64)
                    k4 = np.asarray(f(tk + h, x + h * k3, uk, params), dtype=np.float64)
                    x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                tk += h
            y[k + 1] = float(self._output(t[k + 1], x, urows[k + 1], params))
        return y

    def _integrate_scipy(self, params: Mapping[str, float], t: np.ndarray, urows: np.ndarray, x: np.ndarray,
                         y: np.ndarray) -> np.ndarray:
        from scipy.integrate import solve_ivp

        assert self._rhs is not None and self._output is not None
        f = self._rhs

        def fun(tt: float, xx: np.ndarray) -> np.ndarray:
            k = min(max(int(np.searchsorted(t, tt, side="right")) - 1, 0), t.size - 1)
            return np.asarray(f(tt, xx, urows[k], params), dtype=np.float64)

        # integrate sample interval by sample interval: the held input is discontinuous at the samples
        for k in range(t.size - 1):
            sol = solve_ivp(fun, (t[k], t[k + 1]), x, method="LSODA", rtol=1e-8, atol=1e-10)
            if not sol.success:
                raise SimulationError(f"model {self.name}: solve_ivp failed at t={t[k]:.6g}: {sol.message}")
            x = sol.y[:, -1]
            y[k + 1] = float(self._output(t[k + 1], x, urows[k + 1], params))
        return y
