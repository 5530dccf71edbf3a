"""The plant registry: plant id -> ("module", "Class"), imported only when asked for.

Third-party plants (a user's own rig) register through the `clutch_sim_ros.plants` entry-point group
(`my_rig = my_package.rig:MyRig`), or at run time with `register_plant(MyRig)` (tests, notebooks).
"""

from __future__ import annotations

import importlib

from ..errors import ConfigError
from .plugins import load_entry_points
from .protocol import PlantModel

__all__ = ["PLANTS", "DEFAULT_PLANT", "get_plant", "plant_ids", "register_plant"]

DEFAULT_PLANT = "valve_clutch"
PLANTS: dict[str, tuple[str, str]] = {
    "valve_clutch": ("clutch_sim_ros.plants.valve_clutch", "ValveClutch"),
    "amt_actuator": ("clutch_sim_ros.plants.amt_actuator", "AmtActuator"),
    "shift_hydraulics": ("clutch_sim_ros.plants.shift_hydraulics", "ShiftHydraulics"),
}
_cache: dict[str, PlantModel] = {}


load_entry_points("clutch_sim_ros.plants", PLANTS)


def register_plant(cls: type[PlantModel]) -> None:
    """Register a plant class by its id (replaces an earlier registration of the same id)."""
    if not (isinstance(cls, type) and issubclass(cls, PlantModel) and cls.id):
        raise ConfigError(f"register_plant: {cls!r} is not a PlantModel subclass with an id")
    _cache[cls.id] = cls()
    PLANTS[cls.id] = (cls.__module__, cls.__qualname__)


def plant_ids() -> list[str]:
    """The ids of the plants that can be loaded."""
    out = []
    for pid in sorted(PLANTS):
        try:
            get_plant(pid)
        except ConfigError:
            continue
        out.append(pid)
    return out


def get_plant(plant_id: str | None = None) -> PlantModel:
    pid = plant_id or DEFAULT_PLANT
    if pid in _cache:
        return _cache[pid]
    if pid not in PLANTS:
        raise ConfigError(f"unknown plant '{pid}' (known: {', '.join(sorted(PLANTS))})")
    mod, cls = PLANTS[pid]
    try:
        obj = getattr(importlib.import_module(mod), cls)()
    except Exception as exc:  # noqa: BLE001
        raise ConfigError(f"plant '{pid}' could not be loaded from {mod}:{cls} ({exc})") from None
    _cache[pid] = obj
    return obj
