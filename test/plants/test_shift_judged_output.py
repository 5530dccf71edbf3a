"""A plant with several measured outputs is judged on the one a log is about: the simulation compared with a
log is the same signal as the log's measured column (seed 002's bench measured the 2ND clutch only)."""
from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pytest

from clutch_sim_ros.analysis.compare import compare_logs
from clutch_sim_ros.analysis.dataset import load_logs
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.errors import ConfigError
from clutch_sim_ros.io.benchlog import write_csv
from clutch_sim_ros.plants.shift_hydraulics import kernel as K

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    """A 2ND-clutch bench run (duty step 1 -> 0.35 -> 0.6) simulated by the plant, with sensor noise: one log
    with the 2ND pressure only, one with all five pressures."""
    cfg = load_config(plant="shift_hydraulics")
    t = np.arange(0, 1201) / 1000.0
    u = {f"duty_{c}": np.ones(t.size) for c in K.CLUTCHES}
    u["duty_2ND"] = np.where(t < 0.2, 1.0, np.where(t < 0.7, 0.35, 0.6))
    res = Plant(cfg).simulate(Inputs.of(t, **u))
    rng = np.random.default_rng(3)
    d = tmp_path_factory.mktemp("shift_bench")
    cols = {"time_s": t, **{f"duty_{c}_1": u[f"duty_{c}"] for c in K.CLUTCHES}}
    noisy = {n: res[n] + rng.normal(0.0, 2.0e3, t.size) for n in ("p_LR", "p_2ND", "p_UD", "p_OD", "p_line")}
    only_2nd = str(d / "bench_2nd_only.csv")
    write_csv(only_2nd, {**cols, "p_2ND_Pa": noisy["p_2ND"]}, {"rig": "2ND clutch bench"})
    every = str(d / "bench_all.csv")
    write_csv(every, {**cols, **{f"{n}_Pa": v for n, v in noisy.items()}}, {"rig": "shift bench"})
    return cfg, only_2nd, every, res


def test_a_log_with_the_2nd_pressure_only_is_compared_with_the_simulated_2nd_pressure(bench):
    cfg, only_2nd, _, res = bench
    logs = load_logs([only_2nd], cfg)
    assert logs[0].output == "p_2ND"
    r = compare_logs(cfg, logs)["logs"][0]
    # the model that made the log: only the noise remains (simulating p_LR instead would miss by > 30 %)
    assert r["output"] == "p_2ND" and r["nrmse"] < 0.01, r["nrmse"]
    assert np.ptp(res["p_LR"]) < 0.2 * np.ptp(res["p_2ND"])  # the LR clutch stays where it is: not p_2ND


def test_output_option_chooses_the_judged_output_of_a_log_with_every_pressure(bench):
    cfg, _, every, _ = bench
    assert load_logs([every], cfg)[0].output == "p_LR"  # default: the plant's first measured output
    logs = load_logs([every], cfg, output="p_2ND")
    assert logs[0].output == "p_2ND"
    assert compare_logs(cfg, logs)["logs"][0]["nrmse"] < 0.01
    with pytest.raises(ConfigError, match="no measured output 'p_3RD'"):
        load_logs([every], cfg, output="p_3RD")


def test_compare_cli_output_option(bench):
    _, _, every, _ = bench
    env = {**os.environ, "PYTHONPATH": REPO + os.pathsep + os.environ.get("PYTHONPATH", "")}
    run = [sys.executable, "-m", "clutch_sim_ros", "compare", every, "--plant", "shift_hydraulics"]
    ok = subprocess.run(run + ["--output", "p_2ND"], capture_output=True, text=True, env=env, timeout=300)
    assert ok.returncode == 0, ok.stderr
    nrmse = float(ok.stdout.split("mean NRMSE over 1 log(s):")[1].split("%")[0])
    assert nrmse < 1.0, ok.stdout
    bad = subprocess.run(run + ["--output", "p_3RD"], capture_output=True, text=True, env=env, timeout=300)
    assert bad.returncode != 0 and "Traceback" not in bad.stderr
    assert "no measured output 'p_3RD'" in bad.stderr and len(bad.stderr.strip().splitlines()) == 1
