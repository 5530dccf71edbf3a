"""The one bounded-parameter type: a named value with the bounds a fit must respect.

Every fitted quantity in the package is a `Bounded`: a plant's uncertain parameter (bounds from the model
YAML's `uncertain:` ranges), an effect's parameter (`Effect.params`, the value is its default), a
bring-your-own model's parameter (`byom.Param` is this type). The fits work in a unit coordinate z in [0, 1]
across the bounds, so one finite-difference step and one trust region suit every parameter:

* `lin`: value = min + z (max - min);
* `log`: log-spaced, for parameters spanning decades (time constants, frequencies; needs min > 0);
* `sq`:  value = min + z^2 (max - min), resolving small strengths near an off value at `min`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Any

from ..errors import ConfigError

__all__ = ["Bounded", "SCALES"]

SCALES = ("lin", "log", "sq")


@dataclass(frozen=True)
class Bounded:
    """`name` = `value` [`unit`] within [`min`, `max`]; `effect` names the effect it belongs to (None: a plant's
    or base model's own parameter). `log_scale=True` is shorthand for `scale="log"`."""

    name: str
    value: float
    min: float
    max: float
    unit: str = ""
    doc: str = ""
    log_scale: bool = False
    scale: str = field(default="lin", kw_only=True)
    effect: str | None = field(default=None, kw_only=True)

    def __post_init__(self) -> None:
        if self.log_scale and self.scale == "lin":  # the shorthand; an explicit other scale wins
            object.__setattr__(self, "scale", "log")
        object.__setattr__(self, "log_scale", self.scale == "log")
        where = f"parameter {self.key}"
        if not self.name.isidentifier():
            raise ConfigError(f"parameter name {self.name!r} is not an identifier")
        for attr in ("value", "min", "max"):
            v = getattr(self, attr)
            if not isinstance(v, (int, float)) or not math.isfinite(float(v)):
                raise ConfigError(f"{where}: {attr} must be a finite number, got {v!r}")
            object.__setattr__(self, attr, float(v))
        if not (self.min < self.max and self.min <= self.value <= self.max):
            raise ConfigError(
                f"{where}: need min < max and min <= value <= max, got min={self.min}, value={self.value}, "
                f"max={self.max}"
            )
        if self.scale not in SCALES:
            raise ConfigError(f"{where}: scale must be one of {', '.join(SCALES)}, got {self.scale!r}")
        if self.scale == "log" and self.min <= 0:
            raise ConfigError(f"{where}: log_scale needs min > 0, got {self.min}")

    # ------------------------------------------------------------------------------------------
    @property
    def key(self) -> str:
        """`name` for a plant parameter, `effect.name` for an effect's."""
        return self.name if self.effect is None else f"{self.effect}.{self.name}"

    @property
    def default(self) -> float:
        """The value (an effect's default: its name in the effect contract)."""
        return self.value

    def from_unit(self, z: float) -> float:
        """Unit coordinate z (clipped into [0, 1]) -> value."""
        z = min(max(float(z), 0.0), 1.0)
        if self.scale == "log":
            return float(math.exp(math.log(self.min) + z * (math.log(self.max) - math.log(self.min))))
        if self.scale == "sq":
            return float(self.min + z * z * (self.max - self.min))
        return float(self.min + z * (self.max - self.min))

    def to_unit(self, v: float) -> float:
        """Value (clipped into the bounds) -> unit coordinate z."""
        v = min(max(float(v), self.min), self.max)
        if self.scale == "log":
            return (math.log(v) - math.log(self.min)) / (math.log(self.max) - math.log(self.min))
        if self.scale == "sq":
            return math.sqrt((v - self.min) / (self.max - self.min))
        return (v - self.min) / (self.max - self.min)

    def slope(self, z: float) -> float:
        """d value / d z at z (the unit coordinate's local scale)."""
        z = min(max(float(z), 0.0), 1.0)
        if self.scale == "log":
            return self.from_unit(z) * (math.log(self.max) - math.log(self.min))
        if self.scale == "sq":
            return 2.0 * z * (self.max - self.min)
        return self.max - self.min

    def at_bound(self, z: float, tol: float) -> str:
        """'min' / 'max' when z lies within `tol` of that end, else ''."""
        return "min" if z <= tol else "max" if z >= 1.0 - tol else ""

    def replace(self, **changes: Any) -> "Bounded":
        """A copy with fields changed (e.g. `value=` the calibrated one, `effect=` an owner)."""
        return replace(self, **changes)
