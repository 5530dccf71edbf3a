#!/usr/bin/env python3
"""Timing probe run by bench/plant_speed.py --compare-rev in one source tree (the given one first on sys.path).

Works with the code before the plant-protocol port (core/profiles.py) and after it (plants/valve_clutch):
prints one JSON line {simulate_s: [...], simulate_cpu_s: [...], step_us: [...]} for 10 s at 1 kHz (shift + staircase, twice).
"""
from __future__ import annotations

import json
import sys
import time

sys.path.insert(0, sys.argv[1])
import numpy as np  # noqa: E402

from clutch_sim_ros.core.params import load_config  # noqa: E402
from clutch_sim_ros.core.plant import Inputs, Plant  # noqa: E402

try:
    from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile, staircase_profile  # noqa: E402
except ImportError:  # before the port
    from clutch_sim_ros.core.profiles import shift_profile, staircase_profile  # noqa: E402

repeats = int(sys.argv[2])
_, i1 = shift_profile(duration=2.0)
_, i2 = staircase_profile(duration=3.0)
cur = np.concatenate([i1[:-1], i2[:-1], i1[:-1], i2[:-1], [0.0]])
t = np.arange(cur.size) / 1000.0
inp = Inputs.make(t, cur, 1.0e6)
plant = Plant(load_config())
plant.simulate(inp)
sim = []
sim_cpu = []  # thread CPU time: what the host's steal and other jobs do not add
for _ in range(repeats):
    w0, c0 = time.perf_counter(), time.thread_time()
    plant.simulate(inp)
    sim.append(time.perf_counter() - w0)
    sim_cpu.append(time.thread_time() - c0)
stp = plant.stepper(float(cur[0]), 1.0e6)
step = stp.step
for k in range(1, 500):
    step(float(cur[k]), 1.0e6, 1e-3)
stp = plant.stepper(float(cur[0]), 1.0e6)
step = stp.step
dts = np.empty(cur.size - 1)
clock = time.perf_counter_ns
for k in range(1, cur.size):
    uk = float(cur[k])
    a = clock()
    step(uk, 1.0e6, 1e-3)
    dts[k - 1] = clock() - a
print(json.dumps({"simulate_s": sim, "simulate_cpu_s": sim_cpu, "step_us": (dts * 1e-3).tolist()}))
