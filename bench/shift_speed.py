"""Speed of the shift_hydraulics plant: the whole four-clutch system (averaged PWM) on the 1-2-3 upshift at
1 kHz output, as a multiple of real time, and against scipy Radau on the same equations (the plant's own rhs
and analytic Jacobian, core.reference.generic_reference) in the same run. Prints the machine load.

    python bench/shift_speed.py [--profile upshift_123] [--duration S] [--repeats 5] [--rtol 1e-6]

Radau calls the compiled rhs from Python (milliseconds per call): the whole 10 s profile takes ~20 min on a
loaded 2-core machine; --duration shortens both runs alike.
"""
from __future__ import annotations

import argparse
import os
import time

import numpy as np

from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.core.reference import generic_reference


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--profile", default="upshift_123")
    ap.add_argument("--duration", type=float, help="profile duration [s] (default: the profile's own)")
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--rtol", type=float, default=1e-6, help="Radau relative tolerance")
    a = ap.parse_args()
    plant = Plant(load_config(plant="shift_hydraulics"))
    t, u = plant.model.profiles[a.profile](duration=a.duration)
    inputs = Inputs.of(t, **u)
    plant.simulate(inputs)  # compile / load the cache
    walls = []
    for _ in range(a.repeats):
        t0 = time.perf_counter()
        res = plant.simulate(inputs)
        walls.append(time.perf_counter() - t0)
    fast = float(np.median(walls))
    t0 = time.perf_counter()
    ref = generic_reference(plant, inputs, rtol=a.rtol)
    radau = time.perf_counter() - t0
    span = float(t[-1] - t[0])
    def nrmse_of(name: str) -> float:
        p, q = res[name], ref[name]
        return float(np.sqrt(np.mean((p - q) ** 2)) / (np.max(q) - np.min(q)))

    nrmse = nrmse_of("p_2ND")
    print(f"load (1/5/15 min): {' '.join(f'{x:.2f}' for x in os.getloadavg())} on {os.cpu_count()} cores")
    print(f"{a.profile}: {span:.1f} s simulated, {t.size} samples, {len(plant.model.states)} states")
    print(f"fast path (SDIRK2, averaged PWM): {fast * 1e3:.1f} ms = {span / fast:.0f}x real time (median of {a.repeats})")
    print(f"scipy Radau rtol={a.rtol:g}: {radau:.2f} s = {span / radau:.2f}x real time, {int(ref['nfev'])} rhs calls")
    print(f"fast path is {radau / fast:.0f}x faster than Radau; NRMSE(p_2ND) vs Radau = {100 * nrmse:.3f} %")
    others = [s.name for s in plant.model.measured_outputs() if s.name != "p_2ND" and np.ptp(ref[s.name]) > 0]
    print("NRMSE vs Radau of the other measured outputs: "
          + ", ".join(f"{n} {100 * nrmse_of(n):.3f} %" for n in others))


if __name__ == "__main__":
    main()
