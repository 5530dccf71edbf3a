"""Operating phases of a trace, for per-phase NRMSE and for saying where a residual shows.

Each plant labels its own phases (`PlantModel.phases`, `PlantModel.label_phases`); the wet clutch's are
rest / fill / stroke / engagement / hold / release (plants/valve_clutch/phases.py). The names below are the
wet clutch's, kept for the analysis code that reads them directly.
"""

from __future__ import annotations

from typing import Mapping, Sequence

import numpy as np

from ..core.protocol import PlantModel
from ..plants.valve_clutch import phases as _clutch
from ..plants.valve_clutch.phases import PHASES, command_direction, phase_names

__all__ = ["PHASES", "label_phases", "command_direction", "segments", "phase_names", "plant_phases", "names_of"]


def names_of(params: Mapping[str, float]) -> tuple[str, ...]:
    """The phase names of the plant these parameters belong to."""
    plant = getattr(params, "plant", None)
    return tuple(plant.phases) if plant is not None else PHASES


def label_phases(
    t: np.ndarray,
    command: np.ndarray,
    y_sim: np.ndarray,
    params: Mapping[str, float],
    output: str | None = None,
    inputs: Mapping[str, np.ndarray] | None = None,
) -> np.ndarray:
    """Phase index per sample (into names_of(params)) from the first command input (or every input, `inputs`)
    and the judged output `y_sim` (the signal `output`; default the plant's first measured output)."""
    plant = getattr(params, "plant", None)
    if plant is None or plant.id == "valve_clutch":
        return _clutch.label_phases(t, command, y_sim, params)
    if inputs is None:
        inputs = {plant.command_inputs()[0].name if plant.command_inputs() else "": command}
    return plant_phases(plant, t, inputs, {output or plant.measured_outputs()[0].name: y_sim}, params)


def plant_phases(
    plant: PlantModel,
    t: np.ndarray,
    inputs: Mapping[str, np.ndarray],
    outputs: Mapping[str, np.ndarray],
    params: Mapping[str, float],
) -> np.ndarray:
    """Phase index (into plant.phases) per sample, by the plant's own rule."""
    return np.asarray(plant.label_phases(t, inputs, outputs, params), dtype=np.int64)


def segments(labels: np.ndarray, names: Sequence[str] = PHASES) -> list[tuple[str, int, int]]:
    """Runs of one phase: (name, first index, last index + 1)."""
    out: list[tuple[str, int, int]] = []
    if labels.size == 0:
        return out
    start = 0
    for k in range(1, labels.size + 1):
        if k == labels.size or labels[k] != labels[start]:
            out.append((names[int(labels[start])], start, k))
            start = k
    return out
