"""The missing-physics effect interface.

An effect augments a plant's one physics core; it never copies it. It may act in three places:

1. `apply_hooks(values, hooks)`: set in-loop hooks of the plant's compiled kernel by name
   (`hooks["G_leak"] = ...`; the plant declares its hooks, e.g. the wet clutch's spool friction, leakage,
   supply line, valve-to-clutch line, entrained air, seal friction);
2. `transform_input(values, t, u)`: change a command input the plant sees (dead time, deadband, lag) — every
   command input whose unit is `input_unit` ("*": any unit);
3. `transform_output(values, t, y)`: change what a sensor reports (sensor lag) — every measured output whose
   unit is `output_unit` ("*": any unit).

Effects are classes (one per catalogue entry, registered by id) or, for one signal transform with bounds that
follow the data, `SignalEffect` instances (the bring-your-own catalogue, byom/effects.py): the same interface.

Which plants an effect applies to follows from what it needs: the hooks it writes (`hooks`), the signals it
transforms (`input_unit` / `output_unit`), and optionally an explicit list `plants`. The real-time stepper
streams the transforms sample by sample (`input_stream` / `output_stream`, with the same discretisation as the
array forms; a test checks that they agree).

Implementer contract:

1. `id` is a short snake_case identifier, unique in the registry (it is the key in YAML `effects:`).
2. `params` lists 1-3 `EffectParam`s (`core.bounded.Bounded`) with physically meaningful units and bounds (min < default < max).
3. The three methods are pure functions of their arguments; the defaults do nothing.
4. With every parameter at its "off" value the effect must leave the nominal plant unchanged.
5. The module docstring states the physics, the seed it comes from and what it looks like in a log.
6. `nests` names simpler catalogue effects this one reproduces with some of its parameters fixed (a sensor
   lag with no lag share is a pure delay, i.e. a dead time): the diagnosis then prefers the simpler one
   unless the extra freedom is very strongly evidenced.
7. `look_alikes(values, uncertainty)` names other catalogue effects that leave the same logs as this one, or as
   a part of it, with their equivalent values and why (a command dead time and a pure sensor latency, for a
   time-invariant plant seen through its pressure only): the report then says the logs cannot tell them apart.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Callable, ClassVar, Mapping, Sequence

import numpy as np

from ...errors import ConfigError
from ..bounded import Bounded
from ._discrete import IDENTITY, Stream

if TYPE_CHECKING:
    from ..protocol import Hooks, PlantModel, Signal

__all__ = ["EffectParam", "Effect", "SignalEffect"]


#: an effect's parameter is the package's one bounded-parameter type (its value is the effect's default)
EffectParam = Bounded


class Effect:
    """Base class of a missing-physics plug-in (see the module docstring for the contract)."""

    id: ClassVar[str] = ""
    title: ClassVar[str] = ""
    seed: ClassVar[str] = ""
    params: ClassVar[tuple[EffectParam, ...]] = ()
    nests: ClassVar[dict[str, dict[str, float]]] = {}  # simpler effect id -> the parameter values that reduce to it
    plants: ClassVar[tuple[str, ...]] = ()  # plant ids it is meant for (empty: any that has what it needs)
    hooks: ClassVar[tuple[str, ...]] = ()  # plant hooks it writes
    input_unit: ClassVar[str | None] = None  # it transforms the command inputs with this unit ("*": any)
    output_unit: ClassVar[str | None] = None  # it transforms the measured outputs with this unit ("*": any)

    def apply_hooks(self, values: Mapping[str, float], hooks: "Hooks") -> None:  # noqa: B027 - optional hook
        """Write the plant's in-loop hooks by name (in place)."""

    def transform_input(self, values: Mapping[str, float], t: np.ndarray, u: np.ndarray) -> np.ndarray:
        return u

    def transform_output(self, values: Mapping[str, float], t: np.ndarray, y: np.ndarray) -> np.ndarray:
        return y

    def input_stream(self, values: Mapping[str, float]) -> Stream:
        """`transform_input` sample by sample (real-time stepper)."""
        return IDENTITY

    def output_stream(self, values: Mapping[str, float]) -> Stream:
        """`transform_output` sample by sample (real-time stepper)."""
        return IDENTITY

    # which plants and signals -----------------------------------------------------------------
    def acts_on_input(self, signal: "Signal") -> bool:
        return signal.role == "command" and self.input_unit is not None and self.input_unit in ("*", signal.unit)

    def acts_on_output(self, signal: "Signal") -> bool:
        return signal.measured and self.output_unit is not None and self.output_unit in ("*", signal.unit)

    def not_applicable(self, plant: "PlantModel") -> str:
        """Why this effect cannot act on `plant` ("" when it can)."""
        if self.plants and plant.id not in self.plants:
            return f"meant for {', '.join(self.plants)}"
        missing = [h for h in self.hooks if h not in plant.hook_index()]
        if missing:
            return f"the plant has no hook {', '.join(missing)}"
        if self.input_unit is not None and not any(self.acts_on_input(s) for s in plant.inputs):
            return f"the plant has no command input in {self.input_unit}"
        if self.output_unit is not None and not any(self.acts_on_output(s) for s in plant.outputs):
            return f"the plant has no measured output in {self.output_unit}"
        return ""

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

    def look_alikes(
        self, values: Mapping[str, float], uncertainty: Mapping[str, Mapping[str, Any]]
    ) -> dict[str, tuple[dict[str, float], str]]:
        """Catalogue effects that leave the same logs as these fitted values (or as a part of them): effect id ->
        (its equivalent values, why). `uncertainty` holds the fit's per-parameter intervals (ci95_reaches_min /
        _max), so that a part the fit cannot tell from zero is not offered. None by default."""
        return {}

    def describe(self, values: Mapping[str, float]) -> str:
        return ", ".join(f"{p.name} = {values.get(p.name, p.default):.4g} {p.unit}" for p in self.params)


class SignalEffect(Effect):
    """An effect that is ONE signal transform given as a function, not a subclass: `apply(x, t, values)` on the
    command input (`where="input"`, any unit) or on the measured output (`where="output"`).

    Its parameters may follow the data: `params` is a sequence of `Bounded` or a function of a data scale
    (sample period, duration, input range...) that `bind(scale)` turns into concrete bounds, so one catalogue
    fits a 1 kHz clutch log and a 50 Hz bench staircase. The bring-your-own catalogue is made of these
    (byom/effects.py; `byom.Effect` is this class). They have no sample-by-sample stream (identity): the
    real-time nodes run the plants' own effects, not a byom model.
    """

    def __init__(
        self,
        id: str,
        title: str,
        where: str,
        apply: Callable[[np.ndarray, np.ndarray, Mapping[str, float]], np.ndarray],
        params: Sequence[Bounded] | Callable[[Any], Sequence[Bounded]] = (),
        physics: str = "",
        explain: Callable[[Mapping[str, float], Any], str] | None = None,
        make_apply: Callable[[Any], Callable[[np.ndarray, np.ndarray, Mapping[str, float]], np.ndarray]] | None = None,
    ) -> None:
        if not isinstance(id, str) or not id.isidentifier():
            raise ConfigError(f"effect id {id!r} is not an identifier")
        if where not in ("input", "output"):
            raise ConfigError(f"effect {id}: where must be 'input' or 'output', got {where!r}")
        # instance values of the class-level declarations of Effect
        vars(self).update(
            id=id,
            title=title,
            input_unit="*" if where == "input" else None,
            output_unit="*" if where == "output" else None,
        )
        self.where = where
        self.apply = apply
        self.physics = physics
        self.explain = explain
        self.make_apply = make_apply
        self._params = params

    def __repr__(self) -> str:
        return f"SignalEffect({self.id!r}, where={self.where!r})"

    # the one effect interface ------------------------------------------------------------------
    def transform_input(self, values: Mapping[str, float], t: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.asarray(self.apply(u, t, values), dtype=np.float64) if self.where == "input" else u

    def transform_output(self, values: Mapping[str, float], t: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.asarray(self.apply(y, t, values), dtype=np.float64) if self.where == "output" else y

    # parameters bound to the data ----------------------------------------------------------------
    def bind(self, scale: Any) -> "SignalEffect":
        """A copy with concrete parameters (bounds from the data scale) and the transform built for it."""
        ps = tuple(self._params(scale)) if callable(self._params) else tuple(self._params)
        if not 1 <= len(ps) <= 3:
            raise ConfigError(f"effect {self.id}: needs 1-3 parameters, has {len(ps)}")
        apply = self.make_apply(scale) if self.make_apply is not None else self.apply
        return SignalEffect(self.id, self.title, self.where, apply, ps, self.physics, self.explain)

    @property
    def bound_params(self) -> tuple[Bounded, ...]:
        if callable(self._params):
            raise ConfigError(f"effect {self.id}: call bind(scale) before use")
        return tuple(self._params)

    @property
    def params(self) -> tuple[Bounded, ...]:  # type: ignore[override]
        return self.bound_params

    def defaults(self) -> dict[str, float]:  # type: ignore[override]
        return {p.name: p.value for p in self.bound_params}

    def param(self, name: str) -> Bounded:  # type: ignore[override]
        for p in self.bound_params:
            if p.name == name:
                return p
        raise KeyError(name)

    def describe(self, values: Mapping[str, float], scale: Any = None) -> str:
        """One phrase: what was left out, with the fitted values and units."""
        if self.explain is not None:
            return self.explain(values, scale)
        vals = ", ".join(f"{p.name} = {values[p.name]:.3g} {p.unit}".rstrip() for p in self.bound_params)
        return f"{self.title} ({vals})"
