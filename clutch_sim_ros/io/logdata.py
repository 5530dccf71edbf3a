"""The in-memory bench log every codec (CSV, Parquet, MCAP) reads into and writes from, and its units.

A log is a set of signal columns named `<signal>_<unit>` (`time_s`, `current_cmd_A`, `p_cyl_Pa`, `duty_2ND_1`,
`x_piston_m` ...) at common time stamps, plus `key: value` metadata. Codecs convert unit suffixes to SI on
reading (`p_clutch_bar` -> `p_clutch_Pa`), so inside the code every column is SI. Nothing here knows a plant:
which columns a reader requires is the caller's parameter.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from typing import Iterable, Mapping

import numpy as np

from ..errors import CodecError

__all__ = ["BenchLog", "UNITS", "REQUIRED", "TIME", "split_unit", "si_column", "first_defect"]

# unit suffix -> (SI suffix, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "s": ("s", 1.0),
    "ms": ("s", 1e-3),
    "us": ("s", 1e-6),
    "A": ("A", 1.0),
    "mA": ("A", 1e-3),
    "Pa": ("Pa", 1.0),
    "kPa": ("Pa", 1e3),
    "MPa": ("Pa", 1e6),
    "bar": ("Pa", 1e5),
    "mbar": ("Pa", 1e2),
    "psi": ("Pa", 6894.757293168361),
    "m": ("m", 1.0),
    "mm": ("m", 1e-3),
    "um": ("m", 1e-6),
    "m3s": ("m3s", 1.0),
    "lpm": ("m3s", 1e-3 / 60.0),
    "Lpm": ("m3s", 1e-3 / 60.0),
    "lps": ("m3s", 1e-3),
    "mps": ("mps", 1.0),
    "V": ("V", 1.0),
    "N": ("N", 1.0),
    "C": ("C", 1.0),
    "degC": ("C", 1.0),
    "1": ("1", 1.0),
}
TIME = "time_s"
REQUIRED = (TIME, "current_cmd_A")  # the wet-clutch bench log (plant reference §6); other plants pass their own


def split_unit(name: str) -> tuple[str, str]:
    """'p_clutch_bar' -> ('p_clutch', 'bar'); names without a known suffix raise CodecError upstream."""
    base, sep, unit = name.strip().rpartition("_")
    if not sep:
        return name.strip(), ""
    return base, unit


def si_column(name: str) -> tuple[str, float]:
    """('p_clutch_Pa', 1e5) for 'p_clutch_bar'; KeyError(unit) for an unknown unit suffix."""
    base, unit = split_unit(name)
    if unit not in UNITS:
        raise KeyError(unit)
    si, fac = UNITS[unit]
    return f"{base}_{si}", fac


def first_defect(columns: Mapping[str, np.ndarray], required: Iterable[str]) -> tuple[str, str, int] | None:
    """The first reason SI `columns` are not a usable log, as (kind, column, row), or None.

    kind: 'missing' (a required column), 'rows' (fewer than 2), 'nonfinite' (NaN/inf at row), 'time' (time
    does not increase at row). Codecs word the message with their own notion of place (line, row, message).
    """
    for req in required:
        if req not in columns:
            return "missing", req, -1
    n = len(next(iter(columns.values()))) if columns else 0
    if n < 2:
        return "rows", "", n
    for name, vals in columns.items():
        finite = np.isfinite(vals)
        if not finite.all():
            return "nonfinite", name, int(np.argmin(finite))
    if TIME in columns:
        bad = np.diff(columns[TIME]) <= 0
        if bad.any():
            return "time", TIME, int(np.argmax(bad)) + 1
    return None


@dataclass
class BenchLog:
    """One bench test or simulation: SI columns at the log's time stamps, plus metadata."""

    path: str
    columns: dict[str, np.ndarray]
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return os.path.splitext(os.path.basename(self.path.rstrip(os.sep)))[0]

    @property
    def units(self) -> dict[str, str]:
        """Column -> SI unit suffix ('time_s' -> 's', 'duty_2ND_1' -> '1')."""
        return {c: split_unit(c)[1] for c in self.columns}

    def signal(self, column: str) -> np.ndarray:
        """A column by its SI name; CodecError naming the log when it has none."""
        try:
            return self.columns[column]
        except KeyError:
            raise CodecError(f"{self.path}: no column '{column}' (columns: {', '.join(self.columns)})") from None

    @property
    def t(self) -> np.ndarray:
        return self.signal(TIME)

    @property
    def current_cmd(self) -> np.ndarray:
        return self.signal("current_cmd_A")

    @property
    def p_clutch(self) -> np.ndarray | None:
        return self.columns.get("p_clutch_Pa")

    @property
    def p_supply(self) -> np.ndarray | None:
        return self.columns.get("p_supply_Pa")

    def supply_setpoint(self, nominal: float) -> float:
        """Supply set point: median of the p_supply column (§3), else the metadata set point, else nominal."""
        if self.p_supply is not None:
            return float(np.median(self.p_supply))
        for key, fac in (("p_supply_setpoint_bar", 1e5), ("p_supply_setpoint_Pa", 1.0)):
            if key in self.metadata:
                try:
                    return float(self.metadata[key]) * fac
                except ValueError:
                    raise CodecError(f"{self.path}: metadata '{key}' is not a number: {self.metadata[key]!r}") from None
        return nominal

    def require_pressure(self) -> np.ndarray:
        if self.p_clutch is None:
            raise CodecError(f"{self.path}: no clutch-pressure column (p_clutch_Pa or p_clutch_<unit>)")
        return self.p_clutch

    def slice(self, a: int, b: int) -> "BenchLog":
        return BenchLog(self.path, {k: v[a:b] for k, v in self.columns.items()}, dict(self.metadata))
