"""A bench log read for one plant's signals: which columns drive it, and its inputs as the plant takes them.

Each input signal comes from its column (`<name>_<unit>`, any unit suffix the codecs convert); a condition
input (the wet clutch's supply pressure) is the median of its column, else the metadata set point
`<name>_setpoint_<unit>` (bar accepted for Pa), else the plant's default. Used by the diagnosis
(analysis/dataset.py), `clutch-sim simulate` and the replay node alike.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from ..errors import CodecError
from .logdata import BenchLog

__all__ = ["required_columns", "log_inputs", "measured_outputs"]


def required_columns(plant: Any) -> tuple[str, ...]:
    """The columns a bench log must have to drive `plant`: time and its command inputs."""
    return ("time_s",) + tuple(s.column for s in plant.command_inputs())


def log_inputs(
    plant: Any,
    log: BenchLog,
    params: Mapping[str, float],
    path: str,
    overrides: Mapping[str, float] | None = None,
) -> dict[str, np.ndarray | float]:
    """A log's inputs for `plant`: command columns as logged, conditions as set points (median, metadata, default)."""
    inputs: dict[str, np.ndarray | float] = {}
    for sig in plant.inputs:
        if overrides and sig.name in overrides:
            inputs[sig.name] = float(overrides[sig.name])
        elif sig.column in log.columns:
            col = log.columns[sig.column]
            inputs[sig.name] = float(np.median(col)) if sig.role == "condition" else col
        elif sig.role == "condition":
            inputs[sig.name] = _setpoint(log, sig.name, sig.unit, plant.default_input(sig, params), path)
        else:
            raise CodecError(
                f"{path}: missing column '{sig.column}' (input {sig.name} of plant {plant.id}, "
                f"or the same quantity in another unit)"
            )
    return inputs


def measured_outputs(plant: Any, log: BenchLog) -> dict[str, np.ndarray]:
    """The plant's measured outputs that the log carries, by signal name."""
    return {s.name: log.columns[s.column] for s in plant.measured_outputs() if s.column in log.columns}


def _setpoint(log: BenchLog, name: str, unit: str, default: float, path: str) -> float:
    """A condition's set point from the metadata (`<name>_setpoint_<unit>`, bar accepted for Pa), else default."""
    keys = [(f"{name}_setpoint_{unit}", 1.0)] + ([(f"{name}_setpoint_bar", 1e5)] if unit == "Pa" else [])
    for key, fac in keys:
        if key in log.metadata:
            try:
                return float(log.metadata[key]) * fac
            except ValueError:
                raise CodecError(f"{path}: metadata '{key}' is not a number: {log.metadata[key]!r}") from None
    return float(default)
