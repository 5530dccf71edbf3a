"""Compile (or load) the numba caches of every bundled plant once: `python -m clutch_sim_ros.core.warmup`.

The set-up script runs it after installing the package, so that the first node process or CLI call does not
pay the cold compile. Each plant: a short simulation, a few real-time steps and a two-job batch.
"""

from __future__ import annotations

import sys
import time

import numpy as np

from .batch import simulate_batch
from .params import load_config
from .plant import Inputs, Plant
from .registry import plant_ids


def warm(plant_id: str) -> float:
    t0 = time.perf_counter()
    cfg = load_config(plant=plant_id)
    plant = Plant(cfg)
    model = cfg.plant
    t = np.arange(21) / 1000.0
    values = {s.name: np.zeros(t.size) for s in model.command_inputs()}
    inputs = Inputs.of(t, **values)
    plant.simulate(inputs)
    stp = plant.stepper()
    for _ in range(3):
        stp.step(stp._u_new.copy(), 1e-3)  # noqa: SLF001 - the stepper's own input vector
    simulate_batch([cfg, cfg], inputs)
    return time.perf_counter() - t0


def main() -> int:
    for pid in plant_ids():
        print(f"numba caches of {pid}: {warm(pid):.1f} s", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
