"""Bench-log CSV (shared/plant-reference.md §6): read through Apache Arrow (`pyarrow.csv`), written compiled.

Layout: `# key: value` metadata lines, a header of unit-suffixed column names (`time_ms`, `p_clutch_bar` ...),
then one row per sample. Columns are converted to SI on reading and stored under their SI name.

Reading: pyarrow parses the data rows (C++, on the calling thread). Any trouble - a pyarrow error, a non-finite
value, time not increasing, a header defect - hands the file to `read_csv_careful`, the line-by-line parser
this project had before, whose only job on that path is to find the first defect and word it as
"file:LINE: column 'x': ..." (if it finds none, e.g. for a comment line between data rows, its result is used).

Writing: every cell is `fmt % value` (`%.6f` time, `%.3f` current command, `%.6g` others, or the caller's
`formats`), byte for byte as the pure-Python writer wrote it, but formatted by compiled code
(io/csv_format.py). The lossless form `convert` writes (`write_csv_exact`) is pyarrow's shortest round-trip text.
"""

from __future__ import annotations

import csv
import math
import os
from typing import Mapping, Sequence

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv

from ..errors import CodecError
from .csv_format import format_rows
from .logdata import REQUIRED, TIME, UNITS, BenchLog, first_defect, si_column, split_unit

__all__ = ["read_bench_csv", "read_csv_careful", "write_csv", "write_csv_exact", "default_format"]

_BOM = b"\xef\xbb\xbf"


class _NotClean(Exception):
    """The fast path met something it does not word; the careful parser takes over."""


def _metadata_entry(rec: Sequence[str]) -> tuple[str, str] | None:
    """('rig', 'bench-A') for the csv record of '# rig: bench-A'; None for a comment that is no key: value."""
    text = ",".join(rec).lstrip()[1:]
    key, sep, val = text.partition(":")
    return (key.strip(), val.strip()) if sep and key.strip() else None


# ---------------------------------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------------------------------
def read_bench_csv(path: str, required: tuple[str, ...] = REQUIRED) -> BenchLog:
    """Read a bench-log CSV; raises CodecError('file:line: column ...') on any defect."""
    try:
        return _read_arrow(path, required)
    except _NotClean:
        return read_csv_careful(path, required)


def _read_arrow(path: str, required: tuple[str, ...]) -> BenchLog:
    try:
        with open(path, "rb") as fh:
            data = fh.read()
        metadata, header, start = _prefix(data)
    except (OSError, UnicodeDecodeError, csv.Error):
        raise _NotClean from None
    si = _si_header(header)
    names = [f"c{j}" for j in range(len(header))]  # positional: header text may be anything
    try:
        # use_threads=False: Arrow's worker threads can abort the process at interpreter exit (apache/arrow#34314)
        table = pacsv.read_csv(
            pa.py_buffer(data)[start:],
            pacsv.ReadOptions(column_names=names, use_threads=False),
            convert_options=pacsv.ConvertOptions(
                column_types={n: pa.float64() for n in names},
                null_values=[],
                strings_can_be_null=False,
                quoted_strings_can_be_null=False,
            ),
        )
    except (pa.ArrowException, ValueError):
        raise _NotClean from None
    columns = {}
    for (name, fac), col in zip(si, table.columns):
        vals = col.to_numpy()
        columns[name] = vals * fac if fac != 1.0 else (vals if vals.flags.writeable else vals.copy())
    if first_defect(columns, required) is not None:
        raise _NotClean
    return BenchLog(path, columns, metadata)


def _prefix(data: bytes) -> tuple[dict[str, str], list[str], int]:
    """Metadata, header fields and the byte offset of the first data line."""
    metadata: dict[str, str] = {}
    pos = len(_BOM) if data.startswith(_BOM) else 0
    while pos < len(data):
        end = data.find(b"\n", pos)
        end = len(data) if end < 0 else end
        line = data[pos:end].decode("utf-8").rstrip("\r")
        pos = end + 1
        if not line.strip():
            continue
        rec = next(csv.reader([line]))
        if line.lstrip().startswith("#"):
            entry = _metadata_entry(rec)
            if entry:
                metadata[entry[0]] = entry[1]
            continue
        return metadata, [h.strip() for h in rec], min(pos, len(data))
    raise _NotClean


def _si_header(header: list[str]) -> list[tuple[str, float]]:
    try:
        si = [si_column(h) for h in header]
    except KeyError:
        raise _NotClean from None
    if len({name for name, _ in si}) != len(si):
        raise _NotClean
    return si


def read_csv_careful(path: str, required: tuple[str, ...] = REQUIRED) -> BenchLog:
    """The pure-Python, line-by-line reader: slow, but names the line and column of every defect."""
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
                    entry = _metadata_entry(rec)
                    if entry:
                        metadata[entry[0]] = entry[1]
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
            raise CodecError(
                f"{path}:{hdr_line}: column '{col}': unknown unit suffix '{unit}' (known: {', '.join(sorted(UNITS))})"
            ) from None
        if si in columns:
            raise CodecError(f"{path}:{hdr_line}: column '{col}': duplicates another column for {si}")
        columns[si] = data[:, j] * fac
    for req in required:
        if req not in columns:
            raise CodecError(
                f"{path}:{hdr_line}: missing required column '{req}' (or the same quantity in another unit)"
            )
    if len(rows) < 2:
        raise CodecError(f"{path}: needs at least 2 data rows, has {len(rows)}")
    if TIME in columns:
        dt = np.diff(columns[TIME])
        if np.any(dt <= 0):
            k = int(np.argmax(dt <= 0)) + 1
            raise CodecError(
                f"{path}:{_data_line(path, k)}: column '{header[list(columns).index(TIME)]}': "
                f"time does not increase ({columns[TIME][k]:.6g} s after {columns[TIME][k - 1]:.6g} s)"
            )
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


# ---------------------------------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------------------------------
def default_format(name: str) -> str:
    """The per-column precision: time %.6f, current command %.3f (1 mA), everything else %.6g."""
    if name.startswith("time"):
        return "%.6f"
    if name.startswith("current_cmd"):
        return "%.3f"
    return "%.6g"


def _columns(path: str, names: list[str], columns: Mapping[str, np.ndarray]) -> list[np.ndarray]:
    arrays = [np.asarray(columns[c], dtype=np.float64) for c in names]
    if len({a.shape for a in arrays}) > 1 or arrays[0].ndim != 1:
        raise CodecError(
            f"{path}: cannot write columns of different lengths "
            f"({', '.join(f'{c}: {a.size}' for c, a in zip(names, arrays))})"
        )
    return arrays


def _write_atomic(path: str, names: list[str], metadata: Mapping[str, str], write_rows) -> None:
    """Metadata lines, header, then the rows; temp file + rename, so a failed write leaves nothing."""
    head = "".join(f"# {k}: {' '.join(str(v).splitlines())}\n" for k, v in metadata.items()) + ",".join(names) + "\n"
    tmp = f"{path}.tmp{os.getpid()}"
    try:
        with pa.OSFile(tmp, "wb") as sink:
            sink.write(head.encode("utf-8"))
            write_rows(sink)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_csv(
    path: str,
    columns: Mapping[str, np.ndarray],
    metadata: Mapping[str, str] | None = None,
    formats: Mapping[str, str] | None = None,
) -> None:
    """Write columns (first must be time) as a bench-log CSV, each cell `fmt % value` (io/csv_format.py); atomic."""
    names = list(columns)
    arrays = _columns(path, names, columns)
    fmts = [(formats or {}).get(c, default_format(c)) for c in names]
    _write_atomic(path, names, metadata or {}, lambda sink: sink.write(format_rows(arrays, fmts)))


def write_csv_exact(path: str, log: BenchLog, time_column: str = TIME) -> None:
    """CSV in the bench-log layout with shortest round-trip float text (pyarrow; lossless); atomic."""
    names = [time_column] + [c for c in log.columns if c != time_column]
    table = pa.table(_columns(path, names, log.columns), names=[f"c{j}" for j in range(len(names))])
    _write_atomic(
        path, names, log.metadata, lambda sink: pacsv.write_csv(table, sink, pacsv.WriteOptions(include_header=False))
    )
