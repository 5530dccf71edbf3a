"""Typed model configuration: which plant, its parameter values, uncertain ranges, solver settings, effects.

`load_config(path)` reads a model YAML (`plant: <id>`, default `valve_clutch`; the bundled
`config/valve_clutch.yaml` when no path is given); unknown or missing keys raise `ConfigError` naming the
file and key. A YAML may omit `parameters` and `uncertain` entirely: the plant's declared nominal values and
uncertain ranges are used; when it gives `parameters`, it must give every one (no silent defaults).
"""

from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field, fields
from typing import Any, Iterator, Mapping

import numpy as np
import yaml

from ..errors import ConfigError
from .bounded import Bounded
from .protocol import PlantModel
from .registry import DEFAULT_PLANT, get_plant

__all__ = [
    "ParamValues",
    "PlantParams",
    "ParamRange",
    "SolverSettings",
    "ModelConfig",
    "load_config",
    "nominal_config",
    "config_from_dict",
    "default_config_path",
]


class ParamValues(Mapping[str, float]):
    """The values of one plant's parameters (immutable; attribute and item access, SI units).

    `to_array()` packs them in the plant's declared order: the float64 vector its compiled kernel takes
    (parameters are passed as arguments, never frozen as globals). Derived quantities a plant declares
    (`PlantModel.derived`, e.g. the wet clutch's prestress pressure `p_pre`) read as attributes too.
    """

    __slots__ = ("plant", "_values")
    plant: Any
    _values: dict[str, float]

    def __init__(self, plant: type[PlantModel] | PlantModel, values: Mapping[str, float]):
        object.__setattr__(self, "plant", plant)
        object.__setattr__(self, "_values", {n: float(values[n]) for n in plant.param_names()})

    def __getitem__(self, name: str) -> float:
        return self._values[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def __getattr__(self, name: str) -> float:
        values = object.__getattribute__(self, "_values")
        if name in values:
            return values[name]
        derived = getattr(object.__getattribute__(self, "plant"), "derived", {})
        if name in derived:
            return float(derived[name](values))
        raise AttributeError(f"plant parameters have no '{name}'")

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("ParamValues is immutable; use replace(**changes)")

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ParamValues) and self.plant.id == other.plant.id and self._values == other._values

    def __hash__(self) -> int:
        return hash((self.plant.id, tuple(self._values.items())))

    def __repr__(self) -> str:
        return f"ParamValues({self.plant.id}: {self._values})"

    def to_array(self) -> np.ndarray:
        return np.fromiter(self._values.values(), dtype=np.float64, count=len(self._values))

    def replace(self, **changes: float) -> "ParamValues":
        bad = set(changes) - set(self._values)
        if bad:
            raise ConfigError(f"unknown {self.plant.id} parameter(s) {sorted(bad)}")
        return ParamValues(self.plant, {**self._values, **{k: float(v) for k, v in changes.items()}})


#: the name the wet-clutch code has always used for its parameter set
PlantParams = ParamValues


#: the range within which an uncertain parameter may be calibrated (its value: the configured nominal)
ParamRange = Bounded


@dataclass(frozen=True)
class SolverSettings:
    substeps: int = 1
    max_halvings: int = 8
    newton_tol: float = 1e-3
    newton_max_iter: int = 10
    jacobian_reuse: bool = False  # keep a step's Jacobian/LU while Newton converges with it (large plants)
    local_error_tol: float = 0.0  # > 0: halve steps whose local error exceeds this many absolute tolerances

    def __post_init__(self) -> None:
        if not (1 <= self.substeps <= 40):
            raise ConfigError(f"solver.substeps must be 1..40, got {self.substeps}")
        if not (0 <= self.max_halvings <= 20):
            raise ConfigError(f"solver.max_halvings must be 0..20, got {self.max_halvings}")
        if not (0 < self.newton_tol < 1):
            raise ConfigError(f"solver.newton_tol must be in (0, 1), got {self.newton_tol}")
        if not (2 <= self.newton_max_iter <= 100):
            raise ConfigError(f"solver.newton_max_iter must be 2..100, got {self.newton_max_iter}")
        if not (0.0 <= self.local_error_tol < 1e12):
            raise ConfigError(f"solver.local_error_tol must be >= 0 (0: off), got {self.local_error_tol}")


@dataclass(frozen=True)
class ModelConfig:
    """Everything that defines a model: the plant, its parameter values, uncertain ranges, solver, effects."""

    params: ParamValues
    uncertain: Mapping[str, ParamRange]
    solver: SolverSettings = field(default_factory=SolverSettings)
    effects: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    source: str = "<memory>"

    @property
    def plant_id(self) -> str:
        return self.params.plant.id

    @property
    def plant(self) -> PlantModel:
        return get_plant(self.plant_id)

    def with_params(self, **changes: float) -> "ModelConfig":
        return dataclasses.replace(self, params=self.params.replace(**changes))

    def with_effects(self, effects: Mapping[str, Mapping[str, float]]) -> "ModelConfig":
        return dataclasses.replace(self, effects={k: dict(v) for k, v in effects.items()})

    def to_dict(self) -> dict[str, Any]:
        return {
            "plant": self.plant_id,
            "parameters": {n: float(v) for n, v in self.params.items()},
            "uncertain": {n: {"min": r.min, "max": r.max} for n, r in self.uncertain.items()},
            "solver": dataclasses.asdict(self.solver),
            "effects": {k: {pk: float(pv) for pk, pv in v.items()} for k, v in self.effects.items()},
        }

    def save(self, path: str, header: str = "") -> None:
        with open(path, "w", encoding="utf-8") as fh:
            if header:
                fh.write("".join(f"# {line}\n" for line in header.splitlines()))
            yaml.safe_dump(self.to_dict(), fh, sort_keys=False)


def default_config_path(plant_id: str | None = None) -> str:
    """A plant's bundled model YAML: the installed share directory, else the source tree's config/."""
    plant = get_plant(plant_id)
    name = plant.config_file
    if not name:
        raise ConfigError(f"plant '{plant.id}' has no bundled config file (its declared nominal values are used)")
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, "..", "..", "config", name)]
    try:  # installed as a ROS package (colcon or pip data_files)
        from ament_index_python.packages import get_package_share_directory

        candidates.append(os.path.join(get_package_share_directory("clutch_sim_ros"), "config", name))
    except Exception:  # noqa: BLE001 - no ament index: fall back to the source tree
        pass
    import sys

    candidates.append(os.path.join(sys.prefix, "share", "clutch_sim_ros", "config", name))
    for c in candidates:
        if os.path.isfile(c):
            return os.path.normpath(c)
    raise ConfigError(f"bundled config/{name} not found (is clutch_sim_ros installed?)")


def nominal_config(plant_id: str | None = None) -> ModelConfig:
    """A plant's nominal model: its bundled YAML when it has one, else its declared specs."""
    plant = get_plant(plant_id)
    if plant.config_file:
        return load_config(default_config_path(plant.id))
    return config_from_dict({"plant": plant.id}, src=f"<plant {plant.id}>")


def _number(src: str, key: str, value: Any) -> float:
    if isinstance(value, str):  # YAML 1.1 reads exponents without a dot/sign (1.6e9) as strings
        try:
            value = float(value)
        except ValueError:
            pass
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{src}: {key}: expected a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{src}: {key}: must be finite, got {value!r}")
    return v


def _check_keys(src: str, where: str, got: Mapping[str, Any], allowed: set[str], required: set[str]) -> None:
    unknown = sorted(set(got) - allowed)
    if unknown:
        raise ConfigError(
            f"{src}: unknown key '{where}{unknown[0]}'"
            + (f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else "")
        )
    missing = sorted(required - set(got))
    if missing:
        raise ConfigError(
            f"{src}: missing key '{where}{missing[0]}'"
            + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else "")
        )


def config_from_dict(data: Mapping[str, Any], src: str = "<memory>") -> ModelConfig:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{src}: top level must be a mapping")
    _check_keys(src, "", data, {"plant", "parameters", "uncertain", "solver", "effects"}, set())
    try:
        plant = get_plant(str(data.get("plant") or DEFAULT_PLANT))
    except ConfigError as exc:
        raise ConfigError(f"{src}: plant: {exc}") from None
    names = plant.param_names()
    praw = data.get("parameters")
    if praw is None:
        values = plant.nominal_values()
    else:
        if not isinstance(praw, Mapping):
            raise ConfigError(f"{src}: parameters: must be a mapping")
        _check_keys(src, "parameters.", praw, set(names), set(names))
        values = {n: _number(src, f"parameters.{n}", praw[n]) for n in names}
    for spec in plant.params:
        spec.check(values[spec.name], src)
    _check_plant_rules(plant, values, src)
    params = ParamValues(plant, values)

    if "uncertain" in data:
        uraw = data["uncertain"] or {}
        if not isinstance(uraw, Mapping):
            raise ConfigError(f"{src}: uncertain: must be a mapping")
    else:
        uraw = {p.name: {"min": p.range[0], "max": p.range[1]} for p in plant.params if p.range is not None}
    uncertain: dict[str, ParamRange] = {}
    for name, rng in uraw.items():
        if name not in values:
            raise ConfigError(f"{src}: unknown key 'uncertain.{name}' (not a {plant.id} parameter)")
        if not isinstance(rng, Mapping):
            raise ConfigError(f"{src}: uncertain.{name}: expected {{min: .., max: ..}}")
        _check_keys(src, f"uncertain.{name}.", rng, {"min", "max"}, {"min", "max"})
        lo, hi = _number(src, f"uncertain.{name}.min", rng["min"]), _number(src, f"uncertain.{name}.max", rng["max"])
        if not lo < hi:
            raise ConfigError(f"{src}: uncertain.{name}: need min < max, got [{lo}, {hi}]")
        val = values[name]
        if not (lo <= val <= hi):
            raise ConfigError(f"{src}: parameters.{name} = {val} lies outside uncertain range [{lo}, {hi}]")
        uncertain[name] = Bounded(name, val, lo, hi, plant.spec(name).unit)

    sraw = data.get("solver") or {}
    sfields = {f.name: f for f in fields(SolverSettings)}
    _check_keys(src, "solver.", sraw, set(sfields), set())
    skw: dict[str, Any] = dict(plant.solver_defaults)
    for k, v in sraw.items():
        if sfields[k].type in ("bool", bool):
            if not isinstance(v, bool):
                raise ConfigError(f"{src}: solver.{k} must be true or false, got {v!r}")
            skw[k] = v
            continue
        num = _number(src, f"solver.{k}", v)
        skw[k] = int(num) if sfields[k].type in ("int", int) else num
    solver = SolverSettings(**skw)

    eraw = data.get("effects") or {}
    if not isinstance(eraw, Mapping):
        raise ConfigError(f"{src}: effects: must be a mapping of effect id to parameters")
    effects: dict[str, dict[str, float]] = {}
    for eid, eparams in eraw.items():
        eparams = eparams or {}
        if not isinstance(eparams, Mapping):
            raise ConfigError(f"{src}: effects.{eid}: must be a mapping of parameter to value")
        effects[str(eid)] = {str(k): _number(src, f"effects.{eid}.{k}", v) for k, v in eparams.items()}
    cfg = ModelConfig(params=params, uncertain=uncertain, solver=solver, effects=effects, source=src)
    if effects:  # validated against the effect registry (names, parameter keys, bounds, the plant)
        from .effects import validate_effects

        validate_effects(effects, src, plant)
    return cfg


def _check_plant_rules(plant: PlantModel, values: Mapping[str, float], src: str) -> None:
    """Relations between parameters a plant declares (`PlantModel.validate`)."""
    problem = plant.validate(values)
    if problem:
        raise ConfigError(f"{src}: parameters: {problem}")


def load_config(path: str | None = None, plant: str | None = None) -> ModelConfig:
    """Load a model YAML; `None` loads the nominal model of `plant` (default: the wet clutch)."""
    if path is None:
        return nominal_config(plant)
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"{path}{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    cfg = config_from_dict(data, src=path)
    if plant is not None and get_plant(plant).id != cfg.plant_id:
        raise ConfigError(f"{path}: plant: the file models '{cfg.plant_id}', but '{plant}' was asked for")
    return cfg
