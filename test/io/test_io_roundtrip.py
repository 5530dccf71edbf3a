"""CSV <-> Parquet <-> MCAP through `clutch-sim convert`: names, units, metadata and every bit kept, any plant."""
from __future__ import annotations

import itertools
import json
import os

import numpy as np
import pyarrow.parquet as pq
import pytest

from clutch_sim_ros.cli import main as cli_main
from clutch_sim_ros.errors import CodecError
from clutch_sim_ros.io.benchlog import read_csv_careful, read_log, write_csv, write_log
from clutch_sim_ros.io.parquet_log import METADATA_KEY

from ..mcap.helpers import cli, rosbags_decoded
from ..mcap.test_mcap_convert import assert_same_log

META = {"rig": "bench-A", "unit_serial": "TX-0042", "note": "a: b, c", "p_supply_setpoint_bar": "10"}
FORMS = {"csv": "log.csv", "parquet": "log.parquet", "mcap": "log.mcap", "bag": "logbag"}


@pytest.fixture
def bench_csv(tmp_path) -> str:
    """A wet-clutch bench CSV in non-SI units (mA, bar, psi), full-precision noise, an extra column.

    (Time in s: MCAP carries time as integer ns, so a time_ms column survives MCAP to the ns, not to the bit.)"""
    rng = np.random.default_rng(11)
    n = 1200
    t_s = np.arange(n) / 1000.0
    path = str(tmp_path / "bench.csv")
    write_csv(path, {"time_s": t_s, "current_cmd_mA": np.where(t_s > 0.1, 630.0, 0.0),
                     "p_supply_bar": 10 + rng.normal(0, 0.02, n), "p_clutch_psi": rng.normal(58.0, 0.3, n),
                     "oil_temp_degC": 60 + rng.normal(0, 0.1, n)}, META,
              formats={"time_s": "%.3f", "current_cmd_mA": "%.0f", "p_supply_bar": "%.17g",
                       "p_clutch_psi": "%.17g", "oil_temp_degC": "%.17g"})
    return path


def _assert_same(a, b) -> None:
    assert_same_log(a, b)
    assert a.units == b.units


def _convert(*args: str) -> None:
    assert cli_main(["convert", *args]) == 0


def test_io_units_are_si_after_reading(bench_csv):
    log = read_log(bench_csv)
    assert list(log.columns) == ["time_s", "current_cmd_A", "p_supply_Pa", "p_clutch_Pa", "oil_temp_C"]
    assert log.units == {"time_s": "s", "current_cmd_A": "A", "p_supply_Pa": "Pa", "p_clutch_Pa": "Pa",
                         "oil_temp_C": "C"}
    assert log.t[1] == 0.001 and log.current_cmd.max() == 630.0 * 1e-3
    assert 3.8e5 < np.median(log.p_clutch) < 4.2e5 and abs(log.supply_setpoint(0.0) - 1e6) < 1e4
    assert log.metadata == META
    _assert_same(log, read_csv_careful(bench_csv))  # the pyarrow path and the careful parser agree bit for bit


@pytest.mark.parametrize("first,second", list(itertools.permutations(FORMS, 2)))
def test_io_convert_every_direction_is_bit_exact(bench_csv, tmp_path, first, second):
    src = read_log(bench_csv)
    a, b = str(tmp_path / FORMS[first]), str(tmp_path / ("2" + FORMS[second]))
    _convert(bench_csv, a)
    _convert(a, b)
    _assert_same(src, read_log(a))
    _assert_same(src, read_log(b))


def test_io_csv_parquet_mcap_csv_keeps_names_units_metadata(bench_csv, tmp_path):
    pq_path, mcap_path, back = str(tmp_path / "a.parquet"), str(tmp_path / "b.mcap"), str(tmp_path / "c.csv")
    for a, b in ((bench_csv, pq_path), (pq_path, mcap_path), (mcap_path, back)):
        r = cli("convert", a, b)  # the console command, as a user runs it
        assert r.returncode == 0, r.stderr
    _assert_same(read_log(bench_csv), read_log(back))
    text = open(back).read()
    assert text.startswith("".join(f"# {k}: {v}\n" for k, v in META.items()) +
                           "time_s,current_cmd_A,p_supply_Pa,p_clutch_Pa,oil_temp_C\n")
    # the Parquet file itself, read with pyarrow.parquet: float64 fields with their unit, metadata as JSON
    schema = pq.read_schema(pq_path)
    assert schema.names == ["time_s", "current_cmd_A", "p_supply_Pa", "p_clutch_Pa", "oil_temp_C"]
    assert [f.metadata[b"unit"].decode() for f in schema] == ["s", "A", "Pa", "Pa", "C"]
    assert all(str(f.type) == "double" for f in schema)
    assert json.loads(schema.metadata[METADATA_KEY]) == META
    assert list(json.loads(schema.metadata[METADATA_KEY])) == list(META)  # order kept
    # the MCAP, read with rosbags: the pressure in Pa on its topic
    msgs = rosbags_decoded(mcap_path)
    p = np.array([m.fluid_pressure for topic, _, m in msgs if topic == "/bench/pressure"])
    assert np.array_equal(p, read_log(bench_csv).p_clutch)


def test_io_unit_suffixes_read_as_si_from_csv_and_foreign_parquet(tmp_path):
    """ms, mA, bar, psi columns in a CSV and in a Parquet file another tool wrote (no clutch_sim metadata)."""
    import pyarrow as pa

    k = np.arange(300, dtype=np.float64)
    raw = {"time_ms": k, "current_cmd_mA": 2.0 * k, "p_clutch_bar": k / 10, "p_supply_psi": 145.0 + 0 * k}
    csv_path, pq_path = str(tmp_path / "u.csv"), str(tmp_path / "u.parquet")
    write_csv(csv_path, raw, formats=dict.fromkeys(raw, "%.17g"))
    pq.write_table(pa.table(raw), pq_path)
    want = {"time_s": k * 1e-3, "current_cmd_A": 2.0 * k * 1e-3, "p_clutch_Pa": k / 10 * 1e5,
            "p_supply_Pa": (145.0 + 0 * k) * 6894.757293168361}
    for path in (csv_path, pq_path):
        log = read_log(path)
        assert list(log.columns) == list(want) and log.metadata == {}
        for name, vals in want.items():
            assert np.array_equal(log.columns[name], vals), (path, name)


def test_io_other_plant_columns_round_trip(tmp_path):
    """A plant-agnostic log (no current command): duty, cylinder pressure, piston position, in other units."""
    rng = np.random.default_rng(5)
    n = 400
    src = str(tmp_path / "amt.csv")
    write_csv(src, {"time_s": np.arange(n) * 0.002, "duty_2ND_1": rng.uniform(0, 1, n),
                    "p_cyl_bar": rng.uniform(0, 20, n), "x_piston_mm": rng.uniform(0, 12, n)},
              {"plant": "amt_actuator"}, formats={"time_s": "%.3f", "duty_2ND_1": "%.17g", "p_cyl_bar": "%.17g",
                                                   "x_piston_mm": "%.17g"})
    log = read_log(src, required=("time_s", "duty_2ND_1"))
    assert log.units == {"time_s": "s", "duty_2ND_1": "1", "p_cyl_Pa": "Pa", "x_piston_m": "m"}
    assert log.t[-1] == float("%.3f" % ((n - 1) * 0.002)) and log.columns["x_piston_m"].max() <= 12e-3
    for name in ("amt.parquet", "amt.mcap", "amtbag", "amt2.csv"):
        out = str(tmp_path / name)
        _convert(src, out, "--require", "time_s")
        _assert_same(log, read_log(out, required=("time_s",)))
    with pytest.raises(CodecError, match="current_cmd_A"):
        read_log(src)  # the wet-clutch default still requires its command
    with pytest.raises(CodecError, match=r"amt.csv: no column 'current_cmd_A' \(columns: time_s, duty_2ND_1"):
        log.current_cmd


def test_io_write_log_picks_the_codec_and_csv_keeps_its_precision(tmp_path):
    t = np.arange(50) / 1000.0
    cols = {"time_s": t, "current_cmd_A": np.full(50, 0.63049), "p_clutch_Pa": np.linspace(0, 1e6 / 3, 50)}
    for name in ("w.csv", "w.parquet", "w.mcap"):
        write_log(str(tmp_path / name), cols, {"rig": "x"})
        back = read_log(str(tmp_path / name))
        assert back.metadata == {"rig": "x"} and list(back.columns) == list(cols)
        exact = not name.endswith(".csv")
        assert np.array_equal(back.p_clutch, cols["p_clutch_Pa"]) == exact
    csv_back = read_log(str(tmp_path / "w.csv"))
    assert np.array_equal(csv_back.current_cmd, np.full(50, 0.63))  # %.3f: 1 mA
    assert np.array_equal(csv_back.p_clutch, [float("%.6g" % v) for v in cols["p_clutch_Pa"]])
    assert sorted(os.listdir(tmp_path)) == ["w.csv", "w.mcap", "w.parquet"]  # no temp files left
