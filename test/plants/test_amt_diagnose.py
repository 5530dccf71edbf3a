"""The diagnosis on the second plant: a concealed leakage in AMT actuator logs is named with its value."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.io.benchlog import write_csv

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
G_LEAK = 5e-12


def test_concealed_leakage_in_amt_logs_is_named(tmp_path):
    cfg = load_config(plant="amt_actuator")
    rng = np.random.default_rng(5)
    paths = []
    for name in ("engage", "ramp"):
        t, inp = cfg.plant.profiles[name]()
        res = Plant(cfg.with_effects({"leakage": {"G_leak": G_LEAK}})).simulate(Inputs.of(t, **inp))
        path = str(tmp_path / f"{name}.csv")
        write_csv(path, {"time_s": t, "current_cmd_A": np.round(inp["current_cmd"], 3),
                         "p_cyl_Pa": res.p_cyl + rng.normal(0.0, 2000.0, t.size)}, {"rig": "amt-bench"})
        paths.append(path)
    rep = str(tmp_path / "REPORT.json")
    proc = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "diagnose", "--plant", "amt_actuator", *paths,
                           "--candidates", "leakage,dead_time,sensor_lag", "--json", rep,
                           "--save-model", str(tmp_path / "FITTED.yaml")],
                          capture_output=True, text=True, cwd=REPO, timeout=900)
    assert proc.returncode == 0, proc.stderr
    report = json.load(open(rep, encoding="utf-8"))
    assert report["effect"] == "leakage" and report["verdict"] == "explained"
    fitted = report["effects"][0]["params"]["G_leak"]
    assert 0.7 * G_LEAK < fitted < 1.4 * G_LEAK
    assert report["nrmse_after"] < 0.5 * report["nrmse_before"]
    assert load_config(str(tmp_path / "FITTED.yaml")).plant_id == "amt_actuator"
