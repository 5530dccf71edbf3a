"""Bench logs prepared for model comparison: what drives the plant and what its sensors measured (SI).

The diagnosis only needs what a plant is driven with (its command inputs, its operating conditions as set
points) and what it is judged on (its measured outputs); everything else in a log is ignored here. A log is
read for one plant: each input signal from its column (`<name>_<unit>`, any unit suffix), a condition input
(the wet clutch's supply pressure) as the median of its column, else the metadata set point
`<name>_setpoint_<unit>`, else the plant's default; the judged output is the plant's first measured output
the log carries (the wet clutch's `p_clutch_Pa`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..core.params import ModelConfig, load_config
from ..core.plant import Inputs
from ..core.protocol import PlantModel
from ..errors import CodecError, ConfigError
from ..io.benchlog import BenchLog, read_log
from ..io.plant_log import log_inputs, measured_outputs, required_columns

__all__ = ["LogData", "load_logs", "log_data", "plant_log_data", "log_inputs", "required_columns"]


@dataclass(frozen=True)
class LogData:
    """One bench log ready for simulation: inputs by signal name, the judged measured output, all at t."""

    path: str
    t: np.ndarray
    input_values: Mapping[str, np.ndarray]
    p_meas: np.ndarray  # the judged measured output (the wet clutch's clutch pressure)
    output: str = "p_clutch"  # its signal name
    plant_id: str = "valve_clutch"
    measured: Mapping[str, np.ndarray] = field(default_factory=dict)  # every measured output the log has
    conditions: Mapping[str, float] = field(default_factory=dict)  # condition inputs' set points

    @property
    def name(self) -> str:
        return os.path.basename(self.path)

    @property
    def span(self) -> float:
        """max - min of the measured output: the NRMSE normaliser (plant reference §7)."""
        return float(np.max(self.p_meas) - np.min(self.p_meas))

    @property
    def n(self) -> int:
        return int(self.t.size)

    @property
    def current(self) -> np.ndarray:
        """The first command input (the wet clutch's current command)."""
        if "current_cmd" in self.input_values:
            return self.input_values["current_cmd"]
        return next(iter(self.input_values.values()))

    @property
    def supply(self) -> float:
        """The wet clutch's supply set point (the first condition input's set point for other plants)."""
        if "p_supply" in self.conditions:
            return float(self.conditions["p_supply"])
        return float(next(iter(self.conditions.values()))) if self.conditions else float("nan")

    def inputs(self) -> Inputs:
        return Inputs.of(self.t, **self.input_values)


def plant_log_data(
    plant: PlantModel,
    path: str,
    t: np.ndarray,
    inputs: Mapping[str, np.ndarray | float],
    measured: Mapping[str, np.ndarray],
    output: str | None = None,
) -> LogData:
    """Build a LogData for `plant` from arrays (tests, truth generator), with the same checks as a file."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    if t.ndim != 1 or t.size < 20:
        raise CodecError(f"{path}: needs at least 20 samples to compare, has {t.size}")
    values: dict[str, np.ndarray] = {}
    conditions: dict[str, float] = {}
    for sig in plant.inputs:
        if sig.name not in inputs:
            continue
        v = inputs[sig.name]
        arr = np.full(t.size, float(v)) if np.ndim(v) == 0 else np.ascontiguousarray(v, dtype=np.float64)
        if arr.shape != t.shape:
            raise CodecError(f"{path}: column '{sig.column}' differs in length from the time column")
        if not np.all(np.isfinite(arr)):
            raise CodecError(f"{path}: column '{sig.column}' has non-finite values")
        if sig.role == "condition":
            c = float(np.median(arr))
            if not np.isfinite(c) or (sig.unit == "Pa" and c <= 0):
                raise CodecError(f"{path}: {sig.name} set point must be positive, got {c}")
            conditions[sig.name] = c
            arr = np.full(t.size, c)
        values[sig.name] = arr
    meas = {k: np.ascontiguousarray(v, dtype=np.float64) for k, v in measured.items()}
    names = [s.name for s in plant.measured_outputs() if s.name in meas]
    judged = output or (names[0] if names else "")
    if judged not in meas:
        want = " or ".join(
            f"{s.doc.replace(' ', '-')} column ({s.column} or {s.name}_<unit>)" for s in plant.measured_outputs()
        )
        raise CodecError(f"{path}: no {want}: plant {plant.id} is judged on its measured outputs")
    p = meas[judged]
    if p.shape != t.shape:
        raise CodecError(f"{path}: time, input and measured columns differ in length")
    if float(np.ptp(p)) <= 0:
        col = plant.outputs[plant.output_index()[judged]].column
        raise CodecError(f"{path}: column '{col}' is constant: NRMSE is undefined (plant reference §7)")
    return LogData(path, t, values, p, judged, plant.id, meas, conditions)


def log_data(path: str, t: np.ndarray, current: np.ndarray, supply: float, p_meas: np.ndarray) -> LogData:
    """The wet clutch's LogData from arrays (tests, truth generator), with the same checks as a file."""
    from ..core.registry import get_plant

    cur = np.ascontiguousarray(current, dtype=np.float64)
    p = np.ascontiguousarray(p_meas, dtype=np.float64)
    if not (np.shape(t) == cur.shape == p.shape):
        raise CodecError(f"{path}: time, current and pressure columns differ in length")
    if not np.isfinite(supply) or supply <= 0:
        raise CodecError(f"{path}: supply pressure must be positive, got {supply}")
    return plant_log_data(
        get_plant("valve_clutch"), path, t, {"current_cmd": cur, "p_supply": float(supply)}, {"p_clutch": p}
    )


def _from_bench(
    plant: PlantModel, log: BenchLog, params: Mapping[str, float], path: str, output: str | None = None
) -> LogData:
    inputs = log_inputs(plant, log, params, path)
    measured = measured_outputs(plant, log)
    return plant_log_data(plant, path, log.t, inputs, measured, output)


def load_logs(
    paths: Sequence[str], config: ModelConfig | float | None = None, output: str | None = None
) -> list[LogData]:
    """Read bench logs (CSV, Parquet or MCAP) for the config's plant (a float: the wet clutch's nominal supply).

    `output`: the measured output every log is judged on (default: the plant's first measured output that the
    log carries). A log without the plant's inputs or that output is an error naming the file and column.
    """
    if not paths:
        raise CodecError("no bench log given")
    if isinstance(config, ModelConfig):
        cfg = config
    else:
        cfg = load_config()
        if config is not None:
            cfg = cfg.with_params(p_s_nominal=float(config))
    plant = cfg.plant
    if output is not None and output not in {s.name for s in plant.measured_outputs()}:
        raise ConfigError(
            f"plant {plant.id} has no measured output '{output}' "
            f"(measured: {', '.join(s.name for s in plant.measured_outputs())})"
        )
    out = []
    seen = set()
    for p in paths:
        if os.path.abspath(p) in seen:
            raise CodecError(f"{p}: given twice")
        seen.add(os.path.abspath(p))
        out.append(_from_bench(plant, read_log(p, required=required_columns(plant)), cfg.params, p, output))
    return out
