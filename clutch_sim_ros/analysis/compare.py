"""Model vs bench: simulate each log, NRMSE overall and per phase, residual statistics, noise floor."""

from __future__ import annotations

import os
from typing import Any, Sequence

import numpy as np

from ..core.params import ModelConfig
from .batchsim import BatchSimulator, Model
from .dataset import LogData
from .locate import locate_windows
from .metrics import noise_floor, nrmse, residual_stats
from .phases import segments

__all__ = ["compare_logs", "plot_compare"]


def compare_logs(config: ModelConfig, logs: Sequence[LogData]) -> dict[str, Any]:
    """Per log: NRMSE (plant reference §7) overall and per phase, residual stats, noise floor, windows."""
    sim = BatchSimulator(config, logs)
    sims = sim.run([Model({}, {k: dict(v) for k, v in config.effects.items()})])[0]
    out_logs = []
    for lg, ps in zip(logs, sims):
        if ps is None:
            from ..errors import SimulationError

            raise SimulationError(f"{lg.path}: the model does not simulate this log")
        plant = config.plant
        lab = plant.label_phases(lg.t, lg.input_values, {lg.output: ps}, config.params)
        per_phase = {}
        span = lg.span
        for k, name in enumerate(plant.phases):
            m = lab == k
            if np.count_nonzero(m) >= 5:
                r = (lg.p_meas[m] - ps[m]) / span
                per_phase[name] = {
                    "nrmse": float(np.sqrt(np.mean(r * r))),
                    "samples": int(np.count_nonzero(m)),
                    "mean_residual_Pa": float(np.mean(lg.p_meas[m] - ps[m])),
                }
        sigma = noise_floor(lg.p_meas)
        out_logs.append(
            {
                "log": lg.name,
                "path": lg.path,
                "nrmse": nrmse(lg.p_meas, ps),
                "per_phase": per_phase,
                "residual": residual_stats(lg.p_meas, ps),
                "noise_floor_Pa": sigma,
                "noise_nrmse": sigma / span,
                "supply_Pa": lg.supply,
                "conditions": dict(lg.conditions),
                "output": lg.output,
                "windows": [w.to_dict() for w in locate_windows(lg, ps, config.params, sigma)],
                "_sim": ps,
                "_segments": segments(lab, plant.phases),
            }
        )
    return {"config": config.source, "nrmse_mean": float(np.mean([x["nrmse"] for x in out_logs])), "logs": out_logs}


def plot_compare(out_dir: str, result: dict[str, Any], logs: Sequence[LogData]) -> list[str]:
    from .plots import plot_comparison

    os.makedirs(out_dir, exist_ok=True)
    files = []
    for k, (lg, res) in enumerate(zip(logs, result["logs"])):
        png = os.path.join(out_dir, f"{k:02d}_{os.path.splitext(lg.name)[0]}.png")
        plot_comparison(
            png,
            lg.t,
            lg.p_meas,
            {"simulated": res["_sim"]},
            res["_segments"],
            title=f"{lg.name}: NRMSE {100 * res['nrmse']:.2f} %",
            noise_sigma=res["noise_floor_Pa"],
        )
        files.append(png)
    return files
