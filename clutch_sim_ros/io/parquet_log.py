"""Bench logs as Parquet (Apache Arrow): one float64 column per signal, units and metadata in the file.

Column names are the same unit-suffixed names as in the CSV (`p_clutch_Pa`; a file written elsewhere may say
`p_clutch_bar` and is converted to SI on reading). Each field also carries its unit as field metadata
(`unit: Pa`), and the log's `key: value` metadata is a JSON object under the schema key `clutch_sim.metadata`
(order kept). Values are stored as written: a CSV -> Parquet -> CSV round trip is bit for bit.
"""

from __future__ import annotations

import json
import os
from typing import Mapping

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import CodecError
from .logdata import REQUIRED, TIME, BenchLog, first_defect, si_column, split_unit

__all__ = ["read_bench_parquet", "write_bench_parquet", "METADATA_KEY", "UNIT_KEY"]

METADATA_KEY = b"clutch_sim.metadata"
UNIT_KEY = b"unit"


def write_bench_parquet(
    path: str, columns: Mapping[str, np.ndarray], metadata: Mapping[str, str] | None = None
) -> None:
    """Write SI columns (time first) and metadata as Parquet (zstd); temp file + rename, nothing partial."""
    fields, arrays = [], []
    for name, vals in columns.items():
        fields.append(pa.field(name, pa.float64(), nullable=False, metadata={UNIT_KEY: split_unit(name)[1]}))
        arrays.append(pa.array(np.asarray(vals, dtype=np.float64)))
    meta = {METADATA_KEY: json.dumps({str(k): str(v) for k, v in (metadata or {}).items()})}
    try:
        table = pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))
    except (pa.ArrowException, ValueError) as exc:
        raise CodecError(f"{path}: cannot write columns {', '.join(columns)} ({exc})") from None
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        pq.write_table(table, tmp, compression="zstd")
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_bench_parquet(path: str, required: tuple[str, ...] = REQUIRED) -> BenchLog:
    """Read a Parquet bench log; CodecError names the file and the column (and row) of any defect."""
    if not os.path.exists(path):
        raise CodecError(f"{path}: no such file")
    try:
        table = pq.read_table(path, use_threads=False)  # no Arrow worker threads: see io/csv_log.py
    except (pa.ArrowException, OSError, ValueError) as exc:
        raise CodecError(f"{path}: not a readable Parquet file ({_first_line(exc)})") from None
    metadata = _metadata(path, table.schema)
    columns: dict[str, np.ndarray] = {}
    for fld, col in zip(table.schema, table.columns):
        name, fac = _si_field(path, fld)
        if name in columns:
            raise CodecError(f"{path}: column '{fld.name}': duplicates another column for {name}")
        if col.null_count:
            k = int(np.argmax(col.is_null().to_numpy(zero_copy_only=False)))
            raise CodecError(f"{path}: row {k}: column '{fld.name}' is empty (null)")
        vals = col.cast(pa.float64()).to_numpy()
        columns[name] = vals * fac if fac != 1.0 else (vals if vals.flags.writeable else vals.copy())
    _check(path, columns, required)
    return BenchLog(path, columns, metadata)


def _si_field(path: str, fld: pa.Field) -> tuple[str, float]:
    if not (pa.types.is_floating(fld.type) or pa.types.is_integer(fld.type)):
        raise CodecError(f"{path}: column '{fld.name}': type {fld.type}, expected numbers")
    try:
        name, fac = si_column(fld.name)
    except KeyError as exc:
        raise CodecError(f"{path}: column '{fld.name}': unknown unit suffix '{exc.args[0]}'") from None
    unit = (fld.metadata or {}).get(UNIT_KEY)
    if unit is not None and unit.decode("utf-8", "replace") != split_unit(fld.name)[1]:
        raise CodecError(
            f"{path}: column '{fld.name}': field unit {unit.decode('utf-8', 'replace')!r} contradicts the name's suffix"
        )
    return name, fac


def _metadata(path: str, schema: pa.Schema) -> dict[str, str]:
    raw = (schema.metadata or {}).get(METADATA_KEY)
    if raw is None:
        return {}  # a Parquet file from another tool: no bench-log metadata
    try:
        meta = json.loads(raw)
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CodecError(f"{path}: schema metadata '{METADATA_KEY.decode()}' is not JSON ({exc})") from None
    if not isinstance(meta, dict):
        raise CodecError(f"{path}: schema metadata '{METADATA_KEY.decode()}' is not a JSON object")
    return {str(k): str(v) for k, v in meta.items()}


def _check(path: str, columns: dict[str, np.ndarray], required: tuple[str, ...]) -> None:
    defect = first_defect(columns, required)
    if defect is None:
        return
    kind, col, k = defect
    if kind == "missing":
        raise CodecError(f"{path}: missing required column '{col}' (columns: {', '.join(columns) or 'none'})")
    if kind == "rows":
        raise CodecError(f"{path}: needs at least 2 rows, has {k}")
    if kind == "nonfinite":
        raise CodecError(f"{path}: row {k}: column '{col}' is {columns[col][k]}")
    t = columns[TIME]
    raise CodecError(f"{path}: row {k}: column '{TIME}': time does not increase ({t[k]:.6g} s after {t[k - 1]:.6g} s)")


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip()
    return text.splitlines()[0] if text else type(exc).__name__
