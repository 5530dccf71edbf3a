#!/usr/bin/env python3
"""Wall time of `clutch-sim diagnose` for 3 logs x 3 s at 1 kHz over the whole effect catalogue (target <= 60 s).

    python bench/diagnose_speed.py [--jobs 2] [--effect dead_time] [--repeat 1]

The logs are the standard programme (630 mA step + release, staircase up/down, TCU shift at 12 bar), 3 s each,
made with the core plant + one effect + 0.015 bar noise + 12-bit quantisation. The CLI runs as a subprocess,
so the figure includes start-up and the (cached) compilation; a warm-up run fills numba's cache first.
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)


def make_logs(out_dir: str, effect: str, seed: int = 0) -> list[str]:
    from clutch_sim_ros.core.effects import get_effect
    from clutch_sim_ros.core.params import load_config
    from clutch_sim_ros.core.plant import Inputs, Plant
    from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile, staircase_profile, step_profile
    from clutch_sim_ros.io.benchlog import write_csv

    cfg = load_config()
    if effect != "none":
        cfg = cfg.with_effects({effect: dict(getattr(get_effect(effect), "typical", {}))})
    rng = np.random.default_rng(seed)
    lsb = 25e5 / 4095
    paths = []
    for name, (t, i), sup in (("step", step_profile(duration=3.0), 1.0e6),
                              ("staircase", staircase_profile(duration=3.0), 1.0e6),
                              ("shift", shift_profile(duration=3.0), 1.2e6)):
        p = Plant(cfg).simulate(Inputs.make(t, i, sup)).p_clutch
        pm = np.round(np.clip(p + rng.normal(0, 1500.0, p.size), 0, 25e5) / lsb) * lsb
        path = os.path.join(out_dir, f"{name}.csv")
        write_csv(path, {"time_s": t, "current_cmd_A": i, "p_supply_Pa": np.full(t.size, sup), "p_clutch_Pa": pm},
                  {"rig": "speed-bench"}, formats={"p_clutch_Pa": "%.1f"})
        paths.append(path)
    return paths


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--effect", default="dead_time")
    ap.add_argument("--repeat", type=int, default=1)
    a = ap.parse_args()
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", AMENT_PREFIX_PATH=sys.prefix,
               PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    with tempfile.TemporaryDirectory() as d:
        logs = make_logs(d, a.effect)
        cmd = [sys.executable, "-m", "clutch_sim_ros", "diagnose", *logs, "--json", os.path.join(d, "R.json"),
               "--save-model", os.path.join(d, "F.yaml"), "--jobs", str(a.jobs), "--quiet"]
        subprocess.run(cmd + ["--candidates", "leakage"], env=env, check=True, capture_output=True)
        for k in range(a.repeat):
            r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
            t0 = time.perf_counter()
            subprocess.run(cmd, env=env, check=True, capture_output=True)
            wall = time.perf_counter() - t0
            r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
            cpu = (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)
            rep = json.load(open(os.path.join(d, "R.json")))
            print(f"diagnose 3 logs x 3 s, 1 kHz, {len(rep['ranking'])} candidates, --jobs {a.jobs}: wall {wall:.1f} s "
                  f"(CPU {cpu:.1f} s, load avg {os.getloadavg()[0]:.1f}), {rep['n_simulations']} simulations, "
                  f"effect '{rep['effect']}' (concealed: {a.effect}), NRMSE {100 * rep['nrmse_before']:.2f} % -> "
                  f"{100 * rep['nrmse_after']:.2f} %; target <= 60 s: {'OK' if wall <= 60 else 'MISSED'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
