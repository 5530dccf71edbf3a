"""Bench logs in any of their forms: `read_log` / `write_log` pick the codec by the path.

`.csv` -> io/csv_log.py (pyarrow.csv; plant reference §6), `.parquet` -> io/parquet_log.py, `.mcap` or a
rosbag2 directory -> io/mcap_log.py. Every codec returns the same `BenchLog` (io/logdata.py): SI columns
named `<signal>_<unit>` plus `key: value` metadata. This module sits above the codecs and nothing in io/
imports it, so there is no import circle; the names other code uses from here are re-exported.
"""

from __future__ import annotations

import os
from typing import Mapping

import numpy as np

from ..errors import CodecError
from .csv_log import read_bench_csv, read_csv_careful, write_csv, write_csv_exact
from .logdata import REQUIRED, UNITS, BenchLog, si_column, split_unit
from .mcap_log import read_bench_mcap, write_bench_mcap
from .parquet_log import read_bench_parquet, write_bench_parquet

__all__ = [
    "BenchLog",
    "read_bench_csv",
    "read_csv_careful",
    "write_csv",
    "read_log",
    "write_log",
    "log_format",
    "output_format",
    "UNITS",
    "REQUIRED",
    "split_unit",
    "si_column",
]

_OUTPUT_SUFFIXES = {".csv": "csv", ".parquet": "parquet", ".mcap": "mcap", "": "mcap"}


def log_format(path: str) -> str:
    """The form of an existing log: 'parquet', 'mcap' (a .mcap file or a rosbag2 directory), else 'csv'."""
    low = path.lower()
    if low.endswith(".parquet"):
        return "parquet"
    if low.endswith(".mcap") or os.path.isdir(path):
        return "mcap"
    return "csv"


def output_format(path: str) -> str:
    """The form a log is written in: .csv, .parquet, .mcap, or a name without suffix = a rosbag2 directory."""
    suffix = os.path.splitext(path.rstrip("/" + os.sep))[1].lower()
    fmt = _OUTPUT_SUFFIXES.get(suffix)
    if fmt is None:
        raise CodecError(
            f"{path}: unknown log format '{suffix}' (write .csv, .parquet, .mcap or a rosbag2 directory "
            f"name without suffix)"
        )
    return fmt


def read_log(path: str, required: tuple[str, ...] = REQUIRED, *, mapping: str | None = None) -> BenchLog:
    """Read a bench log by its form: `.csv`, `.parquet`, or `.mcap` / a rosbag2 directory."""
    fmt = log_format(path)
    if fmt == "parquet":
        return read_bench_parquet(path, required=required)
    if fmt == "mcap":
        return read_bench_mcap(path, required=required, mapping=mapping)
    return read_bench_csv(path, required=required)


def write_log(
    path: str,
    columns: Mapping[str, np.ndarray],
    metadata: Mapping[str, str] | None = None,
    *,
    formats: Mapping[str, str] | None = None,
    lossless: bool = False,
    mapping: str | None = None,
    source: str | None = None,
) -> dict[str, int] | None:
    """Write SI columns (time first) and metadata in the form the path names; atomic in every form.

    CSV is written at the plant-reference precision (or `formats`) unless `lossless`; Parquet and MCAP
    always keep every bit. `source` names the log's origin in errors (and in the MCAP info record).
    Returns the message count per topic for MCAP, else None.
    """
    fmt = output_format(path)
    log = BenchLog(source or path, dict(columns), dict(metadata or {}))
    if fmt == "parquet":
        write_bench_parquet(path, log.columns, log.metadata)
    elif fmt == "mcap":
        return write_bench_mcap(log, path, mapping=mapping)
    elif lossless:
        write_csv_exact(path, log)
    else:
        write_csv(path, log.columns, log.metadata, formats)
    return None
