"""The truth generator: a simulated test rig that writes bench logs with concealed effects (or none).

Kept apart from the diagnosis on purpose: it imports neither the candidate plug-ins, nor the model's
kernel, nor `clutch_sim_ros.analysis` (only the config's parameter values, by name); its nominal physics
has its own forms (truth/physics.py), its effects are richer physical forms (truth/effects.py), integrated
by scipy's Radau on its own compiled right-hand side (truth/rig.py). A case conceals one catalogue effect,
a pair 'a+b' (one input-side effect, dead time or deadband, with one in-rig effect), rig-only physics in no
catalogue (truth/effects.py OUT_OF_CATALOGUE), or nothing; a single effect or nothing may sit on a base
drawn partly beyond the calibration ranges (`wide_base`).

    info = generate_case("leakage", seed=3, out_dir="cases/c3")     # 4 logs + truth.json
    infos = generate_suite(n_per_effect=3, seed=1, out_dir="suite")  # shuffled, opaque case names

Each case: uncertain base parameters drawn uniformly within config/valve_clutch.yaml `uncertain:` (or up to
half a range beyond either end, `wide_base`), sensor
noise 0.01-0.03 bar rms, 12-bit quantisation on 0-25 bar, current command at 1 mA, the standard programme
(step 10 bar, staircase 10 bar, TCU shift 10 bar, step at 8 or 12 bar). Nothing in a log's metadata
reveals its case; the truth goes to `truth.json` next to the logs.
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

from ..core.params import load_config
from ..errors import ConfigError
from ..io.benchlog import write_csv
from .effects import CODES, DEAD, DEADBAND, OUT_OF_CATALOGUE, TRUTH_EFFECTS
from .programme import standard_programme
from .physics import INDEX, K_A, rig_parameters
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
    code = CODES[effect] if effect else CODES["none"]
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


INPUT_SIDE = ("dead_time", "current_deadband")   # effects on the command, applied before the rig's ODE


def _split_pair(effect: str) -> tuple[str, str]:
    """A concealed pair 'a+b' as (input-side effect, in-rig effect): the rig's ODE holds one effect form,
    the driver input the other; '' where there is none."""
    parts = effect.split("+")
    inp = [p for p in parts if p in INPUT_SIDE]
    rig = [p for p in parts if p not in INPUT_SIDE]
    if len(parts) > 2 or len(inp) > 1 or len(rig) > 1 or any(p not in CODES or p == "none" for p in parts):
        raise ConfigError(f"unknown truth effect '{effect}' (known: none, {', '.join(EFFECT_IDS)}, or a pair "
                          f"'a+b' of one of {', '.join(INPUT_SIDE)} and one other)")
    return (inp[0] if inp else ""), (rig[0] if rig else "")


WIDE_BASE = 0.5   # a wide-base case draws every uncertain parameter up to half its range beyond either end


def generate_case(effect: str | None, seed: int, out_dir: str, rig: str = "bench-R",
                  tests: Sequence[int] | None = None, wide_base: bool = False) -> CaseInfo:
    """Draw one rig (base parameters, noise, one concealed effect, a concealed pair 'a+b', or none), run the
    programme, write the four logs and truth.json into out_dir; deterministic for (effect, seed).

    `tests` selects programme entries by index (0 step, 1 staircase, 2 shift, 3 step at 8/12 bar) for
    quick runs; every log draws its noise from its own stream, so a subset reproduces the same files."""
    effect = "none" if effect in (None, "none") else effect
    inp, in_rig = ("", "") if effect == "none" else _split_pair(effect)
    t_start = time.perf_counter()
    cfg = load_config(None)
    # one random stream per (seed, effect): a single effect keeps its historical stream
    code = CODES[effect] if effect in CODES else 100 + 11 * CODES[inp] + CODES[in_rig]
    rng = np.random.default_rng([int(seed), code])
    P = rig_parameters(cfg.params)
    base = {}
    outside = []
    for name, rngd in cfg.uncertain.items():
        spread = WIDE_BASE * (rngd.max - rngd.min) if wide_base else 0.0
        base[name] = float(rng.uniform(rngd.min - spread, rngd.max + spread))
        P[INDEX[name]] = base[name]
        if not rngd.min <= base[name] <= rngd.max:
            outside.append(name)
    noise = float(rng.uniform(0.01e5, 0.03e5))
    second_supply = float(rng.choice([8.0e5, 12.0e5]))
    eparams: dict = {}
    forms, equiv = [], {}
    E, rig_code = np.zeros(8), CODES["none"]
    for eff in (inp, in_rig):
        if not eff:
            continue
        te = TRUTH_EFFECTS[eff]
        d = te.draw(rng, P[K_A])
        eparams[eff] = d
        forms.append(te.form)
        equiv[eff] = te.equivalent(d)
        if eff == in_rig:
            E, rig_code = te.pack(d), CODES[eff]
    single = effect in CODES and effect != "none"
    kind = _kind(effect)
    if wide_base and kind == "single":
        kind = "single-wide-base"
    os.makedirs(out_dir, exist_ok=True)
    logs = []
    programme = standard_programme(second_supply)
    chosen = range(len(programme)) if tests is None else sorted(set(tests))
    for k in chosen:
        spec = programme[k]
        log_rng = np.random.default_rng([int(seed), code, 100 + k])
        t, cmd = spec.profile()
        tu, uu = _driver_input(inp, eparams.get(inp, {}), t, cmd, log_rng) if inp else (t.copy(), cmd.copy())
        res = rig_simulate(P, rig_code, E, t, tu, uu, spec.supply_Pa)
        p_meas = _quantise(res["p_sensed"] + log_rng.normal(0.0, noise, t.size))
        ps_meas = _quantise(spec.supply_Pa + log_rng.normal(0.0, noise, t.size))
        path = os.path.join(out_dir, f"{spec.name}.csv")
        # nothing in a log may reveal its case: no case tag, only what a real bench would write
        meta = {"rig": rig, "test": spec.label, "sample_rate_Hz": "1000", "p_supply_setpoint_bar": f"{spec.supply_Pa / 1e5:g}",
                "oil_temp_C": "60", "sensor": "p_clutch 0-25 bar 12 bit"}
        write_csv(path, {"time_s": t, "current_cmd_A": cmd, "p_supply_Pa": ps_meas, "p_clutch_Pa": p_meas}, meta,
                  formats={"p_supply_Pa": "%.1f", "p_clutch_Pa": "%.1f"})
        logs.append(path)
    truth = {"effect": effect, "effects": [e for e in (inp, in_rig) if e] if effect != "none" else [],
             "form": "; ".join(forms) or "nominal plant",
             "params": eparams[effect] if single else eparams,
             "candidate_equivalent": equiv[effect] if single else equiv,
             "kind": kind, "base_params": base, "base_outside_ranges": outside, "noise_rms_Pa": noise,
             "seed": int(seed), "case": _case_tag(effect, seed),
             "logs": [os.path.basename(p) for p in logs], "supply_Pa": [programme[k].supply_Pa for k in chosen]}
    truth_path = os.path.join(out_dir, TRUTH_FILE)
    with open(truth_path, "w", encoding="utf-8") as fh:
        json.dump(truth, fh, indent=2)
    return CaseInfo(out_dir, effect, int(seed), logs, truth_path, time.perf_counter() - t_start, truth)


def _kind(effect: str) -> str:
    """The benchmark's case kinds: single (a catalogue effect), pair, out-of-catalogue, effect-free (and
    single-wide-base: a single effect on a wide base, set by generate_case)."""
    if effect == "none":
        return "effect-free"
    if "+" in effect:
        return "pair"
    return "out-of-catalogue" if effect in OUT_OF_CATALOGUE else "single"


WIDE_STREAM = 5         # the random stream that picks the wide-base singles' first effect
WIDE_CASE_SEED = 500    # their case seeds start here, so none repeats a single case's draws on a wider base


def _one(job: tuple) -> CaseInfo:
    eff, case_seed, case_dir, tests, wide = job
    return generate_case(eff, case_seed, case_dir, tests=tests, wide_base=wide)


def generate_suite(n_per_effect: int, seed: int, out_dir: str, n_none: int | None = None,
                   effects: Sequence[str] | None = None, jobs: int = 1,
                   tests: Sequence[int] | None = None, n_pair: int | None = None,
                   n_ooc: int | None = None, n_wide: int = 0) -> list[CaseInfo]:
    """The benchmark suite, in a seeded random order under opaque names case_000, case_001, ...:
    n_per_effect cases of every catalogue effect (single), n_pair concealed pairs (default 3 n_per_effect:
    one input-side effect with one in-rig effect, drawn), n_ooc out-of-catalogue cases (default 2
    n_per_effect) and n_none effect-free cases (default 2 n_per_effect; every other one with its base
    parameters drawn partly outside the calibration ranges) and n_wide single catalogue effects on a base drawn
    partly outside the calibration ranges (kind single-wide-base, default none: a rig with an effect AND a base
    beyond its ranges, where a rule that lets an effect stand beside such a base pays its price; the effects in
    turn from a seeded start). Writes suite.json (case list only)."""
    singles = [e for e in EFFECT_IDS if e not in OUT_OF_CATALOGUE] if effects is None else list(effects)
    for e in singles:
        if e not in TRUTH_EFFECTS or e in OUT_OF_CATALOGUE:
            known = ", ".join(x for x in EFFECT_IDS if x not in OUT_OF_CATALOGUE)
            raise ConfigError(f"unknown truth effect '{e}' (known: {known})")
    n_none = 2 * n_per_effect if n_none is None else n_none
    n_pair = 3 * n_per_effect if n_pair is None else n_pair
    n_ooc = 2 * n_per_effect if n_ooc is None else n_ooc
    if min(n_per_effect, n_none, n_pair, n_ooc, n_wide) < 0 or (
        n_per_effect * len(singles) + n_none + n_pair + n_ooc + n_wide == 0
    ):
        raise ConfigError(f"need at least one case (n_per_effect = {n_per_effect}, n_none = {n_none})")
    rng = np.random.default_rng(seed)
    in_rig = [e for e in EFFECT_IDS if e not in INPUT_SIDE and e not in OUT_OF_CATALOGUE]
    pairs = [f"{rng.choice(INPUT_SIDE)}+{rng.choice(in_rig)}" for _ in range(n_pair)]
    # the wide-base singles draw from their own stream, so a suite without them is the suite it always was
    first_wide = int(np.random.default_rng([int(seed), WIDE_STREAM]).integers(len(singles)))
    wide_effects = [singles[(first_wide + k) % len(singles)] for k in range(n_wide)]
    plan = ([(e, k, False) for e in singles for k in range(n_per_effect)]
            + [(p, k, False) for k, p in enumerate(pairs)]
            + [(OUT_OF_CATALOGUE[k % len(OUT_OF_CATALOGUE)], k, False) for k in range(n_ooc)]
            + [("none", k, k % 2 == 1) for k in range(n_none)]
            + [(e, WIDE_CASE_SEED + k, True) for k, e in enumerate(wide_effects)])
    order = rng.permutation(len(plan))
    jobs_list = []
    for pos, j in enumerate(order):
        eff, k, wide = plan[j]
        case_seed = int(seed) * 1000 + k
        jobs_list.append((eff, case_seed, os.path.join(out_dir, f"case_{pos:03d}"), tests, wide))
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
