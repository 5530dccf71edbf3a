"""RESULTS.parquet: one row per diagnosis set, rewritten atomically (temp file + rename) as rows arrive.

A reader (or a Ctrl-C) therefore only ever sees a complete Parquet file: the previous one or the new one.
Rows are kept sorted by set key, so the file's content does not depend on the order the sets finished in.
"""
from __future__ import annotations

import os
import time
from collections.abc import Iterable
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

from ..errors import CodecError

__all__ = ["SCHEMA", "ResultStore", "read_results"]

_STR, _F, _I = pa.string(), pa.float64(), pa.int64()
SCHEMA = pa.schema([
    ("set_key", _STR), ("group_by", _STR), ("unit", _STR), ("rig", _STR), ("date", _STR), ("tests", _STR),
    ("n_logs", _I), ("logs", pa.list_(_STR)), ("paths", pa.list_(_STR)),
    ("verdict", _STR), ("effect", _STR), ("runner_up", _STR), ("explanation", _STR),
    ("effect_params", _STR), ("effect_params_stderr", _STR),
    ("strength_param", _STR), ("strength", _F), ("strength_stderr", _F),
    ("nrmse_before", _F), ("nrmse_calibrated", _F), ("nrmse_after", _F), ("noise_nrmse", _F),
    ("gain", _F), ("delta_bic", _F), ("flags", pa.list_(_STR)), ("calibrated", _STR),
    ("n_simulations", _I), ("runtime_s", _F), ("worker", _STR), ("pid", _I), ("preset", _STR),
    ("error", _STR), ("report_json", _STR),
], metadata={b"clutch_sim": b"fleet diagnose results, one row per diagnosis set",
             b"units": b"nrmse_*: fraction of the measured pressure span; strength: SI unit of strength_param"})


def read_results(path: str) -> list[dict[str, Any]]:
    """The rows of a RESULTS.parquet (missing columns of an older file read as None)."""
    try:
        table = pq.read_table(path)
    except (pa.ArrowInvalid, OSError) as exc:
        raise CodecError(f"{path}: not a readable results Parquet file ({exc})") from None
    if "set_key" not in table.column_names:
        raise CodecError(f"{path}: no 'set_key' column: not a clutch-sim fleet results file")
    rows = table.to_pylist()
    return [{name: r.get(name) for name in SCHEMA.names} for r in rows]


class ResultStore:
    """The results file in memory: add rows, flush atomically (at most every `min_interval` seconds)."""

    def __init__(self, path: str, min_interval: float = 1.0):
        self.path = path
        self.min_interval = min_interval
        self.rows: dict[str, dict[str, Any]] = {}
        self._dirty = False
        self._last = 0.0
        if os.path.exists(path):
            self.rows = {r["set_key"]: r for r in read_results(path)}

    def done_keys(self, include_errors: bool = True) -> set[str]:
        return {k for k, r in self.rows.items() if include_errors or r.get("verdict") != "error"}

    def add(self, row: dict[str, Any]) -> bool:
        """Keep the row (first result per set wins: a retried task cannot add a duplicate); True if new."""
        key = row["set_key"]
        if key in self.rows and self.rows[key].get("verdict") != "error":
            return False
        self.rows[key] = {name: row.get(name) for name in SCHEMA.names}
        self._dirty = True
        return True

    def drop(self, keys: Iterable[str]) -> None:
        for k in keys:
            self.rows.pop(k, None)

    def flush(self, force: bool = True) -> None:
        if not self._dirty or (not force and time.monotonic() - self._last < self.min_interval):
            return
        table = pa.Table.from_pylist([self.rows[k] for k in sorted(self.rows)], schema=SCHEMA)
        tmp = f"{self.path}.tmp{os.getpid()}"
        pq.write_table(table, tmp, compression="zstd")
        os.replace(tmp, self.path)
        self._dirty = False
        self._last = time.monotonic()
