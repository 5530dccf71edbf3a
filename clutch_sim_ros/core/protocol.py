"""The plant protocol: what a plant declares so the integrator, the nodes, the logs and the diagnosis serve it.

A plant is a `PlantModel` subclass registered by id (core/registry.py, entry-point group
`clutch_sim_ros.plants`). It declares, in SI units:

* `params`: bounded parameter specs (name, unit, nominal, the uncertain range a calibration may use, source);
* `states`: the integrated states (name, unit, absolute tolerance of the integrator's error norm);
* `inputs` / `outputs`: named signals with units; inputs have a role (`command`: what a TCU or log drives,
  `condition`: an operating condition such as the supply pressure, taken from a log's median or a parameter),
  outputs say whether a bench measures them (`measured`: what compare and diagnose judge);
* `hooks`: the names of its in-loop effect hooks (e.g. `G_leak`), set by effects by name;
* `phases`: the names of its operating phases, and `label_phases()` that labels a trace (per-phase NRMSE);
* `envelope`: the physical envelope the integrator checks (documentation; `kernel.check` enforces it);
* `kernel`: a `PlantKernel` of compiled functions with the fixed signatures of core/integrator.py.

The one compiled integrator (core/integrator.py) takes the kernel functions as first-class function
arguments, so every plant runs the same SDIRK2/Newton/step-halving code and numba caches it once.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Mapping, Sequence

import numpy as np

from ..errors import ConfigError

__all__ = ["ParamSpec", "StateSpec", "Signal", "HookSpec", "PlantKernel", "PlantModel", "column_name", "UNIT_TOKENS"]

# unit of a spec -> the suffix token used in log column names (`p_clutch_Pa`, `q_valve_m3s`, `duty_LR_1`)
UNIT_TOKENS: dict[str, str] = {"m^3/s": "m3s", "m/s": "mps", "": "1", "-": "1"}


def column_name(name: str, unit: str) -> str:
    """The log column of a signal: its name with the unit as suffix (plant reference §6)."""
    return f"{name}_{UNIT_TOKENS.get(unit, unit)}"


@dataclass(frozen=True)
class ParamSpec:
    """One plant parameter: nominal value, unit, the range a calibration may use (None: fixed), its source."""

    name: str
    nominal: float
    unit: str
    doc: str = ""
    source: str = ""
    range: tuple[float, float] | None = None  # uncertain: the real rig lies within [lo, hi]
    min: float = 0.0  # physically admissible values (config validation)
    max: float = math.inf
    allow_zero: bool = False  # min is inclusive only when allow_zero (gauge pressures, offsets)

    def check(self, value: float, src: str) -> None:
        ok = (self.min <= value if self.allow_zero else self.min < value) and value <= self.max
        if not (math.isfinite(value) and ok):
            op = ">=" if self.allow_zero else ">"
            raise ConfigError(
                f"{src}: parameters.{self.name}: must be {op} {self.min:g}"
                + (f" and <= {self.max:g}" if math.isfinite(self.max) else "")
                + f", got {value!r}"
            )


@dataclass(frozen=True)
class StateSpec:
    name: str
    unit: str
    atol: float  # absolute tolerance of the integrator's scaled error norm (plants may scale it dynamically)
    doc: str = ""


@dataclass(frozen=True)
class Signal:
    """A named input or output signal. Its log column is `column` (name + unit suffix)."""

    name: str
    unit: str
    doc: str = ""
    role: str = "command"  # inputs: "command" | "condition"; outputs: "" (ignored)
    measured: bool = False  # outputs: a bench sensor reports it (compare/diagnose judge it)
    default_param: str = ""  # condition inputs: the parameter that gives its nominal value
    topic: str = ""  # ROS topic name below the plant's namespace (default: the signal name)

    @property
    def column(self) -> str:
        return column_name(self.name, self.unit)


@dataclass(frozen=True)
class HookSpec:
    name: str
    unit: str
    doc: str = ""


@dataclass(frozen=True)
class PlantKernel:
    """Compiled functions of one plant (signatures in core/integrator.py) and the sizes of its vectors."""

    nx: int  # state vector length (may include states only some hooks activate)
    nout: int  # output vector length (outputs in the order of PlantModel.outputs)
    nd: int  # derived-constant vector length
    nws: int  # plant scratch length (caches that only seed iterations; zeroed on reset)
    derive: Any
    rhs: Any
    outputs: Any
    scales: Any
    active: Any
    rest: Any
    check: Any
    table: Any = None  # the functions' addresses (integrator.function_table), filled in when the plant loads
    entries: Any = None  # the integrator entry points for this plant (core/specialise.py), filled in likewise

    @property
    def functions(self) -> tuple[Any, ...]:
        return (self.derive, self.rhs, self.outputs, self.scales, self.active, self.rest, self.check)


class PlantModel:
    """Base class of a plant. Subclasses set the class attributes and `_load_kernel()`."""

    id: ClassVar[str] = ""
    title: ClassVar[str] = ""
    seed: ClassVar[str] = ""
    params: ClassVar[tuple[ParamSpec, ...]] = ()
    states: ClassVar[tuple[StateSpec, ...]] = ()
    inputs: ClassVar[tuple[Signal, ...]] = ()
    outputs: ClassVar[tuple[Signal, ...]] = ()
    hooks: ClassVar[tuple[HookSpec, ...]] = ()
    phases: ClassVar[tuple[str, ...]] = ("all",)
    envelope: ClassVar[Mapping[str, tuple[float, float]]] = {}
    namespace: ClassVar[str] = ""  # ROS namespace of its topics (default: the plant id)
    config_file: ClassVar[str] = ""  # bundled model YAML in config/ (empty: the specs' nominals)
    profiles: ClassVar[Mapping[str, Callable[..., tuple[np.ndarray, dict[str, np.ndarray]]]]] = {}
    sim_columns: ClassVar[tuple[str, ...]] = ()  # outputs `clutch-sim simulate` writes (empty: all)
    derived: ClassVar[Mapping[str, Callable[[Mapping[str, float]], float]]] = {}  # derived quantities by name
    state_outputs: ClassVar[tuple[str, ...] | None] = None  # outputs in the nodes' state vector (None: every
    #   output that is neither measured nor has a topic of its own)

    solver_defaults: ClassVar[Mapping[str, float | int | bool]] = {}  # the plant's own solver settings (the model
    #   YAML's `solver:` keys override them)
    specialise: ClassVar[bool] = False  # compile the integrator with this plant's functions bound
    #   (direct, inlinable calls: ~20 % faster, one extra cold compile of ~40 s; core/specialise.py)
    _kernel: PlantKernel | None = None

    # ---- kernel ------------------------------------------------------------------------------
    @property
    def kernel(self) -> PlantKernel:
        if self._kernel is None:
            from dataclasses import replace

            from . import integrator
            from .integrator import function_table
            from .specialise import entry_points

            k = self._load_kernel()
            entries = entry_points(self.id, k.functions) if self.specialise else None
            type(self)._kernel = replace(k, table=function_table(k.functions), entries=entries or integrator)
        assert self._kernel is not None
        return self._kernel

    def _load_kernel(self) -> PlantKernel:
        raise NotImplementedError

    # ---- names -------------------------------------------------------------------------------
    @classmethod
    def param_names(cls) -> tuple[str, ...]:
        return tuple(p.name for p in cls.params)

    @classmethod
    def param_index(cls) -> dict[str, int]:
        return {p.name: k for k, p in enumerate(cls.params)}

    @classmethod
    def hook_index(cls) -> dict[str, int]:
        return {h.name: k for k, h in enumerate(cls.hooks)}

    @classmethod
    def input_index(cls) -> dict[str, int]:
        return {s.name: k for k, s in enumerate(cls.inputs)}

    @classmethod
    def output_index(cls) -> dict[str, int]:
        return {s.name: k for k, s in enumerate(cls.outputs)}

    @classmethod
    def state_output_names(cls) -> tuple[str, ...]:
        """The outputs the nodes publish together as the plant's state vector."""
        if cls.state_outputs is not None:
            return cls.state_outputs
        return tuple(s.name for s in cls.outputs if not s.measured and not s.topic)

    @classmethod
    def measured_outputs(cls) -> tuple[Signal, ...]:
        return tuple(s for s in cls.outputs if s.measured)

    @classmethod
    def command_inputs(cls) -> tuple[Signal, ...]:
        return tuple(s for s in cls.inputs if s.role == "command")

    @classmethod
    def nominal_values(cls) -> dict[str, float]:
        return {p.name: float(p.nominal) for p in cls.params}

    @classmethod
    def spec(cls, name: str) -> ParamSpec:
        for p in cls.params:
            if p.name == name:
                return p
        raise ConfigError(f"plant {cls.id}: unknown parameter '{name}'")

    # ---- behaviour a plant may refine ---------------------------------------------------------
    def label_phases(
        self,
        t: np.ndarray,
        inputs: Mapping[str, np.ndarray],
        outputs: Mapping[str, np.ndarray],
        params: Mapping[str, float],
    ) -> np.ndarray:
        """Phase index (into `phases`) per sample; the default is one phase for the whole trace."""
        return np.zeros(np.asarray(t).size, dtype=np.int64)

    def validate(self, values: Mapping[str, float]) -> str:
        """A problem with a relation between parameter values ("" when there is none)."""
        return ""

    def default_input(self, signal: Signal, params: Mapping[str, float]) -> float:
        """Value of an input a log does not carry: the condition's parameter, else 0."""
        if signal.default_param:
            return float(params[signal.default_param])
        return 0.0

    def describe(self) -> dict[str, Any]:
        """The plant's declaration as plain data (docs, `clutch-sim plants`)."""
        return {
            "id": self.id,
            "title": self.title,
            "seed": self.seed,
            "params": [p.__dict__ for p in self.params],
            "states": [s.__dict__ for s in self.states],
            "inputs": [s.__dict__ for s in self.inputs],
            "outputs": [s.__dict__ for s in self.outputs],
            "hooks": [h.__dict__ for h in self.hooks],
            "phases": list(self.phases),
            "envelope": dict(self.envelope),
        }


@dataclass
class Hooks:
    """The hook vector of one plant, written by effects by name (`hooks["G_leak"] = 1e-11`)."""

    plant: type[PlantModel] | PlantModel
    values: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def __post_init__(self) -> None:
        if self.values.size == 0:
            self.values = np.zeros(max(len(self.plant.hooks), 1))
        self._index = self.plant.hook_index()

    def __setitem__(self, name: str, value: float) -> None:
        k = self._index.get(name)
        if k is None:
            raise ConfigError(f"plant {self.plant.id} has no hook '{name}' (hooks: {', '.join(self._index) or 'none'})")
        self.values[k] = float(value)

    def __getitem__(self, name: str) -> float:
        return float(self.values[self._index[name]])

    def __contains__(self, name: object) -> bool:
        return name in self._index


def signal_names(signals: Sequence[Signal]) -> tuple[str, ...]:
    return tuple(s.name for s in signals)
