"""`clutch-sim simulate` and the bench-log CSV reader: units, metadata, outputs, one-line errors."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from clutch_sim_ros.cli import main
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import make_profile
from clutch_sim_ros.io.benchlog import read_bench_csv, write_csv

COLUMNS = "time_s,p_clutch_Pa,p_reduced_Pa,x_spool_m,x_piston_m,q_valve_m3s,current_A"


def _log(path, units="si", supply=1e6, meta=None):
    t, i = make_profile("step", duration=0.6)
    res = Plant(load_config()).simulate(Inputs.make(t, i, supply))
    p = res.p_clutch
    if units == "si":
        cols = {"time_s": t, "current_cmd_A": i, "p_supply_Pa": np.full_like(t, supply), "p_clutch_Pa": p}
    else:  # the usual alternatives: ms, mA, bar, psi
        cols = {"time_ms": t * 1e3, "current_cmd_mA": i * 1e3, "p_supply_bar": np.full_like(t, supply / 1e5),
                "p_clutch_psi": p / 6894.757293168361}
    write_csv(str(path), cols, meta or {"rig": "unit-test", "test": "step_630mA"},
              formats={"time_ms": "%.3f", "current_cmd_mA": "%.0f", "p_clutch_psi": "%.9g", "p_supply_bar": "%.6g"})
    return t, i, p


def _read_sim(path):
    with open(path) as fh:
        lines = [ln for ln in fh if not ln.startswith("#")]
    assert lines[0].strip() == COLUMNS
    return np.loadtxt(lines[1:], delimiter=",")


def test_simulate_log_reproduces_the_plant(tmp_path):
    t, i, p = _log(tmp_path / "log.csv")
    out = tmp_path / "sim.csv"
    png = tmp_path / "sim.png"
    assert main(["simulate", str(tmp_path / "log.csv"), "--out", str(out), "--plot", str(png)]) == 0
    sim = _read_sim(out)
    assert sim.shape == (t.size, 7)
    np.testing.assert_allclose(sim[:, 0], t, atol=1e-9)
    np.testing.assert_allclose(sim[:, 1], p, rtol=1e-5, atol=1.0)
    assert png.stat().st_size > 10_000


def test_unit_suffixes_are_converted(tmp_path):
    _log(tmp_path / "si.csv")
    _log(tmp_path / "alt.csv", units="alt")
    a = read_bench_csv(str(tmp_path / "si.csv"))
    b = read_bench_csv(str(tmp_path / "alt.csv"))
    assert set(b.columns) == {"time_s", "current_cmd_A", "p_supply_Pa", "p_clutch_Pa"}
    np.testing.assert_allclose(b.t, a.t, atol=1e-9)
    np.testing.assert_allclose(b.current_cmd, a.current_cmd, atol=1e-9)
    np.testing.assert_allclose(b.p_clutch, a.p_clutch, rtol=1e-5, atol=1e-3)  # %.6g in the SI file
    assert b.metadata == {"rig": "unit-test", "test": "step_630mA"}


def test_supply_column_sets_the_supply(tmp_path):
    _log(tmp_path / "s8.csv", supply=8e5)
    out = tmp_path / "sim.csv"
    assert main(["simulate", str(tmp_path / "s8.csv"), "--out", str(out)]) == 0
    with open(out) as fh:
        assert "# p_supply_Pa: 800000" in fh.read()


@pytest.mark.parametrize("profile", ["step", "staircase", "shift"])
def test_builtin_profiles(tmp_path, profile):
    out = tmp_path / "sim.csv"
    assert main(["simulate", "--profile", profile, "--out", str(out)]) == 0
    sim = _read_sim(out)
    assert np.all(np.isfinite(sim)) and sim[:, 1].max() > 4e5


BAD = {
    "missing_column": ("time_s,p_clutch_Pa\n0.000,1\n0.001,2\n", "missing required column 'current_cmd_A'"),
    "nan": ("time_s,current_cmd_A\n0.000,0.1\n0.001,nan\n", ":3: column 'current_cmd_A': value is nan"),
    "text": ("time_s,current_cmd_A\n0.000,0.1\n0.001,abc\n", ":3: column 'current_cmd_A': not a number"),
    "time": ("# rig: x\ntime_s,current_cmd_A\n0.000,0.1\n0.002,0.1\n0.001,0.1\n", ":5: column 'time_s': time does not increase"),
    "unit": ("time_s,current_cmd_furlongs\n0.000,0.1\n0.001,0.1\n", "unknown unit suffix 'furlongs'"),
    "fields": ("time_s,current_cmd_A\n0.000,0.1\n0.001\n", ":3: expected 2 fields, got 1"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_logs_give_one_line_and_exit_2(tmp_path, case):
    text, msg = BAD[case]
    log = tmp_path / "bad.csv"
    log.write_text(text)
    out = tmp_path / "sim.csv"
    proc = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "simulate", str(log), "--out", str(out)],
                          capture_output=True, text=True, cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert msg in lines[0] and str(log) in lines[0]
    assert "Traceback" not in proc.stderr
    assert not out.exists()


def test_bad_config_key_is_one_line(tmp_path):
    cfg = tmp_path / "bad.yaml"
    src = open(load_config().source).read().replace("  K_e: 5000.0", "  K_e: 5000.0\n  K_ee: 1.0")
    cfg.write_text(src)
    proc = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "simulate", "--profile", "step", "--config", str(cfg),
                           "--out", str(tmp_path / "x.csv")], capture_output=True, text=True,
                          cwd=os.path.dirname(os.path.dirname(os.path.dirname(__file__))))
    assert proc.returncode == 2
    assert "unknown key 'parameters.K_ee'" in proc.stderr and len(proc.stderr.strip().splitlines()) == 1


def test_every_subcommand_has_help():
    from clutch_sim_ros.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    assert {"simulate", "demo"} <= set(sub.choices)
    for name, sp in sub.choices.items():
        assert sp.format_help().startswith("usage: clutch-sim " + name), name
