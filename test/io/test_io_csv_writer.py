"""The pyarrow CSV writer writes the very values the printf writer did: float(fmt % v), bit for bit."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clutch_sim_ros.io.benchlog import read_bench_csv, write_csv
from clutch_sim_ros.io.csv_log import default_format, round_like_printf

FORMATS = ["%.6f", "%.3f", "%.6g", "%.4g", "%.1f", "%.0f", "%.9g", "%.15g", "%.16g", "%.17g", "%.1g", "%.3e", "%.12f"]


def _printf(x: np.ndarray, fmt: str) -> np.ndarray:
    return np.array([float(fmt % v) for v in x.tolist()], dtype=np.float64)


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return bool(np.all((a.view(np.uint64) == b.view(np.uint64)) | (np.isnan(a) & np.isnan(b))))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(width=64), min_size=1, max_size=200), st.sampled_from(FORMATS))
def test_io_rounding_matches_printf_for_any_double(values, fmt):
    x = np.array(values, dtype=np.float64)
    assert _same_bits(round_like_printf(x, fmt), _printf(x, fmt))


@pytest.mark.parametrize("fmt", FORMATS)
def test_io_rounding_matches_printf_on_ties_and_plant_ranges(fmt):
    rng = np.random.default_rng(2)
    x = np.concatenate([
        np.arange(-4000, 4000) / 8.0, np.arange(-4000, 4000) / 2048.0,   # exact binary ties at many digits
        np.round(rng.uniform(0, 1e3, 20000), 3) + 0.0005,                # near-ties of %.3f
        np.arange(200000)[::7] / 1000.0,                                 # 1 kHz time stamps
        rng.normal(4e5, 2e5, 20000), rng.normal(0, 2e-3, 20000),          # pressures, positions
        rng.uniform(0, 1, 5000) * 10.0 ** rng.integers(-30, 30, 5000),   # every decade
        [0.0, -0.0, 9.9999995, 999999.5, 0.00095, 1e22, 1e23, 5e-324, float("inf"), float("nan")],
    ])
    assert _same_bits(round_like_printf(x, fmt), _printf(x, fmt))


def test_io_write_csv_reads_back_the_printf_values(tmp_path):
    rng = np.random.default_rng(9)
    n = 3000
    cols = {"time_s": np.arange(n) / 1000.0 + 1e-7, "current_cmd_A": rng.uniform(0, 1.2, n),
            "p_clutch_Pa": rng.normal(5e5, 3e5, n), "x_spool_m": rng.normal(0, 1e-4, n), "duty_2ND_1": rng.uniform(0, 1, n)}
    path = str(tmp_path / "w.csv")
    write_csv(path, cols, {"generator": "test"}, formats={"duty_2ND_1": "%.4g"})
    back = read_bench_csv(path)
    fmts = {c: default_format(c) for c in cols} | {"duty_2ND_1": "%.4g"}
    assert fmts["time_s"] == "%.6f" and fmts["current_cmd_A"] == "%.3f" and fmts["p_clutch_Pa"] == "%.6g"
    for c, vals in cols.items():
        assert _same_bits(back.columns[c], _printf(vals, fmts[c])), c
    assert back.metadata == {"generator": "test"}
