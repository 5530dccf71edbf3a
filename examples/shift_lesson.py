"""Worked example 3: seed 002's lesson, reproduced by the diagnosis on the shift_hydraulics plant.

Seed 002 calibrated the 2ND clutch of its shift hydraulics against car data first WITHOUT the solenoid model
(the command pressure assumed to follow the duty cycle at once): the tuned values were unphysical (Table 2:
Cd 0.85 in, 0.15 out, a different clutch damping for engaging and for releasing) and did not hold at other
operating points. With the solenoid and command-chamber dynamics the tuned values were physical (Table 3) and
the model held. Here:

1. bench logs of the 2ND clutch from the FULL model (solenoid + command chamber, seed 002 Table 3 values,
   2 kPa sensor noise): the 3-4 upshift and the 4-3 downshift at 90 psi line pressure (3rd/4th gear), and the
   1-2 upshift at 150 psi (another operating point, held out);
2. the base model the diagnosis starts from has NO solenoid model (`solenoid_model: 0`: the command pressure
   follows (1 - duty) p_line through a fixed 10 ms lag), its discharge coefficients start at the theoretical
   0.61 (as in the seed) and are calibrated together with the clutch and accumulator damping within physical
   ranges;
3. the base is calibrated on each fit log alone and on both (the seed's Table 2), then `diagnose` names the
   missing physics, refits, and is judged on the held-out 150 psi log;
4. the seed's first attempt as it was (`--switched`, on by default): the command pressure switched between
   line pressure and zero with every PWM pulse (`pwm_switched: 1` with `solenoid_model: 0`), against logs of
   the switched full model (the rig), calibrated by a grid over the discharge coefficients (the seed's trial
   and error) and a least-squares polish: here the coefficients run to their bounds and the held-out error
   grows, as in the seed. Steps 1-3 run on the cycle-averaged models (seconds per fit instead of minutes).

Run:  python examples/shift_lesson.py [--out DIR] [--jobs N] [--no-switched]
      (the same diagnosis from the command line: printed at the end)
"""

from __future__ import annotations

import argparse
import itertools
import os
import sys
import time

import numpy as np
import yaml

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # run from a checkout without installing

from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model, set_jobs  # noqa: E402
from clutch_sim_ros.analysis.calibrate import bound_flags, calibrate, uncertain_fit_params  # noqa: E402
from clutch_sim_ros.analysis.dataset import load_logs  # noqa: E402
from clutch_sim_ros.analysis.diagnose import DiagnoseOptions, diagnose  # noqa: E402
from clutch_sim_ros.analysis.metrics import nrmse  # noqa: E402
from clutch_sim_ros.analysis.report import report_dict, save_fitted, write_report_json  # noqa: E402
from clutch_sim_ros.core.params import ModelConfig, config_from_dict, load_config  # noqa: E402
from clutch_sim_ros.core.plant import Inputs, Plant  # noqa: E402
from clutch_sim_ros.io.benchlog import write_csv  # noqa: E402
from clutch_sim_ros.plants.shift_hydraulics.schedule import CLUTCHES, shift_programme  # noqa: E402

#: the bench runs: (file, start gear, target gear); the last one is the held-out operating point
RUNS = (
    ("2nd_upshift_34_90psi.csv", 3, 4),
    ("2nd_downshift_43_90psi.csv", 4, 3),
    ("2nd_upshift_12_150psi.csv", 1, 2),
)
HELD_OUT = 2
T_SHIFT, DURATION, RATE = 0.8, 2.0, 1000.0  # s, s, Hz (the clutches of the start gear fill before the shift)
NOISE_PA = 2.0e3  # pressure-sensor noise (~0.3 psi)

#: the base's calibrated parameters and their physical ranges (sharp-edged orifices and metering edges
#: 0.55-0.8; damping within a decade of the seed's Table 3 values)
CALIBRATED = {
    "Cd_inc_2ND": (0.55, 0.80),
    "Cd_inf_2ND": (0.55, 0.80),
    "Cd_exf_2ND": (0.55, 0.80),
    "B_c_2ND": (2.0e3, 3.0e4),
    "B_a_2ND": (20.0, 400.0),
}
START_CD = 0.61  # the seed: "all discharge coefficients are assumed to be at the theoretical value, i.e. 0.61"

#: seed 002 Tables 2 (without) and 3 (with the solenoid dynamics), 2ND clutch; Table 2 has Bc for engaging / releasing
SEED_TABLE2 = {"Cd_inc_2ND": "0.85", "Cd_inf_2ND": "0.85", "Cd_exf_2ND": "0.15", "B_c_2ND": "8e3 / 2.5e3",
               "B_a_2ND": "89"}
SEED_TABLE3 = {"Cd_inc_2ND": "0.7", "Cd_inf_2ND": "0.61", "Cd_exf_2ND": "0.61", "B_c_2ND": "8e3", "B_a_2ND": "89"}

#: the switched runs: sub-steps per 1 ms sample (the 50 Hz carrier resolved to 0.1 ms), the first attempt's
#: command-pressure lag ("fills ... instantaneously": one sample), the grid of the seed's trial and error
SWITCHED_SUBSTEPS = 10
SWITCHED_TAU_CMD = 1.0e-3
CD_GRID = (0.55, 0.61, 0.7, 0.8)


def _switched(d: dict, substeps: int = SWITCHED_SUBSTEPS) -> dict:
    d["parameters"]["pwm_switched"] = 1.0
    d["solver"]["substeps"] = substeps
    return d


def bench_logs(out: str, seed: int = 2, switched: bool = False) -> list[str]:
    """The 2ND clutch's bench logs, simulated by the full model (the plant's defaults; `switched`: the PWM
    carrier resolved, as on the rig) with sensor noise."""
    d = load_config(plant="shift_hydraulics").to_dict()
    truth = config_from_dict(_switched(d), "switched rig") if switched else load_config(plant="shift_hydraulics")
    rng = np.random.default_rng(seed)
    t = np.arange(int(round(DURATION * RATE)) + 1) / RATE
    os.makedirs(out, exist_ok=True)
    paths = []
    for name, start, target in RUNS:
        duty = shift_programme(t, start, [(T_SHIFT, target)])
        res = Plant(truth).simulate(Inputs.of(t, **duty))
        cols = {"time_s": t, **{f"duty_{c}_1": duty[f"duty_{c}"] for c in CLUTCHES}}
        cols["p_2ND_Pa"] = res["p_2ND"] + rng.normal(0.0, NOISE_PA, t.size)
        path = os.path.join(out, name)
        write_csv(path, cols, {"rig": "2ND clutch, shift hydraulics bench", "shift": f"{start}-{target}"})
        paths.append(path)
    return paths


def first_attempt_config() -> ModelConfig:
    """Seed 002's first attempt as it was: the command pressure switched with every pulse."""
    d = _switched(base_config().to_dict())
    d["parameters"]["tau_cmd_lag"] = SWITCHED_TAU_CMD
    return config_from_dict(d, "shift_lesson first attempt (switched)")


def calibrate_first_attempt(out: str, max_nfev: int = 10) -> dict:
    """The switched first attempt calibrated on the two 90 psi logs of the switched rig: the Cd grid's best
    point, then least squares over all calibrated parameters from there (the landscape is rough under the
    ripple: a local fit from 0.61 stops at once). Returns values, bound flags, NRMSE per log."""
    t0 = time.perf_counter()
    paths = bench_logs(os.path.join(out, "switched_rig"), switched=True)
    cfg = first_attempt_config()
    logs = load_logs(paths, cfg, output="p_2ND")
    sim = BatchSimulator(cfg, logs)
    unc = uncertain_fit_params(cfg)
    fixed = {p.name: getattr(cfg.params, p.name) for p in unc}
    cds = [n for n in CALIBRATED if n.startswith("Cd_")]
    grid = [dict(fixed, **dict(zip(cds, v))) for v in itertools.product(CD_GRID, repeat=len(cds))]
    sims = sim.run([Model(g, {}) for g in grid], [0, 1])
    costs = [sum(nrmse(logs[k].p_meas, s[j]) ** 2 for j, k in enumerate((0, 1))) for s in sims]
    best = grid[int(np.argmin(costs))]
    res = calibrate(sim, unc, Model(best, {}), [0, 1], max_nfev=max_nfev)
    values = {p.name: p.from_unit(z) for p, z in zip(res.params, res.z)}
    final = sim.run([Model(values, {})], list(range(len(logs))))[0]
    nominal = sim.run([Model(fixed, {})], list(range(len(logs))))[0]
    return {
        "values": values,
        "grid_best": {n: best[n] for n in cds},
        "flags": [f["parameter"] + f" at its {f['bound']}" for f in bound_flags(res)],
        "nrmse": {lg.name: nrmse(lg.p_meas, s) for lg, s in zip(logs, final)},
        "nrmse_nominal": {lg.name: nrmse(lg.p_meas, s) for lg, s in zip(logs, nominal)},
        "runtime_s": time.perf_counter() - t0,
    }


def base_config() -> ModelConfig:
    """The model without the solenoid: seed 002's first attempt."""
    d = load_config(plant="shift_hydraulics").to_dict()
    d["parameters"].update(solenoid_model=0.0, Cd_inc_2ND=START_CD, Cd_inf_2ND=START_CD, Cd_exf_2ND=START_CD)
    d["uncertain"] = {k: {"min": lo, "max": hi} for k, (lo, hi) in CALIBRATED.items()}
    return config_from_dict(d, "shift_lesson base model")


def calibrate_base(cfg: ModelConfig, logs, fit_sets: dict[str, list[int]]) -> dict[str, dict]:
    """The base calibrated on each set of logs (the seed's trial-and-error tuning, here least squares)."""
    sim = BatchSimulator(cfg, logs)
    unc = uncertain_fit_params(cfg)
    nominal = Model({p.name: getattr(cfg.params, p.name) for p in unc}, {})
    out = {}
    for label, idx in fit_sets.items():
        res = calibrate(sim, unc, nominal, idx, max_nfev=40)
        values = {p.name: p.from_unit(z) for p, z in zip(res.params, res.z)}
        sims = sim.run([Model(values, {})], list(range(len(logs))))[0]
        out[label] = {
            "values": values,
            "flags": [f["parameter"] + f" at its {f['bound']}" for f in bound_flags(res)],
            "nrmse": {lg.name: nrmse(lg.p_meas, s) for lg, s in zip(logs, sims)},
        }
    return out


def table(per_log: dict[str, dict], fitted: dict[str, float], first: dict | None = None) -> str:
    truth = load_config(plant="shift_hydraulics").params
    keys = ("3-4 up", "4-3 down", "both") + (("switched first attempt",) if first else ())
    cals = dict(per_log, **({"switched first attempt": first} if first else {}))
    lines = [
        "| parameter | seed Table 2 (no solenoid) | base, 3-4 up alone | base, 4-3 down alone | base, both "
        + ("| switched first attempt, both " if first else "")
        + "| seed Table 3 (solenoid) | with solenoid_dynamics | bench truth |",
        "|---|---|---|---|---|---|---|---|" + ("---|" if first else ""),
    ]
    for name in CALIBRATED:
        cells = [f"{cals[k]['values'][name]:.4g}" + (" (bound)" if any(f.startswith(name + " ") for f in
                 cals[k]["flags"]) else "") for k in keys]
        lines.append(f"| {name} | {SEED_TABLE2[name]} | " + " | ".join(cells)
                     + f" | {SEED_TABLE3[name]} | {fitted[name]:.4g} | {getattr(truth, name):.4g} |")
    return "\n".join(lines)


def run(
    out: str, jobs: int | None = None, candidates: list[str] | None = None, switched: bool = True
) -> tuple[dict, str]:
    """The whole lesson: logs, base calibrations, diagnosis (and the switched first attempt); returns
    REPORT.json's content and the summary."""
    os.makedirs(out, exist_ok=True)
    t0 = time.perf_counter()
    set_jobs(jobs)
    paths = bench_logs(out)
    cfg = base_config()
    base_yaml = os.path.join(out, "base_no_solenoid.yaml")
    with open(base_yaml, "w") as fh:
        fh.write("# seed 002's first attempt: no solenoid model (written by examples/shift_lesson.py)\n")
        yaml.safe_dump(cfg.to_dict(), fh, sort_keys=False)
    logs = load_logs(paths, cfg, output="p_2ND")
    names = [lg.name for lg in logs]

    per_log = calibrate_base(cfg, logs, {"3-4 up": [0], "4-3 down": [1], "both": [0, 1]})
    d = diagnose(cfg, logs, DiagnoseOptions(candidates=candidates, validation=[HELD_OUT], jobs=jobs, progress=False))
    fitted_yaml = os.path.join(out, "FITTED.yaml")
    save_fitted(fitted_yaml, d, cfg)
    rep = report_dict(d, cfg, fitted_path=fitted_yaml, runtime_s=time.perf_counter() - t0)
    fitted = dict(rep["fitted_model"]["parameters"])
    first = calibrate_first_attempt(out) if switched else None
    held = names[HELD_OUT]
    per = {p["log"]: p for p in rep["per_log"]}
    rep["lesson"] = {
        "base_calibrations": per_log,
        "held_out_log": held,
        "nrmse_heldout_base": per_log["both"]["nrmse"][held],
        "nrmse_heldout_after": per[held]["nrmse_heldout_after"],
        "fitted": fitted,
    }
    if first:
        rep["lesson"]["switched_first_attempt"] = first
    write_report_json(os.path.join(out, "REPORT.json"), rep)

    lines = [f"bench logs (full model with solenoid dynamics, {NOISE_PA / 1e3:.0f} kPa noise): {', '.join(names)}",
             "", "Calibrated WITHOUT the solenoid (base), and after the diagnosis (seed 002 Tables 2-3):", "",
             table(per_log, fitted, first), "", "NRMSE of p_2ND per log [%]:",
             "| log | base, calibrated on both fit logs | with the named effect(s), fitted on the fit logs |",
             "|---|---|---|"]
    for n in names:
        role = " (held out)" if n == held else ""
        after = per[n]["nrmse_heldout_after"] if n == held else per[n]["nrmse_after"]
        lines.append(f"| {n}{role} | {100 * per_log['both']['nrmse'][n]:.2f} | {100 * after:.2f} |")
    if first:
        lines += ["", "the seed's first attempt as it was (command pressure switched with each pulse), on logs of "
                  f"the switched rig, calibrated on the two 90 psi logs (Cd grid best {first['grid_best']}, "
                  f"{first['runtime_s']:.0f} s):", "| log | nominal (Cd 0.61) | calibrated |", "|---|---|---|"]
        for n in names:
            role = " (held out)" if n == held else ""
            lines.append(f"| {n}{role} | {100 * first['nrmse_nominal'][n]:.2f} | {100 * first['nrmse'][n]:.2f} |")
        lines.append(f"  its flags (at a range bound): {', '.join(first['flags']) or 'none'}")
    flags = sorted({f for k in per_log.values() for f in k["flags"]})
    lines += ["", f"base flags (at a range bound): {', '.join(flags) or 'none'}",
              f"diagnosis: verdict {d.verdict}; effects: {', '.join(e['effect'] for e in d.effects) or d.effect}"]
    unc = rep.get("uncertainty", {}).get("solenoid_dynamics.sol_share")
    if unc:
        lines.append(f"  sol_share = {unc['value']:.3g} (95 % interval {unc['ci95'][0]:.3g} - {unc['ci95'][1]:.3g}; "
                     "1 = the plant's solenoid model)")
    lines += [f"  {d.explanation}", "",
              f"wrote {out}/REPORT.json, FITTED.yaml, base_no_solenoid.yaml and the logs "
              f"({time.perf_counter() - t0:.0f} s)",
              "the same diagnosis from the command line:",
              "  clutch-sim diagnose " + " ".join(os.path.join(out, n) for n in names)
              + f" --config {base_yaml} --output p_2ND --validate {HELD_OUT} --json R.json --save-model F.yaml"]
    return rep, "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="shift_lesson_out", help="output directory (logs, model YAML, report)")
    ap.add_argument("--jobs", type=int, default=None, help="simulation threads (default: all cores)")
    ap.add_argument("--candidates", default=None, help="comma-separated effect ids (default: all for this plant)")
    ap.add_argument("--no-switched", action="store_true",
                    help="skip the switched first attempt (about two minutes of switched simulations)")
    args = ap.parse_args(argv)
    cands = [c.strip() for c in args.candidates.split(",")] if args.candidates else None
    _, summary = run(args.out, args.jobs, cands, switched=not args.no_switched)
    print(summary)
    return 0


if __name__ == "__main__":
    sys.exit(main())
