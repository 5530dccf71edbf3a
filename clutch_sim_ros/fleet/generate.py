"""The fleet generator: short synthetic end-of-line logs of a production run, with a concealed drifting fault.

    info = generate_fleet("fleet", units=200, seed=1)   # fleet/logs/*.csv + fleet/truth.json

Every unit is one build of the valve + clutch: its uncertain parameters drawn within their tolerances
(config `uncertain:`), tested on one of three end-of-line rigs (each with its own sensor noise level) on one
production day, with two short tests (a TCU shift and a 630 mA step, 1.4 and 1.2 s at 1 kHz, 12-bit
pressure transducer on 0-25 bar, current command at 1 mA). From DRIFT_ONSET_DAY on, a share of the units
comes from a bad seal lot: clutch leakage (laminar + orifice, the truth generator's richer form) whose
strength grows linearly with the production day. The logs carry only bench metadata (unit, rig, date,
test); which units leak, and how much, goes to truth.json next to the logs' folder, never into a log.
The logs come from the truth generator's rig model (truth/rig.py), not from the kernel the diagnosis fits.
"""
from __future__ import annotations

import datetime as dt
import json
import math
import os
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from ..core.params import load_config
from ..plants.valve_clutch.profiles import shift_profile, step_profile
from ..errors import ConfigError
from ..io.benchlog import write_csv
from ..truth import SENSOR_BITS, SENSOR_FULL_SCALE_PA
from ..truth.effects import CODES, TRUTH_EFFECTS
from ..truth.physics import rig_parameters
from ..truth.rig import rig_simulate

__all__ = ["DRIFT_EFFECT", "LOG_DIR", "RIGS", "TRUTH_NAME", "FleetInfo", "generate_fleet"]

RIGS = {"EOL-1": 0.012e5, "EOL-2": 0.018e5, "EOL-3": 0.025e5}   # rig -> pressure sensor noise rms [Pa]
LOG_DIR = "logs"
TRUTH_NAME = "truth.json"
DRIFT_EFFECT = "leakage"
FIRST_DAY = dt.date(2026, 11, 2)     # a Monday
PRODUCTION_DAYS = 15                 # working days (Mon-Fri)
DRIFT_ONSET_DAY = 4                  # the bad seal lot enters production on this day (0-based)
BAD_LOT_SHARE = 0.4                  # of the units built from then on
# leak strength of the bad lot, from the onset day (lo) to the last day (hi): the truth form's parameters
# (a worn seal gap: mostly laminar flow, a little orifice flow)
LEAK_LO = {"G_laminar": 4.0e-12, "A_orifice_m2": 0.05e-7}
LEAK_HI = {"G_laminar": 2.5e-11, "A_orifice_m2": 0.2e-7}
SUPPLY_PA = 1.0e6
# fit on the shift (fill, two hold levels and a ramp), the step is held out (sorted by name, the last log of
# a set is the diagnosis' validation log)
TESTS = (("t1_shift", "tcu_shift_fastfill_ramp", lambda: shift_profile(duration=1.4)),
         ("t2_step", "step_630mA", lambda: step_profile(duration=1.2)))


@dataclass
class FleetInfo:
    out_dir: str
    log_dir: str
    truth_path: str
    units: list[dict]


def production_days(n: int) -> list[dt.date]:
    days, d = [], FIRST_DAY
    while len(days) < n:
        if d.weekday() < 5:
            days.append(d)
        d += dt.timedelta(days=1)
    return days


def _quantise(p: np.ndarray) -> np.ndarray:
    lsb = SENSOR_FULL_SCALE_PA / (2 ** SENSOR_BITS - 1)
    return np.round(np.clip(p, 0.0, SENSOR_FULL_SCALE_PA) / lsb) * lsb


def leak_at(day: int) -> dict[str, float]:
    """The bad lot's leak parameters on production day `day` (linear drift from onset to the last day)."""
    f = (day - DRIFT_ONSET_DAY) / max(PRODUCTION_DAYS - 1 - DRIFT_ONSET_DAY, 1)
    return {k: LEAK_LO[k] + f * (LEAK_HI[k] - LEAK_LO[k]) for k in LEAK_LO}


def plan_units(units: int, seed: int, share: float = BAD_LOT_SHARE) -> list[dict]:
    """Who is built when, on which rig, with which parameters and fault: the whole truth, deterministic."""
    cfg = load_config(None)
    rng = np.random.default_rng([int(seed), 15])
    days = production_days(PRODUCTION_DAYS)
    plan = []
    for i in range(units):
        day = i * PRODUCTION_DAYS // units
        rig = str(rng.choice(sorted(RIGS)))
        base = {name: float(rng.uniform(r.min, r.max)) for name, r in sorted(cfg.uncertain.items())}
        bad = day >= DRIFT_ONSET_DAY and rng.uniform() < share
        eparams = leak_at(day) if bad else {}
        truth = {"unit": f"SN{days[day]:%y%m%d}-{i:04d}", "rig": rig, "date": days[day].isoformat(), "day": day,
                 "effect": DRIFT_EFFECT if bad else "none", "params": eparams,
                 "candidate_equivalent": TRUTH_EFFECTS[DRIFT_EFFECT].equivalent(eparams) if bad else {},
                 "base_params": base, "noise_rms_Pa": RIGS[rig] * float(rng.uniform(0.9, 1.1)),
                 "noise_seed": [int(seed), 15, i]}
        plan.append(truth)
    return plan


def write_unit(unit: dict, log_dir: str) -> list[str]:
    """Run the unit's end-of-line tests on the rig model and write its logs."""
    cfg = load_config(None)
    P = rig_parameters(cfg.params.replace(**unit["base_params"]))
    effect = unit["effect"]
    code = CODES[effect]
    E = TRUTH_EFFECTS[effect].pack(unit["params"]) if effect != "none" else np.zeros(8)
    rng = np.random.default_rng(unit["noise_seed"])
    paths = []
    for stem, label, profile in TESTS:
        t, cmd = profile()
        res = rig_simulate(P, code, E, t, t, cmd, SUPPLY_PA)
        p_meas = _quantise(res["p_sensed"] + rng.normal(0.0, unit["noise_rms_Pa"], t.size))
        ps_meas = _quantise(SUPPLY_PA + rng.normal(0.0, unit["noise_rms_Pa"], t.size))
        meta = {"unit": unit["unit"], "rig": unit["rig"], "date": unit["date"], "test": label,
                "sample_rate_Hz": "1000", "p_supply_setpoint_bar": f"{SUPPLY_PA / 1e5:g}", "oil_temp_C": "60",
                "sensor": "p_clutch 0-25 bar 12 bit"}
        path = os.path.join(log_dir, f"{unit['unit']}_{stem}.csv")
        write_csv(path, {"time_s": t, "current_cmd_A": cmd, "p_supply_Pa": ps_meas, "p_clutch_Pa": p_meas}, meta,
                  formats={"p_supply_Pa": "%.1f", "p_clutch_Pa": "%.1f"})
        paths.append(path)
    return paths


def _write_job(job: tuple[dict, str]) -> list[str]:
    return write_unit(*job)


def generate_fleet(out_dir: str, units: int = 200, seed: int = 1, jobs: int = 1,
                   share: float = BAD_LOT_SHARE) -> FleetInfo:
    """Write OUT/logs/<unit>_t1_step.csv, <unit>_t2_shift.csv for every unit and OUT/truth.json."""
    if units < 1:
        raise ConfigError(f"--units must be >= 1, got {units}")
    if jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {jobs}")
    if not 0.0 <= share <= 1.0:
        raise ConfigError(f"--share must be within 0..1, got {share}")
    plan = plan_units(units, seed, share)
    log_dir = os.path.join(out_dir, LOG_DIR)
    os.makedirs(log_dir, exist_ok=True)
    jobs_list = [(u, log_dir) for u in plan]
    if jobs > 1:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            files = list(ex.map(_write_job, jobs_list, chunksize=4))
    else:
        files = [_write_job(j) for j in jobs_list]
    for u, f in zip(plan, files):
        u["logs"] = [os.path.basename(p) for p in f]
    truth = {"seed": int(seed), "units": plan, "drift": {
        "effect": DRIFT_EFFECT, "onset_day": DRIFT_ONSET_DAY, "share": share, "form": TRUTH_EFFECTS[DRIFT_EFFECT].form,
        "G_leak_equivalent_lo": TRUTH_EFFECTS[DRIFT_EFFECT].equivalent(LEAK_LO)["G_leak"],
        "G_leak_equivalent_hi": TRUTH_EFFECTS[DRIFT_EFFECT].equivalent(LEAK_HI)["G_leak"]}}
    truth_path = os.path.join(out_dir, TRUTH_NAME)
    tmp = truth_path + ".tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(truth, fh, indent=1)
    os.replace(tmp, truth_path)
    return FleetInfo(out_dir, log_dir, truth_path, plan)


def drift_strength(unit: dict) -> float:
    """The concealed leak of a unit as a laminar-equivalent G_leak [m^3/(s Pa)] (0 when it has none)."""
    g = unit.get("candidate_equivalent", {}).get("G_leak", 0.0)
    return float(g) if math.isfinite(g) else 0.0
