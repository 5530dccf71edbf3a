"""The bundled synthetic bench logs in bags/: CSV and MCAP equivalent, small, usable by `simulate`."""
from __future__ import annotations

import glob
import os

import numpy as np
import pytest

from clutch_sim_ros.io.benchlog import read_bench_csv, read_log
from clutch_sim_ros.io.mcap_log import write_bench_mcap

from .helpers import REPO, cli, rosbags_messages

BAGS = os.path.join(REPO, "bags")
NAMES = ("step_630mA_10bar", "staircase_10bar", "shift_10bar", "step_630mA_8bar")


def test_mcap_bags_present_small_and_documented():
    files = glob.glob(os.path.join(BAGS, "*.csv")) + glob.glob(os.path.join(BAGS, "*.mcap"))
    assert sum(os.path.getsize(f) for f in files) < 2_000_000
    readme = open(os.path.join(BAGS, "README.md")).read()
    assert "synthetic" in readme.lower() and "bench/make_bags.py" in readme
    for name in NAMES:
        assert os.path.isfile(os.path.join(BAGS, f"{name}.csv")) and os.path.isfile(os.path.join(BAGS, f"{name}.mcap"))
        assert name in readme


@pytest.mark.parametrize("name", NAMES)
def test_mcap_bag_csv_and_mcap_are_the_same_log(name, tmp_path):
    csv_path = os.path.join(BAGS, f"{name}.csv")
    mcap_path = os.path.join(BAGS, f"{name}.mcap")
    lines = open(csv_path).read().splitlines()
    header = next(ln for ln in lines if not ln.startswith("#"))
    assert header == "time_s,current_cmd_A,p_supply_Pa,p_clutch_Pa"
    a, b = read_bench_csv(csv_path), read_log(mcap_path)
    assert list(a.columns) == list(b.columns)
    for k in a.columns:
        assert np.array_equal(a.columns[k], b.columns[k]), k
    assert a.metadata == b.metadata and a.metadata["rig"].startswith("synthetic")
    assert 2.0 <= a.t[-1] - a.t[0] <= 3.0 and np.allclose(np.diff(a.t), 1e-3)
    # 12-bit 0-25 bar sensor: every pressure is a multiple of the LSB (to the CSV's 4 significant digits)
    lsb = 25e5 / 4095
    for col in ("p_clutch_Pa", "p_supply_Pa"):
        counts = a.columns[col] / lsb
        assert np.all(np.abs(counts - np.rint(counts)) < 0.9) and a.columns[col].min() >= 0
    # the MCAP is exactly what `convert` makes of the CSV (the bags are reproducible from each other)
    again = str(tmp_path / f"{name}.mcap")
    write_bench_mcap(a, again)
    assert open(again, "rb").read() == open(mcap_path, "rb").read()
    assert len(rosbags_messages(mcap_path)) == 3 * a.t.size


def test_mcap_simulate_accepts_mcap_bench_log(tmp_path):
    out_mcap, out_csv = str(tmp_path / "sim_mcap.csv"), str(tmp_path / "sim_csv.csv")
    r = cli("simulate", os.path.join(BAGS, "step_630mA_10bar.mcap"), "--out", out_mcap)
    assert r.returncode == 0, r.stderr
    assert "NRMSE vs measured p_clutch" in r.stdout
    r2 = cli("simulate", os.path.join(BAGS, "step_630mA_10bar.csv"), "--out", out_csv)
    assert r2.returncode == 0, r2.stderr
    a, b = read_bench_csv(out_mcap, required=("time_s",)), read_bench_csv(out_csv, required=("time_s",))
    for k in a.columns:  # the same simulation from either form of the log
        assert np.array_equal(a.columns[k], b.columns[k])
    assert a.p_clutch.max() > 4e5  # the 630 mA step engages the clutch
