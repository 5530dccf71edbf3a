"""The plant front: one `Plant` built from a `ModelConfig`, used offline (`simulate`) and in real time (`Stepper`).

    plant = Plant(load_config())                                  # the wet clutch (or `plant: <id>` in the YAML)
    res = plant.simulate(Inputs.of(t, current_cmd=i, p_supply=1e6))
    res.p_clutch, res["x_piston"], res.columns()                  # outputs by name; SIM.csv columns
    stp = plant.stepper({"current_cmd": 0.0})                     # real-time node use
    stp.step([0.63, 1e6], 1e-3); stp.value("p_clutch")

Any plant of the protocol (core/protocol.py) runs through the same compiled integrator (core/integrator.py).
Effects in `config.effects` augment it the same way offline and in real time: in-loop hooks go into the
plant's hook vector by name, input-side transforms act on its command inputs, sensor-side transforms on its
measured outputs (streamed sample by sample in the stepper, core/effects/stream.py).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..errors import ConfigError, SimulationError
from . import integrator as I
from .effects import get_effect
from .params import ModelConfig
from .protocol import Hooks, PlantModel, Signal

__all__ = ["Inputs", "SimResult", "Plant", "Stepper", "simulate"]


@dataclass(frozen=True)
class Inputs:
    """Plant inputs at the log's time stamps (SI): time [s] and one array per input signal (by name).

    Inputs a log does not carry take the plant's default (a condition's parameter, e.g. the wet clutch's
    nominal supply pressure). `Inputs.make(t, current, supply)` is the wet clutch's short form.
    """

    t: np.ndarray
    values: Mapping[str, np.ndarray]

    @classmethod
    def of(cls, t: Sequence[float] | np.ndarray, **signals: float | Sequence[float] | np.ndarray) -> "Inputs":
        tt = np.ascontiguousarray(t, dtype=np.float64)
        if tt.ndim != 1:
            raise ValueError("`t` must be a 1-D array")
        if tt.size < 2:
            raise ValueError("`t` needs at least two samples")
        vals: dict[str, np.ndarray] = {}
        for name, v in signals.items():
            arr = np.full_like(tt, float(v)) if np.ndim(v) == 0 else np.ascontiguousarray(v, dtype=np.float64)  # type: ignore[arg-type]
            if arr.shape != tt.shape:
                raise ValueError(f"input '{name}' has {arr.size} samples, `t` has {tt.size}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"input '{name}' must be finite")
            vals[name] = arr
        if not np.all(np.isfinite(tt)):
            raise ValueError("inputs must be finite")
        if np.any(np.diff(tt) <= 0):
            k = int(np.argmax(np.diff(tt) <= 0)) + 1
            raise ValueError(f"`t` must increase strictly (sample {k}: {tt[k]} after {tt[k - 1]})")
        return cls(tt, vals)

    @classmethod
    def make(cls, t: Sequence[float], current: Sequence[float], supply: float | Sequence[float]) -> "Inputs":
        """The wet clutch's inputs: current command [A] and supply pressure [Pa]."""
        return cls.of(t, current_cmd=current, p_supply=supply)

    @property
    def current(self) -> np.ndarray:
        return self.values["current_cmd"]

    @property
    def supply(self) -> np.ndarray:
        return self.values["p_supply"]

    def matrix(self, plant: PlantModel, params: Mapping[str, float]) -> np.ndarray:
        """(n, n_inputs) C-contiguous input matrix in the plant's input order (defaults filled in)."""
        unknown = sorted(set(self.values) - set(plant.input_index()))
        if unknown:
            raise ConfigError(
                f"plant {plant.id} has no input '{unknown[0]}' (inputs: {', '.join(s.name for s in plant.inputs)})"
            )
        U = np.empty((self.t.size, len(plant.inputs)))
        for j, sig in enumerate(plant.inputs):
            U[:, j] = self.values[sig.name] if sig.name in self.values else plant.default_input(sig, params)
        return U


@dataclass
class SimResult:
    """Outputs at the input time stamps, by output name (attribute or item access: `res.p_clutch`).

    Measured outputs are as the sensor reports them (after sensor-side effects); `true` holds them before.
    """

    t: np.ndarray
    outputs: dict[str, np.ndarray]
    plant: PlantModel = field(repr=False)
    true: dict[str, np.ndarray] = field(repr=False, default_factory=dict)

    def __getattr__(self, name: str) -> np.ndarray:
        outputs = self.__dict__.get("outputs", {})
        if name in outputs:
            return outputs[name]
        if name.endswith("_true") and name[:-5] in self.__dict__.get("true", {}):
            return self.__dict__["true"][name[:-5]]
        raise AttributeError(name)

    def __getitem__(self, name: str) -> np.ndarray:
        return self.outputs[name]

    def columns(self, names: Sequence[str] | None = None) -> dict[str, np.ndarray]:
        """Log columns `time_s` + `<output>_<unit>` (the plant's `sim_columns` unless names are given)."""
        idx = self.plant.output_index()
        chosen = list(names if names is not None else (self.plant.sim_columns or idx))
        out = {"time_s": self.t}
        for n in chosen:
            out[self.plant.outputs[idx[n]].column] = self.outputs[n]
        return out


class Plant:
    """A compiled plant for one `ModelConfig` (its plant, base parameters and effects)."""

    def __init__(self, config: ModelConfig, effects: Mapping[str, Mapping[str, float]] | None = None):
        self.config = config
        self.model: PlantModel = config.plant
        self.kernel = self.model.kernel
        self.P = config.params.to_array()
        self.effects = {k: dict(v) for k, v in (config.effects if effects is None else effects).items()}
        hooks = Hooks(self.model)
        self._effect_objs = []
        for eid, vals in self.effects.items():
            eff = get_effect(eid)
            why = eff.not_applicable(self.model)
            if why:
                raise ConfigError(f"effect '{eid}' does not apply to plant {self.model.id}: {why}")
            full = eff.defaults()
            full.update(vals)
            eff.apply_hooks(full, hooks)
            self._effect_objs.append((eff, full))
        self.aug = hooks.values
        s = config.solver
        self.nsub, self.max_halvings, self.tol, self.maxit = s.substeps, s.max_halvings, s.newton_tol, s.newton_max_iter
        self.reuse = int(s.jacobian_reuse)
        self.etol = float(s.local_error_tol)
        k = self.kernel
        self.fns = k.table  # the plant functions as the integrator's address table
        self.entries = k.entries  # the integrator's entry points for this plant (specialised or generic)
        self._cmd = [(j, s) for j, s in enumerate(self.model.inputs) if s.role == "command"]
        self._meas = [(j, s) for j, s in enumerate(self.model.outputs) if s.measured]

    # ---- effects on the arrays around the kernel ------------------------------------------------
    def effective_inputs(self, t: np.ndarray, U: np.ndarray) -> np.ndarray:
        """The inputs the plant sees: input-side effects applied to the command inputs they target."""
        for eff, vals in self._effect_objs:
            for j, sig in self._cmd:
                if eff.acts_on_input(sig):
                    U = U.copy() if not U.flags.writeable else U
                    U[:, j] = eff.transform_input(vals, t, np.ascontiguousarray(U[:, j]))
        return np.ascontiguousarray(U, dtype=np.float64)

    def sense(self, signal: Signal, t: np.ndarray, y: np.ndarray) -> np.ndarray:
        """A measured output as its sensor reports it (the sensor-side effects that act on it)."""
        for eff, vals in self._effect_objs:
            if eff.acts_on_output(signal):
                y = eff.transform_output(vals, t, y)
        return np.asarray(y, dtype=np.float64)

    def sensed(self, t: np.ndarray, out: np.ndarray) -> dict[str, np.ndarray]:
        """Measured outputs as the sensors report them (sensor-side effects), by name."""
        return {sig.name: self.sense(sig, t, out[j]) for j, sig in self._meas}

    # legacy wet-clutch names
    def effective_current(self, t: np.ndarray, current: np.ndarray) -> np.ndarray:
        U = np.zeros((np.asarray(t).size, len(self.model.inputs)))
        U[:, self.model.input_index()["current_cmd"]] = current
        return self.effective_inputs(np.asarray(t, dtype=np.float64), U)[:, self.model.input_index()["current_cmd"]]

    # ---- offline ----------------------------------------------------------------------------
    def input_matrix(self, inputs: Inputs) -> np.ndarray:
        return inputs.matrix(self.model, self.config.params)

    def simulate(self, inputs: Inputs) -> SimResult:
        t = inputs.t
        U = self.effective_inputs(t, inputs.matrix(self.model, self.config.params))
        k = self.kernel
        out = np.zeros((k.nout, t.size))
        yf = np.zeros(k.nx)
        st, idx = self.entries.simulate_kernel(
            self.fns,
            self.P,
            self.aug,
            t,
            U,
            self.nsub,
            self.max_halvings,
            self.tol,
            self.maxit,
            self.reuse,
            self.etol,
            out,
            yf,
            np.zeros(max(k.nd, 1)),
            np.zeros(max(k.nws, 1)),
        )
        if st != I.OK:
            raise SimulationError(self.failure_text(st, float(t[max(idx, 0)]), yf))
        names = [s.name for s in self.model.outputs]
        outputs = {n: out[j] for j, n in enumerate(names)}
        sensed = self.sensed(t, out)
        true = {n: outputs[n].copy() for n in sensed}
        outputs.update(sensed)
        return SimResult(t, outputs, self.model, true)

    def failure_text(self, status: int, t: float, y: np.ndarray) -> str:
        state = ", ".join(f"{s.name}={v:.6g}" for s, v in zip(self.model.states, y))
        return f"simulation failed at t = {t:.4f} s: {I.STATUS_TEXT.get(status, status)}; state {state}"

    def steady_state(self, u: Mapping[str, float] | Sequence[float] | np.ndarray) -> np.ndarray:
        """The state at rest for constant inputs u (by name, or in the plant's input order)."""
        u_vec = self._input_vector(u)
        k = self.kernel
        buf = I.Buffers(k.nx, u_vec.size, self.P.size, self.aug.size, k.nd, k.nws, k.nout)
        y = np.zeros(k.nx)
        mat, vec, key, D, ws, act, piv = buf.astuple()
        st = self.entries.equilibrate_kernel(self.fns, self.P, self.aug, y, u_vec, mat, vec, key, D, ws, act, piv)
        if st != I.OK:
            raise SimulationError(self.failure_text(st, 0.0, y))
        return y

    # ---- real time ---------------------------------------------------------------------------
    def stepper(
        self, inputs0: Mapping[str, float] | Sequence[float] | float | None = None, supply: float | None = None
    ) -> "Stepper":
        """A real-time stepper at rest in the steady state of `inputs0` (by name or in input order).

        The wet clutch's short form `stepper(current0, supply)` is kept.
        """
        return Stepper(self, self._input_vector(inputs0, supply))

    def _input_vector(self, inputs0, supply=None) -> np.ndarray:
        model = self.model
        u = np.array([model.default_input(s, self.config.params) for s in model.inputs], dtype=np.float64)
        idx = model.input_index()
        if isinstance(inputs0, Mapping):
            for name, v in inputs0.items():
                if name not in idx:
                    raise ConfigError(f"plant {model.id} has no input '{name}'")
                u[idx[name]] = float(v)
        elif inputs0 is not None and np.ndim(inputs0) == 0:
            u[0] = float(inputs0)  # wet-clutch form: current first
            if supply is not None:
                u[idx["p_supply"]] = float(supply)
        elif inputs0 is not None:
            u[:] = np.asarray(inputs0, dtype=np.float64)
        return u


class Stepper:
    """Fixed-step real-time integration: state in place, outputs in place, no allocation per step.

    Input- and sensor-side effects are streamed sample by sample with the same discretisation as offline
    (core/effects/_discrete.py streams), so a fitted model behaves in the nodes as in `Plant.simulate`.
    """

    def __init__(self, plant: Plant, u0: np.ndarray):
        k = plant.kernel
        self.plant = plant
        self.model = plant.model
        # all memory in one Buffers (two arrays: a compiled call costs per array argument); y, out and the
        # input rows are views into it. The parameters are a snapshot of the plant's at this point.
        mem = self._mem = I.Buffers(k.nx, len(self.model.inputs), plant.P.size, plant.aug.size, k.nd, k.nws, k.nout)
        mem.fill(
            plant.fns,
            plant.P,
            plant.aug,
            plant.nsub,
            plant.max_halvings,
            plant.tol,
            plant.maxit,
            plant.reuse,
            plant.etol,
        )
        self.y = mem.y
        self.out = mem.out
        self.t = 0.0
        self._streams = _Streams(plant)
        mem.u0[:] = self._streams.inputs(np.array(u0, dtype=np.float64), reset=True)  # effective, previous step
        self._u = mem.u0
        # the commanded inputs of the next step: written straight into the kernel's next row unless an
        # input-side stream sits between command and plant
        self._u_new = mem.u0.copy() if self._streams.inp else mem.u1
        self._u_new[:] = mem.u0
        mat, vec, key, D, ws, act, piv = mem.astuple()
        st = plant.entries.equilibrate_kernel(plant.fns, mem.P, mem.aug, self.y, mem.u0, mat, vec, key, D, ws, act, piv)
        if st != I.OK:
            raise SimulationError(plant.failure_text(st, 0.0, self.y))
        plant.entries.outputs_eval(plant.fns, mem.P, mem.aug, 0.0, self.y, mem.u0, self.out, 0, np.zeros_like(D), ws)
        # what the sensors report: the outputs themselves unless a sensor-side effect acts on one
        self.sensed = self.out[:, 0].copy() if self._streams.outp else self.out[:, 0]
        self._streams.outputs(self.sensed, reset=True)
        self._index = self.model.output_index()
        self._pc = self._index.get("p_clutch", 0)
        self._step_kernel = plant.entries.step_kernel
        self._iw, self._w = mem.iw, mem.w

    def step(
        self, u: Sequence[float] | np.ndarray | float, supply: float | None = None, dt: float | None = None
    ) -> None:
        """Advance by dt [s] with the inputs ramped linearly from the previous command to `u`.

        `step(u, dt)`: `u` is the input vector in the plant's input order; the wet clutch's
        `step(current, supply, dt)` is kept.
        """
        un = self._u_new
        if dt is None:
            dt = float(supply)  # type: ignore[arg-type]
            un[:] = u
        else:
            un[0] = u
            un[1] = supply
        if self._streams.inp:
            self._streams.step_inputs(un, self._mem.u1, dt)
        st = self._step_kernel(self._iw, self._w, self.t, dt)  # on success the kernel sets u0 = u1
        if st != I.OK:
            raise SimulationError(self.plant.failure_text(st, self.t, self.y))
        self.t += dt
        if self._streams.outp:
            self.sensed[:] = self.out[:, 0]
            self._streams.outputs(self.sensed, dt=dt)

    @property
    def p_clutch(self) -> float:
        return float(self.sensed[self._pc])

    def value(self, name: str) -> float:
        """An output by name (measured outputs as the sensor reports them)."""
        return float(self.sensed[self._index[name]])

    def output(self, index: int) -> float:
        """An output by its index in the plant's output order (the wet clutch's kernel.OUT_*)."""
        return float(self.sensed[index])


class _Streams:
    """The plant's input- and sensor-side effects as sample-by-sample filters (real-time stepper)."""

    def __init__(self, plant: Plant):
        self.inp = []
        self.outp = []
        for eff, vals in plant._effect_objs:  # noqa: SLF001 - the plant's own effect list
            for j, sig in plant._cmd:  # noqa: SLF001
                if eff.acts_on_input(sig):
                    self.inp.append((j, eff.input_stream(vals)))
            for j, sig in plant._meas:  # noqa: SLF001
                if eff.acts_on_output(sig):
                    self.outp.append((j, eff.output_stream(vals)))

    def inputs(self, u: np.ndarray, reset: bool = False) -> np.ndarray:
        """The effective inputs at the start (streams reset to steady state at u)."""
        u = u.copy()
        for j, s in self.inp:
            u[j] = s.reset(u[j])
        return u

    def step_inputs(self, u: np.ndarray, into: np.ndarray, dt: float) -> np.ndarray:
        """The effective inputs for the next step (`u` itself when no stream acts on the inputs)."""
        if not self.inp:
            return u
        into[:] = u
        for j, s in self.inp:
            into[j] = s.step(u[j], dt)
        return into

    def outputs(self, y: np.ndarray, dt: float = 0.0, reset: bool = False) -> None:
        for j, s in self.outp:
            y[j] = s.reset(y[j]) if reset else s.step(y[j], dt)


def simulate(config: ModelConfig, inputs: Inputs) -> SimResult:
    """Simulate a whole log with the config's plant (and its effects)."""
    return Plant(config).simulate(inputs)
