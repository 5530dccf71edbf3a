"""The missing-physics effect interface.

An effect augments the one physics core; it never copies it. It may act in three places:

1. `apply_hooks(values, aug)`: set in-loop augmentation hooks of the compiled kernel (core/kernel.py
   `AUG_*`: spool friction, leakage, supply line, valve-to-clutch line, entrained air, seal friction);
2. `transform_input(values, t, current)`: change the current the valve sees (dead time, deadband, lag);
3. `transform_output(values, t, pressure)`: change what the pressure sensor reports (sensor lag).

Implementer contract:

1. `id` is a short snake_case identifier, unique in the registry (it is the key in YAML `effects:`).
2. `params` lists 1-3 `EffectParam`s with physically meaningful units and bounds (min < default < max).
3. The three methods are pure functions of their arguments; the defaults do nothing.
4. With every parameter at its "off" value the effect must leave the nominal plant unchanged.
5. The module docstring states the physics, the seed it comes from and what it looks like in a log.
6. `nests` names simpler catalogue effects this one reproduces with some of its parameters fixed (a sensor
   lag with no lag share is a pure delay, i.e. a dead time): the diagnosis then prefers the simpler one
   unless the extra freedom is very strongly evidenced.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Mapping

import numpy as np

__all__ = ["EffectParam", "Effect"]


@dataclass(frozen=True)
class EffectParam:
    name: str
    default: float
    min: float
    max: float
    unit: str
    doc: str = ""
    log_scale: bool = False   # fit in log space (parameters spanning decades)


class Effect:
    """Base class of a missing-physics plug-in (see the module docstring for the contract)."""

    id: ClassVar[str] = ""
    title: ClassVar[str] = ""
    seed: ClassVar[str] = ""
    params: ClassVar[tuple[EffectParam, ...]] = ()
    nests: ClassVar[dict[str, dict[str, float]]] = {}   # simpler effect id -> the parameter values that reduce to it

    def apply_hooks(self, values: Mapping[str, float], aug: np.ndarray) -> None:  # noqa: B027 - optional hook
        """Write kernel augmentation hooks (in place)."""

    def transform_input(self, values: Mapping[str, float], t: np.ndarray, current: np.ndarray) -> np.ndarray:
        return current

    def transform_output(self, values: Mapping[str, float], t: np.ndarray, pressure: np.ndarray) -> np.ndarray:
        return pressure

    # helpers --------------------------------------------------------------------------------
    @classmethod
    def defaults(cls) -> dict[str, float]:
        return {p.name: p.default for p in cls.params}

    @classmethod
    def param(cls, name: str) -> EffectParam:
        for p in cls.params:
            if p.name == name:
                return p
        raise KeyError(name)

    def reduce_to(self, simpler: str, values: Mapping[str, float]) -> dict[str, float]:
        """The `nests` effect `simpler`'s values equivalent to these values with the nesting ones fixed."""
        raise KeyError(simpler)

    def describe(self, values: Mapping[str, float]) -> str:
        return ", ".join(f"{p.name} = {values.get(p.name, p.default):.4g} {p.unit}" for p in self.params)
