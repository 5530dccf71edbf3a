"""The compiled CSV writer writes the very text the printf writer did: `fmt % v`, byte for byte."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clutch_sim_ros.io.benchlog import read_bench_csv, write_csv
from clutch_sim_ros.io.csv_format import format_rows
from clutch_sim_ros.io.csv_log import default_format

FORMATS = ["%.6f", "%.3f", "%.6g", "%.4g", "%.1f", "%.0f", "%.9g", "%.15g", "%.16g", "%.17g", "%.1g", "%.0g",
           "%.3e", "%.0e", "%.12f", "%.6G", "%d"]


def _printf(x: np.ndarray, fmt: str) -> bytes:
    return "".join(f"{fmt % v}\n" for v in x.tolist()).encode()


@settings(max_examples=80, deadline=None)
@given(st.lists(st.floats(width=64), min_size=1, max_size=200), st.sampled_from(FORMATS[:-1]))
def test_io_format_rows_is_printf_for_any_double(values, fmt):
    x = np.array(values, dtype=np.float64)
    assert format_rows([x], [fmt]) == _printf(x, fmt)


@pytest.mark.parametrize("fmt", FORMATS[:-1])
def test_io_format_rows_is_printf_on_ties_and_plant_ranges(fmt):
    rng = np.random.default_rng(2)
    x = np.concatenate([
        np.arange(-4000, 4000) / 8.0, np.arange(-4000, 4000) / 2048.0,   # exact binary ties at many digits
        np.round(rng.uniform(0, 1e3, 20000), 3) + 0.0005,                # near-ties of %.3f
        np.arange(200000)[::7] / 1000.0,                                 # 1 kHz time stamps
        rng.normal(4e5, 2e5, 20000), rng.normal(0, 2e-3, 20000),          # pressures, positions
        rng.uniform(0, 1, 5000) * 10.0 ** rng.integers(-30, 30, 5000),   # every decade
        [0.0, -0.0, 9.9999995, 999999.5, 0.00095, 1e15, 1e16, 1e22, 1e23, 5e-324, float("inf"), float("nan")],
    ])
    assert format_rows([x], [fmt]) == _printf(x, fmt)


def test_io_format_rows_several_columns_and_other_formats():
    rng = np.random.default_rng(4)
    cols = [np.arange(500) / 1000.0, rng.normal(0, 1, 500), np.rint(rng.uniform(0, 99, 500))]
    fmts = ["%.3f", "%.4g", "%d"]
    want = "".join(",".join(f % v for f, v in zip(fmts, row)) + "\n" for row in zip(*(c.tolist() for c in cols)))
    assert format_rows(cols, fmts) == want.encode()


def test_io_write_csv_is_the_printf_file(tmp_path):
    """write_csv's file, byte for byte, is the one the per-cell printf writer wrote (header, metadata, rows)."""
    rng = np.random.default_rng(9)
    n = 3000
    cols = {"time_s": np.arange(n) / 1000.0 + 1e-7, "current_cmd_A": rng.uniform(0, 1.2, n),
            "p_clutch_Pa": rng.normal(5e5, 3e5, n), "x_spool_m": rng.normal(0, 1e-4, n),
            "duty_2ND_1": rng.uniform(0, 1, n)}
    path = str(tmp_path / "w.csv")
    write_csv(path, cols, {"generator": "test"}, formats={"duty_2ND_1": "%.4g"})
    fmts = [default_format(c) for c in cols][:-1] + ["%.4g"]
    assert fmts[:3] == ["%.6f", "%.3f", "%.6g"]
    rows = "".join(",".join(f % v for f, v in zip(fmts, row)) + "\n"
                   for row in zip(*(c.tolist() for c in cols.values())))
    assert open(path, "rb").read() == ("# generator: test\n" + ",".join(cols) + "\n" + rows).encode()
    back = read_bench_csv(path)
    assert list(back.columns) == list(cols) and back.metadata == {"generator": "test"}
