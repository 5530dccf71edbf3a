#!/usr/bin/env python3
"""Make the bundled synthetic bench logs in bags/ (CSV + the equivalent MCAP), reproducibly.

Each log is the nominal plant (clutch_sim_ros.core.plant.Plant with the bundled config/valve_clutch.yaml)
driven by a standard-programme current profile (core/profiles.py), sampled at 1 kHz, then passed through a
model of the rig's pressure sensors: additive Gaussian noise (fixed seed per log) and 12-bit quantisation
over 0-25 bar, written with the plant reference's §6 number formats. The MCAP is `clutch-sim convert`
of that CSV (io/mcap_log.write_bench_mcap), so both carry bit-identical values.

    python bench/make_bags.py            # rewrite bags/*.csv, bags/*.mcap
    python bench/make_bags.py --out DIR  # somewhere else (the tests regenerate and compare bytes)
    python bench/make_bags.py --check    # regenerate in a temp dir and compare with bags/ (exit 1 on a difference)
"""
from __future__ import annotations

import argparse
import filecmp
import os
import sys
import tempfile

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

from clutch_sim_ros.core.params import load_config  # noqa: E402
from clutch_sim_ros.core.plant import Inputs, Plant  # noqa: E402
from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile, staircase_profile, step_profile  # noqa: E402
from clutch_sim_ros.io.benchlog import read_bench_csv, write_csv  # noqa: E402
from clutch_sim_ros.io.mcap_log import write_bench_mcap  # noqa: E402

SENSOR_FULL_SCALE_PA = 25e5          # 0-25 bar gauge
SENSOR_BITS = 12
LSB_PA = SENSOR_FULL_SCALE_PA / (2 ** SENSOR_BITS - 1)

# name, profile function + kwargs, supply [Pa], clutch-sensor noise [Pa rms], supply-sensor noise [Pa rms], seed
LOGS = (
    ("step_630mA_10bar", step_profile, {"duration": 2.0}, 10e5, 0.015e5, 0.02e5, 1001),
    ("staircase_10bar", staircase_profile, {"duration": 3.0}, 10e5, 0.02e5, 0.02e5, 1002),
    ("shift_10bar", shift_profile, {"duration": 2.0}, 10e5, 0.02e5, 0.025e5, 1003),
    ("step_630mA_8bar", step_profile, {"duration": 2.0}, 8e5, 0.01e5, 0.02e5, 1004),
)
FORMATS = {"time_s": "%.3f", "current_cmd_A": "%.3f", "p_supply_Pa": "%.4g", "p_clutch_Pa": "%.4g"}


def sensor(p: np.ndarray, noise_rms: float, rng: np.random.Generator) -> np.ndarray:
    """A 0-25 bar, 12-bit pressure sensor with additive white noise."""
    raw = p + rng.normal(0.0, noise_rms, p.shape)
    counts = np.clip(np.rint(raw / LSB_PA), 0, 2 ** SENSOR_BITS - 1)
    return counts * LSB_PA


def make(out_dir: str) -> list[str]:
    cfg = load_config(None)
    plant = Plant(cfg)
    written = []
    for name, prof, kw, supply, n_clutch, n_supply, seed in LOGS:
        t, cur = prof(**kw)
        res = plant.simulate(Inputs.make(t, cur, supply))
        rng = np.random.default_rng(seed)
        p_clutch = sensor(res.p_clutch, n_clutch, rng)
        p_supply = sensor(np.full_like(t, supply), n_supply, rng)
        meta = {
            "rig": "synthetic (clutch_sim_ros nominal plant, not a real bench)",
            "test": name,
            "generator": "bench/make_bags.py",
            "model_config": os.path.basename(cfg.source),
            "sample_rate_Hz": "1000",
            "p_supply_setpoint_bar": f"{supply / 1e5:g}",
            "sensor": f"0-25 bar, {SENSOR_BITS}-bit, noise clutch {n_clutch / 1e5:g} bar rms, supply {n_supply / 1e5:g} bar rms",
            "seed": str(seed),
        }
        csv_path = os.path.join(out_dir, f"{name}.csv")
        mcap_path = os.path.join(out_dir, f"{name}.mcap")
        write_csv(csv_path, {"time_s": t, "current_cmd_A": cur, "p_supply_Pa": p_supply, "p_clutch_Pa": p_clutch},
                  meta, formats=FORMATS)
        if os.path.exists(mcap_path):
            os.unlink(mcap_path)
        write_bench_mcap(read_bench_csv(csv_path), mcap_path)
        written += [csv_path, mcap_path]
    return written


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=os.path.join(REPO, "bags"), help="output directory (default: bags/)")
    ap.add_argument("--check", action="store_true", help="regenerate in a temp dir and compare with --out")
    a = ap.parse_args(argv)
    if a.check:
        with tempfile.TemporaryDirectory() as tmp:
            files = make(tmp)
            bad = [os.path.basename(f) for f in files
                   if not filecmp.cmp(f, os.path.join(a.out, os.path.basename(f)), shallow=False)]
        print("bags reproducible" if not bad else f"differ: {', '.join(bad)}")
        return 1 if bad else 0
    os.makedirs(a.out, exist_ok=True)
    files = make(a.out)
    total = sum(os.path.getsize(f) for f in files)
    for f in files:
        print(f"{f}: {os.path.getsize(f)} bytes")
    print(f"total {total / 1e6:.3f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())
