"""Synthetic bench logs for the analysis tests: the core plant (+ one effect) + sensor noise + 12-bit quantisation."""
from __future__ import annotations

import os

import numpy as np

from clutch_sim_ros.core.params import ModelConfig
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile, staircase_profile, step_profile
from clutch_sim_ros.io.benchlog import write_csv

LSB = 25.0e5 / 4095


def short_programme() -> list[tuple[str, np.ndarray, np.ndarray, float]]:
    """Short versions of the standard programme (name, t, current, supply)."""
    t1, i1 = step_profile(duration=1.0, t_on=0.1, t_off=0.6)
    t2, i2 = staircase_profile(duration=1.4, levels=(0.4, 0.55, 0.7))
    t3, i3 = shift_profile(duration=1.0, high_hold=0.3)
    return [("step", t1, i1, 1.0e6), ("staircase", t2, i2, 1.0e6), ("shift", t3, i3, 1.2e6)]


def make_logs(config: ModelConfig, out_dir: str, noise_Pa: float = 1500.0, seed: int = 0,
              programme=None, sensor=None) -> list[str]:
    """`sensor(t, p)`: what the transducer makes of the true pressure (default: the pressure itself)."""
    rng = np.random.default_rng(seed)
    plant = Plant(config)
    paths = []
    for name, t, cur, sup in programme or short_programme():
        p = plant.simulate(Inputs.make(t, cur, sup)).p_clutch
        p = sensor(t, p) if sensor is not None else p
        pm = np.round(np.clip(p + rng.normal(0.0, noise_Pa, p.size), 0, 25e5) / LSB) * LSB
        ps = np.round((sup + rng.normal(0.0, noise_Pa, p.size)) / LSB) * LSB
        path = os.path.join(out_dir, f"{name}.csv")
        write_csv(path, {"time_s": t, "current_cmd_A": cur, "p_supply_Pa": ps, "p_clutch_Pa": pm},
                  {"rig": "test"}, formats={"p_supply_Pa": "%.1f", "p_clutch_Pa": "%.1f"})
        paths.append(path)
    return paths


def perturbed(config: ModelConfig, fractions: dict[str, float]) -> ModelConfig:
    """Uncertain parameters at the given fraction of their range (0 = min, 1 = max)."""
    vals = {n: r.min + fractions[n] * (r.max - r.min) for n, r in config.uncertain.items() if n in fractions}
    return config.with_params(**vals)


def resonant_sensor_line(f_hz: float, zeta: float):
    """A transducer on a stub line with a lightly damped mechanical resonance (second order, unit DC gain):
    rig-only physics, in no catalogue (the catalogue's sensor lag is first order plus delay and cannot ring)."""
    from scipy import signal

    def sense(t: np.ndarray, p: np.ndarray) -> np.ndarray:
        w = 2 * np.pi * f_hz
        b, a = signal.bilinear([w * w], [1.0, 2 * zeta * w, w * w], fs=1.0 / float(np.median(np.diff(t))))
        return signal.lfilter(b, a, p - p[0]) + p[0]

    return sense
