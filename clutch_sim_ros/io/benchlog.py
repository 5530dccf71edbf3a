"""Bench-log CSV codec (shared/plant-reference.md §6) and the in-memory `BenchLog`.

Columns carry their unit as a suffix (`p_clutch_bar`, `time_ms`, `current_cmd_mA` ...); they are converted
to SI on reading and stored under their SI name (`p_clutch_Pa`, `time_s`, `current_cmd_A`). `# key: value`
lines before the header are metadata. Every error names the file, line and column.
"""
from __future__ import annotations

import csv
import math
import os
from dataclasses import dataclass, field
from typing import Mapping

import numpy as np

from ..errors import CodecError

__all__ = ["BenchLog", "read_bench_csv", "write_csv", "read_log", "UNITS", "split_unit", "si_column"]

# unit suffix -> (SI suffix, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "s": ("s", 1.0), "ms": ("s", 1e-3), "us": ("s", 1e-6),
    "A": ("A", 1.0), "mA": ("A", 1e-3),
    "Pa": ("Pa", 1.0), "kPa": ("Pa", 1e3), "MPa": ("Pa", 1e6), "bar": ("Pa", 1e5), "mbar": ("Pa", 1e2),
    "psi": ("Pa", 6894.757293168361),
    "m": ("m", 1.0), "mm": ("m", 1e-3), "um": ("m", 1e-6),
    "m3s": ("m3s", 1.0), "lpm": ("m3s", 1e-3 / 60.0), "Lpm": ("m3s", 1e-3 / 60.0), "lps": ("m3s", 1e-3),
    "mps": ("mps", 1.0), "V": ("V", 1.0), "N": ("N", 1.0), "C": ("C", 1.0), "degC": ("C", 1.0),
    "1": ("1", 1.0),
}
REQUIRED = ("time_s", "current_cmd_A")


def split_unit(name: str) -> tuple[str, str]:
    """'p_clutch_bar' -> ('p_clutch', 'bar'); names without a known suffix raise CodecError upstream."""
    base, sep, unit = name.strip().rpartition("_")
    if not sep:
        return name.strip(), ""
    return base, unit


def si_column(name: str) -> tuple[str, float]:
    base, unit = split_unit(name)
    if unit not in UNITS:
        raise KeyError(unit)
    si, fac = UNITS[unit]
    return f"{base}_{si}", fac


@dataclass
class BenchLog:
    """One bench test: SI columns at the log's time stamps, plus metadata."""

    path: str
    columns: dict[str, np.ndarray]
    metadata: dict[str, str] = field(default_factory=dict)

    @property
    def name(self) -> str:
        return os.path.splitext(os.path.basename(self.path))[0]

    @property
    def t(self) -> np.ndarray:
        return self.columns["time_s"]

    @property
    def current_cmd(self) -> np.ndarray:
        return self.columns["current_cmd_A"]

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


def read_bench_csv(path: str, required: tuple[str, ...] = REQUIRED) -> BenchLog:
    """Read a bench-log CSV; raises CodecError('file:line: column ...') on any defect."""
    try:
        fh = open(path, encoding="utf-8-sig", newline="")
    except FileNotFoundError:
        raise CodecError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise CodecError(f"{path}: is a directory, expected a CSV file") from None
    metadata: dict[str, str] = {}
    header: list[str] | None = None
    rows: list[list[float]] = []
    with fh:
        reader = csv.reader(fh)
        lineno = 0
        try:
            for rec in reader:
                lineno = reader.line_num
                if not rec or (len(rec) == 1 and not rec[0].strip()):
                    continue
                if rec[0].lstrip().startswith("#"):
                    text = ",".join(rec).lstrip()[1:]
                    key, sep, val = text.partition(":")
                    if sep and key.strip():
                        metadata[key.strip()] = val.strip()
                    continue
                if header is None:
                    header = [h.strip() for h in rec]
                    continue
                if len(rec) != len(header):
                    raise CodecError(f"{path}:{lineno}: expected {len(header)} fields, got {len(rec)}")
                vals = []
                for col, cell in zip(header, rec):
                    try:
                        v = float(cell)
                    except ValueError:
                        raise CodecError(f"{path}:{lineno}: column '{col}': not a number: {cell.strip()!r}") from None
                    if not math.isfinite(v):
                        raise CodecError(f"{path}:{lineno}: column '{col}': value is {cell.strip()}")
                    vals.append(v)
                rows.append(vals)
        except UnicodeDecodeError as exc:
            raise CodecError(f"{path}: not a text CSV file ({exc.reason} at byte {exc.start})") from None
        except csv.Error as exc:
            raise CodecError(f"{path}:{lineno}: malformed CSV ({exc})") from None
    if header is None:
        raise CodecError(f"{path}: no header line (expected e.g. time_s,current_cmd_A,p_supply_Pa,p_clutch_Pa)")
    columns: dict[str, np.ndarray] = {}
    data = np.array(rows, dtype=np.float64).reshape(len(rows), len(header))
    hdr_line = _header_line(path)
    for j, col in enumerate(header):
        try:
            si, fac = si_column(col)
        except KeyError:
            base, unit = split_unit(col)
            raise CodecError(f"{path}:{hdr_line}: column '{col}': unknown unit suffix '{unit}' "
                             f"(known: {', '.join(sorted(UNITS))})") from None
        if si in columns:
            raise CodecError(f"{path}:{hdr_line}: column '{col}': duplicates another column for {si}")
        columns[si] = data[:, j] * fac
    for req in required:
        if req not in columns:
            raise CodecError(f"{path}:{hdr_line}: missing required column '{req}' (or the same quantity in another unit)")
    if len(rows) < 2:
        raise CodecError(f"{path}: needs at least 2 data rows, has {len(rows)}")
    if "time_s" in columns:
        dt = np.diff(columns["time_s"])
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0)) + 1
            raise CodecError(f"{path}:{_data_line(path, k)}: column '{header[list(columns).index('time_s')]}': "
                             f"time does not increase ({columns['time_s'][k]:.6g} s after {columns['time_s'][k - 1]:.6g} s)")
    return BenchLog(path, columns, metadata)


def _header_line(path: str) -> int:
    with open(path, encoding="utf-8-sig") as fh:
        for n, line in enumerate(fh, 1):
            if line.strip() and not line.lstrip().startswith("#"):
                return n
    return 1


def _data_line(path: str, k: int) -> int:
    """File line number of data row k (0-based)."""
    seen = -1
    with open(path, encoding="utf-8-sig") as fh:
        header = False
        for n, line in enumerate(fh, 1):
            if not line.strip() or line.lstrip().startswith("#"):
                continue
            if not header:
                header = True
                continue
            seen += 1
            if seen == k:
                return n
    return 0


def _fmt(name: str) -> str:
    if name.startswith("time"):
        return "%.6f"
    if name.startswith("current_cmd"):
        return "%.3f"
    return "%.6g"


def write_csv(path: str, columns: Mapping[str, np.ndarray], metadata: Mapping[str, str] | None = None,
              formats: Mapping[str, str] | None = None) -> None:
    """Write columns (first must be time) as a bench-log style CSV; written to a temp file then renamed."""
    names = list(columns)
    n = len(next(iter(columns.values())))
    fmts = [(formats or {}).get(c, _fmt(c)) for c in names]
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8", newline="") as fh:
        for k, v in (metadata or {}).items():
            fh.write(f"# {k}: {v}\n")
        fh.write(",".join(names) + "\n")
        cols = [np.asarray(columns[c]) for c in names]
        for i in range(n):
            fh.write(",".join(f % col[i] for f, col in zip(fmts, cols)) + "\n")
    os.replace(tmp, path)


def read_log(path: str, required: tuple[str, ...] = REQUIRED) -> BenchLog:
    """Read a bench log by its form: `.csv`, or `.mcap` / a rosbag2 directory (io/mcap_log.py)."""
    if os.path.isdir(path) or path.lower().endswith(".mcap"):
        try:
            from .mcap_log import read_bench_mcap
        except ImportError:
            raise CodecError(f"{path}: MCAP bench logs need clutch_sim_ros.io.mcap_log") from None
        return read_bench_mcap(path, required=required)
    return read_bench_csv(path, required=required)
