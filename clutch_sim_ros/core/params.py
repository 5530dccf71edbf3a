"""Typed plant configuration: nominal parameters, uncertain ranges, solver settings, effects.

`load_config(path)` reads `config/valve_clutch.yaml`; unknown or missing keys raise `ConfigError`
naming the file and key. `PlantParams.to_array()` packs the parameters into the float64 vector the
compiled kernel takes (parameters are passed as arguments, never frozen as globals).
"""
from __future__ import annotations

import dataclasses
import math
import os
from dataclasses import dataclass, field, fields
from typing import Any, Mapping

import numpy as np
import yaml

from ..errors import ConfigError

__all__ = [
    "PlantParams",
    "ParamRange",
    "SolverSettings",
    "ModelConfig",
    "load_config",
    "default_config_path",
    "PARAM_NAMES",
    "PARAM_INDEX",
]


@dataclass(frozen=True)
class PlantParams:
    """Nominal plant of shared/plant-reference.md §4 (SI units, gauge pressures)."""

    rho: float
    beta: float
    dp_tr: float
    tau_f: float
    k_a: float
    k_b: float
    M_v: float
    K_e: float
    F_0: float
    c_v: float
    x_max: float
    K_stop: float
    D_stop: float
    A_C: float
    A_D: float
    V_C: float
    V_D: float
    G_C: float
    G_D: float
    w: float
    C_d: float
    A_leak: float
    A_p: float
    V_dead: float
    p_fill: float
    V0: float
    k_s: float
    F_r0: float
    k_r: float
    x_c: float
    k_pack: float
    w_s: float
    p_t: float
    p_s_nominal: float

    def to_array(self) -> np.ndarray:
        return np.array([getattr(self, n) for n in PARAM_NAMES], dtype=np.float64)

    def replace(self, **changes: float) -> "PlantParams":
        bad = set(changes) - set(PARAM_NAMES)
        if bad:
            raise ConfigError(f"unknown plant parameter(s) {sorted(bad)}")
        return dataclasses.replace(self, **changes)

    # Derived quantities of the reference (eq. N12), used by the controller feed-forward and reports.
    @property
    def p_pre(self) -> float:
        return self.F_r0 / self.A_p

    @property
    def p_con(self) -> float:
        return (self.F_r0 + self.k_r * self.x_c) / self.A_p


PARAM_NAMES: tuple[str, ...] = tuple(f.name for f in fields(PlantParams))
PARAM_INDEX: dict[str, int] = {n: k for k, n in enumerate(PARAM_NAMES)}


@dataclass(frozen=True)
class ParamRange:
    """Bounds within which an uncertain parameter may be calibrated."""

    name: str
    min: float
    max: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.min) and math.isfinite(self.max) and self.min < self.max):
            raise ConfigError(f"uncertain.{self.name}: need finite min < max, got [{self.min}, {self.max}]")


@dataclass(frozen=True)
class SolverSettings:
    substeps: int = 1
    max_halvings: int = 8
    newton_tol: float = 1e-3
    newton_max_iter: int = 10

    def __post_init__(self) -> None:
        if not (1 <= self.substeps <= 40):
            raise ConfigError(f"solver.substeps must be 1..40, got {self.substeps}")
        if not (0 <= self.max_halvings <= 20):
            raise ConfigError(f"solver.max_halvings must be 0..20, got {self.max_halvings}")
        if not (0 < self.newton_tol < 1):
            raise ConfigError(f"solver.newton_tol must be in (0, 1), got {self.newton_tol}")
        if not (2 <= self.newton_max_iter <= 100):
            raise ConfigError(f"solver.newton_max_iter must be 2..100, got {self.newton_max_iter}")


@dataclass(frozen=True)
class ModelConfig:
    """Everything that defines a model: base plant, uncertain ranges, solver, added effects."""

    params: PlantParams
    uncertain: Mapping[str, ParamRange]
    solver: SolverSettings = field(default_factory=SolverSettings)
    effects: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    source: str = "<memory>"

    def with_params(self, **changes: float) -> "ModelConfig":
        return dataclasses.replace(self, params=self.params.replace(**changes))

    def with_effects(self, effects: Mapping[str, Mapping[str, float]]) -> "ModelConfig":
        return dataclasses.replace(self, effects={k: dict(v) for k, v in effects.items()})

    def to_dict(self) -> dict[str, Any]:
        return {
            "parameters": {n: float(getattr(self.params, n)) for n in PARAM_NAMES},
            "uncertain": {n: {"min": r.min, "max": r.max} for n, r in self.uncertain.items()},
            "solver": dataclasses.asdict(self.solver),
            "effects": {k: {pk: float(pv) for pk, pv in v.items()} for k, v in self.effects.items()},
        }

    def save(self, path: str, header: str = "") -> None:
        with open(path, "w", encoding="utf-8") as fh:
            if header:
                fh.write("".join(f"# {line}\n" for line in header.splitlines()))
            yaml.safe_dump(self.to_dict(), fh, sort_keys=False)


def default_config_path() -> str:
    """The bundled config: the installed share directory, else the source tree's config/."""
    here = os.path.dirname(os.path.abspath(__file__))
    candidates = [os.path.join(here, "..", "..", "config", "valve_clutch.yaml")]
    try:  # installed as a ROS package (colcon or pip data_files)
        from ament_index_python.packages import get_package_share_directory

        candidates.append(os.path.join(get_package_share_directory("clutch_sim_ros"), "config", "valve_clutch.yaml"))
    except Exception:  # noqa: BLE001 - no ament index: fall back to the source tree
        pass
    import sys

    candidates.append(os.path.join(sys.prefix, "share", "clutch_sim_ros", "config", "valve_clutch.yaml"))
    for c in candidates:
        if os.path.isfile(c):
            return os.path.normpath(c)
    raise ConfigError("bundled config/valve_clutch.yaml not found (is clutch_sim_ros installed?)")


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
        raise ConfigError(f"{src}: unknown key '{where}{unknown[0]}'" + (f" (and {len(unknown) - 1} more)" if len(unknown) > 1 else ""))
    missing = sorted(required - set(got))
    if missing:
        raise ConfigError(f"{src}: missing key '{where}{missing[0]}'" + (f" (and {len(missing) - 1} more)" if len(missing) > 1 else ""))


def config_from_dict(data: Mapping[str, Any], src: str = "<memory>") -> ModelConfig:
    if not isinstance(data, Mapping):
        raise ConfigError(f"{src}: top level must be a mapping")
    _check_keys(src, "", data, {"parameters", "uncertain", "solver", "effects"}, {"parameters", "uncertain"})
    praw = data["parameters"]
    if not isinstance(praw, Mapping):
        raise ConfigError(f"{src}: parameters: must be a mapping")
    _check_keys(src, "parameters.", praw, set(PARAM_NAMES), set(PARAM_NAMES))
    values = {n: _number(src, f"parameters.{n}", praw[n]) for n in PARAM_NAMES}
    positive = set(PARAM_NAMES) - {"p_t"}
    for n in positive:
        if values[n] <= 0:
            raise ConfigError(f"{src}: parameters.{n}: must be > 0, got {values[n]}")
    if values["A_C"] <= values["A_D"]:
        raise ConfigError(f"{src}: parameters.A_C must exceed A_D (net feedback area), got {values['A_C']} <= {values['A_D']}")
    params = PlantParams(**values)

    uraw = data["uncertain"] or {}
    if not isinstance(uraw, Mapping):
        raise ConfigError(f"{src}: uncertain: must be a mapping")
    uncertain: dict[str, ParamRange] = {}
    for name, rng in uraw.items():
        if name not in PARAM_INDEX:
            raise ConfigError(f"{src}: unknown key 'uncertain.{name}' (not a plant parameter)")
        if not isinstance(rng, Mapping):
            raise ConfigError(f"{src}: uncertain.{name}: expected {{min: .., max: ..}}")
        _check_keys(src, f"uncertain.{name}.", rng, {"min", "max"}, {"min", "max"})
        r = ParamRange(name, _number(src, f"uncertain.{name}.min", rng["min"]), _number(src, f"uncertain.{name}.max", rng["max"]))
        val = values[name]
        if not (r.min <= val <= r.max):
            raise ConfigError(f"{src}: parameters.{name} = {val} lies outside uncertain range [{r.min}, {r.max}]")
        uncertain[name] = r

    sraw = data.get("solver") or {}
    sfields = {f.name: f for f in fields(SolverSettings)}
    _check_keys(src, "solver.", sraw, set(sfields), set())
    skw: dict[str, Any] = {}
    for k, v in sraw.items():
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
    if effects:  # validated against the effect registry (names, parameter keys, bounds)
        from .effects import validate_effects

        validate_effects(effects, src)
    return cfg


def load_config(path: str | None = None) -> ModelConfig:
    """Load a model YAML; `None` loads the bundled nominal plant."""
    path = path or default_config_path()
    try:
        with open(path, encoding="utf-8") as fh:
            data = yaml.safe_load(fh)
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such config file") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
        raise ConfigError(f"{path}{where}: not valid YAML ({getattr(exc, 'problem', exc)})") from None
    return config_from_dict(data, src=path)
