"""Bench logs prepared for model comparison: time, command, supply set point and measured clutch pressure (SI).

The diagnosis only needs what the plant is driven with (current command, supply set point) and what it is
judged on (the clutch-pressure sensor); everything else in a log is ignored here.
"""
from __future__ import annotations

import os
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..core.plant import Inputs
from ..errors import CodecError
from ..io.benchlog import read_log

__all__ = ["LogData", "load_logs", "log_data"]


@dataclass(frozen=True)
class LogData:
    """One bench log ready for simulation: constant supply set point (plant reference §3: median of p_supply)."""

    path: str
    t: np.ndarray
    current: np.ndarray
    supply: float
    p_meas: np.ndarray

    @property
    def name(self) -> str:
        return os.path.basename(self.path)

    @property
    def span(self) -> float:
        """max - min of the measured pressure: the NRMSE normaliser (plant reference §7)."""
        return float(np.max(self.p_meas) - np.min(self.p_meas))

    @property
    def n(self) -> int:
        return int(self.t.size)

    def inputs(self) -> Inputs:
        return Inputs.make(self.t, self.current, self.supply)


def log_data(path: str, t: np.ndarray, current: np.ndarray, supply: float, p_meas: np.ndarray) -> LogData:
    """Build a LogData from arrays (tests, truth generator), with the same checks as a file."""
    t = np.ascontiguousarray(t, dtype=np.float64)
    cur = np.ascontiguousarray(current, dtype=np.float64)
    p = np.ascontiguousarray(p_meas, dtype=np.float64)
    if not (t.shape == cur.shape == p.shape) or t.ndim != 1:
        raise CodecError(f"{path}: time, current and pressure columns differ in length")
    if t.size < 20:
        raise CodecError(f"{path}: needs at least 20 samples to compare, has {t.size}")
    if not np.isfinite(supply) or supply <= 0:
        raise CodecError(f"{path}: supply pressure must be positive, got {supply}")
    if float(np.ptp(p)) <= 0:
        raise CodecError(f"{path}: column 'p_clutch_Pa' is constant: NRMSE is undefined (plant reference §7)")
    return LogData(path, t, cur, float(supply), p)


def load_logs(paths: Sequence[str], nominal_supply: float) -> list[LogData]:
    """Read bench logs (CSV or MCAP); a log without a clutch-pressure column is an error naming the file."""
    if not paths:
        raise CodecError("no bench log given")
    out = []
    seen = set()
    for p in paths:
        if os.path.abspath(p) in seen:
            raise CodecError(f"{p}: given twice")
        seen.add(os.path.abspath(p))
        log = read_log(p)
        pm = log.require_pressure()
        out.append(log_data(p, log.t, log.current_cmd, log.supply_setpoint(nominal_supply), pm))
    return out
