"""The truth generator: a simulated test rig that writes bench logs with ONE concealed effect (or none).

Kept apart from the diagnosis on purpose: it imports neither `clutch_sim_ros.core.effects` (the candidate
plug-ins) nor `clutch_sim_ros.analysis`; its effects are richer physical forms (truth/effects.py)
integrated by scipy's Radau on its own compiled right-hand side (truth/rig.py).

    info = generate_case("leakage", seed=3, out_dir="cases/c3")     # 4 logs + truth.json
    infos = generate_suite(n_per_effect=3, seed=1, out_dir="suite")  # shuffled, opaque case names

Each case: uncertain base parameters drawn uniformly within config/valve_clutch.yaml `uncertain:`, sensor
noise 0.01-0.03 bar rms, 12-bit quantisation on 0-25 bar, current command at 1 mA, the standard programme
(step 10 bar, staircase 10 bar, TCU shift 10 bar, step at 8 or 12 bar). The log metadata never names the
effect; the truth goes to `truth.json` next to the logs.
"""
from __future__ import annotations

import hashlib
import json
import math
import os
import time
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..plants.valve_clutch import kernel as K
from ..core.params import load_config
from ..plants.valve_clutch import PARAM_INDEX
from ..errors import ConfigError
from ..io.benchlog import write_csv
from .effects import CODES, DEAD, DEADBAND, TRUTH_EFFECTS
from .programme import standard_programme
from .rig import rig_simulate

__all__ = ["CaseInfo", "generate_case", "generate_suite", "EFFECT_IDS", "SENSOR_FULL_SCALE_PA", "SENSOR_BITS",
           "TRUTH_FILE"]

EFFECT_IDS: tuple[str, ...] = tuple(TRUTH_EFFECTS)
SENSOR_FULL_SCALE_PA = 25.0e5
SENSOR_BITS = 12
TRUTH_FILE = "truth.json"


@dataclass
class CaseInfo:
    """What generate_case wrote: the case directory, its logs, and the (concealed) truth."""

    case_dir: str
    effect: str                       # an effect id or "none"
    seed: int
    logs: list[str]
    truth_path: str
    seconds: float
    truth: dict = field(default_factory=dict, repr=False)


def _quantise(p: np.ndarray) -> np.ndarray:
    lsb = SENSOR_FULL_SCALE_PA / (2 ** SENSOR_BITS - 1)
    return np.round(np.clip(p, 0.0, SENSOR_FULL_SCALE_PA) / lsb) * lsb


def _play(u: np.ndarray, r: float) -> np.ndarray:
    """Play (backlash) operator of half-width r on the sampled command, starting relaxed."""
    z = np.empty_like(u)
    zk = float(u[0])
    for k, uk in enumerate(u):
        zk = min(max(zk, uk - r), uk + r)
        z[k] = zk
    return z


def _driver_input(effect: str, d: dict, t: np.ndarray, cmd: np.ndarray, rng: np.random.Generator):
    """The command as the valve driver receives it: (time grid, values), piecewise linear."""
    code = CODES[effect]
    if code == DEAD:
        jitter = rng.uniform(0.0, d["jitter_s"], t.size)
        return t + d["delay_s"] + jitter, cmd.copy()
    if code == DEADBAND:
        # play (driver hysteresis), then a deadband whose knee is rounded over ~knee_A: a PWM driver's
        # minimum duty does not switch the current on at one sharp threshold
        z = _play(cmd, d["hysteresis_half_A"])
        w = d["knee_A"]
        x = z - d["deadband_A"]
        soft = 0.5 * (x + np.sqrt(x * x + w * w))
        return t.copy(), np.maximum(soft - 0.5 * (-d["deadband_A"] + math.hypot(d["deadband_A"], w)), 0.0)
    return t.copy(), cmd.copy()


def _case_tag(effect: str, seed: int) -> str:
    return hashlib.sha256(f"{effect}:{seed}".encode()).hexdigest()[:10]


def generate_case(effect: str | None, seed: int, out_dir: str, rig: str = "bench-R",
                  tests: Sequence[int] | None = None) -> CaseInfo:
    """Draw one rig (base parameters, noise, one concealed effect or none), run the programme, write
    the four logs and truth.json into out_dir; deterministic for (effect, seed).

    `tests` selects programme entries by index (0 step, 1 staircase, 2 shift, 3 step at 8/12 bar) for
    quick runs; every log draws its noise from its own stream, so a subset reproduces the same files."""
    effect = "none" if effect in (None, "none") else effect
    if effect not in CODES:
        raise ConfigError(f"unknown truth effect '{effect}' (known: none, {', '.join(EFFECT_IDS)})")
    t_start = time.perf_counter()
    cfg = load_config(None)
    code = CODES[effect]
    rng = np.random.default_rng([int(seed), code])
    P = cfg.params.to_array()
    base = {}
    for name, rngd in cfg.uncertain.items():
        base[name] = float(rng.uniform(rngd.min, rngd.max))
        P[PARAM_INDEX[name]] = base[name]
    noise = float(rng.uniform(0.01e5, 0.03e5))
    second_supply = float(rng.choice([8.0e5, 12.0e5]))
    if effect == "none":
        eparams, E, form, equiv = {}, np.zeros(8), "nominal plant", {}
    else:
        te = TRUTH_EFFECTS[effect]
        eparams = te.draw(rng, P[K.K_A])
        E, form, equiv = te.pack(eparams), te.form, te.equivalent(eparams)
    os.makedirs(out_dir, exist_ok=True)
    tag = _case_tag(effect, seed)
    logs = []
    programme = standard_programme(second_supply)
    chosen = range(len(programme)) if tests is None else sorted(set(tests))
    for k in chosen:
        spec = programme[k]
        log_rng = np.random.default_rng([int(seed), code, 100 + k])
        t, cmd = spec.profile()
        tu, uu = _driver_input(effect, eparams, t, cmd, log_rng)
        res = rig_simulate(P, code, E, t, tu, uu, spec.supply_Pa)
        p_meas = _quantise(res["p_sensed"] + log_rng.normal(0.0, noise, t.size))
        ps_meas = _quantise(spec.supply_Pa + log_rng.normal(0.0, noise, t.size))
        path = os.path.join(out_dir, f"{spec.name}.csv")
        meta = {"rig": rig, "test": spec.label, "sample_rate_Hz": "1000", "p_supply_setpoint_bar": f"{spec.supply_Pa / 1e5:g}",
                "oil_temp_C": "60", "case": tag, "sensor": "p_clutch 0-25 bar 12 bit"}
        write_csv(path, {"time_s": t, "current_cmd_A": cmd, "p_supply_Pa": ps_meas, "p_clutch_Pa": p_meas}, meta,
                  formats={"p_supply_Pa": "%.1f", "p_clutch_Pa": "%.1f"})
        logs.append(path)
    truth = {"effect": effect, "form": form, "params": eparams, "candidate_equivalent": equiv,
             "base_params": base, "noise_rms_Pa": noise, "seed": int(seed), "case": tag,
             "logs": [os.path.basename(p) for p in logs], "supply_Pa": [programme[k].supply_Pa for k in chosen]}
    truth_path = os.path.join(out_dir, TRUTH_FILE)
    with open(truth_path, "w", encoding="utf-8") as fh:
        json.dump(truth, fh, indent=2)
    return CaseInfo(out_dir, effect, int(seed), logs, truth_path, time.perf_counter() - t_start, truth)


def _one(job: tuple) -> CaseInfo:
    eff, case_seed, case_dir, tests = job
    return generate_case(eff, case_seed, case_dir, tests=tests)


def generate_suite(n_per_effect: int, seed: int, out_dir: str, n_none: int | None = None,
                   effects: Sequence[str] | None = None, jobs: int = 1,
                   tests: Sequence[int] | None = None) -> list[CaseInfo]:
    """n_per_effect cases of every effect plus n_none (default 2 n_per_effect) effect-free cases, in a
    seeded random order under opaque names case_000, case_001, ...; writes suite.json (case list only)."""
    effects = list(EFFECT_IDS if effects is None else effects)
    for e in effects:
        if e not in TRUTH_EFFECTS:
            raise ConfigError(f"unknown truth effect '{e}' (known: {', '.join(EFFECT_IDS)})")
    n_none = 2 * n_per_effect if n_none is None else n_none
    if n_per_effect < 0 or n_none < 0 or n_per_effect * len(effects) + n_none == 0:
        raise ConfigError(f"need at least one case (n_per_effect = {n_per_effect}, n_none = {n_none})")
    rng = np.random.default_rng(seed)
    plan = [(e, k) for e in effects for k in range(n_per_effect)] + [("none", k) for k in range(n_none)]
    order = rng.permutation(len(plan))
    jobs_list = []
    for pos, j in enumerate(order):
        eff, k = plan[j]
        case_seed = int(seed) * 1000 + k
        jobs_list.append((eff, case_seed, os.path.join(out_dir, f"case_{pos:03d}"), tests))
    os.makedirs(out_dir, exist_ok=True)
    if jobs > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=jobs) as ex:
            infos = list(ex.map(_one, jobs_list))
    else:
        infos = [_one(j) for j in jobs_list]
    with open(os.path.join(out_dir, "suite.json"), "w", encoding="utf-8") as fh:
        json.dump({"seed": int(seed), "cases": [os.path.basename(i.case_dir) for i in infos]}, fh, indent=2)
    return infos
