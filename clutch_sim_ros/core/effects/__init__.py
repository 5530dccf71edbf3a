"""Missing-physics effect plug-ins and their registry.

The registry maps an effect id to ("module", "Class"), imported only when asked for (python-can's
BACKENDS pattern); third-party effects register through the `clutch_sim_ros.effects` entry-point group.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Mapping

from ...errors import ConfigError
from ..plugins import load_entry_points
from .base import Effect, EffectParam

if TYPE_CHECKING:
    from ..protocol import PlantModel

__all__ = ["Effect", "EffectParam", "EFFECTS", "get_effect", "effect_ids", "effects_for", "validate_effects"]

# id -> (module, class). Filled in by the effect catalogue (core/effects/catalogue.py).
EFFECTS: dict[str, tuple[str, str]] = {}

try:
    from .catalogue import CATALOGUE as _CATALOGUE  # noqa: F401

    EFFECTS.update(_CATALOGUE)
except ImportError:  # catalogue not present yet
    pass


load_entry_points("clutch_sim_ros.effects", EFFECTS)
_cache: dict[str, Effect] = {}


def effect_ids() -> list[str]:
    return sorted(EFFECTS)


def get_effect(effect_id: str) -> Effect:
    if effect_id in _cache:
        return _cache[effect_id]
    if effect_id not in EFFECTS:
        raise ConfigError(f"unknown effect '{effect_id}' (known: {', '.join(effect_ids()) or 'none'})")
    mod, cls = EFFECTS[effect_id]
    try:
        obj = getattr(importlib.import_module(mod), cls)()
    except Exception as exc:  # noqa: BLE001
        raise ConfigError(f"effect '{effect_id}' could not be loaded from {mod}:{cls} ({exc})") from None
    _cache[effect_id] = obj
    return obj


def effects_for(plant: "PlantModel") -> list[str]:
    """The catalogue effects that can act on `plant` (its hooks and signals)."""
    return [e for e in effect_ids() if not get_effect(e).not_applicable(plant)]


def validate_effects(
    effects: Mapping[str, Mapping[str, float]], src: str = "<memory>", plant: "PlantModel | None" = None
) -> None:
    for eid, values in effects.items():
        try:
            eff = get_effect(eid)
        except ConfigError as exc:
            raise ConfigError(f"{src}: effects.{eid}: {exc}") from None
        why = eff.not_applicable(plant) if plant is not None else ""
        if why and plant is not None:
            raise ConfigError(f"{src}: effects.{eid}: does not apply to plant {plant.id}: {why}")
        names = {p.name for p in eff.params}
        for k, v in values.items():
            if k not in names:
                raise ConfigError(f"{src}: unknown key 'effects.{eid}.{k}' (parameters: {', '.join(sorted(names))})")
            p = eff.param(k)
            if not (p.min <= v <= p.max):
                raise ConfigError(f"{src}: effects.{eid}.{k} = {v} lies outside [{p.min}, {p.max}] {p.unit}")
