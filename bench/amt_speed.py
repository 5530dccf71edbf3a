#!/usr/bin/env python3
"""Speed and accuracy of the AMT clutch actuator (seed 004) — a benchmark script, not a timed test.

In one run, on the `engage` profile (2 s at 1 kHz output):
  * the fast path's real-time factor (Plant.simulate incl. its initial equilibration; median of repeats, the
    first call's JIT excluded), wall and CPU;
  * scipy Radau on the same equations (core.reference.generic_reference) at rtol 1e-6, and the ratio;
  * the NRMSE (seed 004 eq. 12) of both against a tight Radau reference (rtol 1e-8);
  * the seed's Dymola figure (0.88 s CPU for 7 s of the WHOLE AMT) next to it.
For the nominal plant (LuGre plunger friction: stick-slip) and for a frictionless plunger (F_s_pl = F_c_pl = 0),
with the plant's solver settings (the local-error test on: solver.local_error_tol) and, side by side, the
fixed 1 ms step without it (`--local-error-tol 0`).

    python bench/amt_speed.py [--repeats 7] [--variant nominal|frictionless|both] [--substeps 2] [--newton-tol 1e-2]
                              [--local-error-tol 1000]
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from clutch_sim_ros.core.params import load_config  # noqa: E402
from clutch_sim_ros.core.plant import Inputs, Plant  # noqa: E402
from clutch_sim_ros.core.reference import generic_reference  # noqa: E402

DYMOLA_CPU_S = 0.88     # seed 004 §3: CPU time of a 7 s simulation of the whole AMT, Dymola DASSL tol 1e-4
DYMOLA_SIM_S = 7.0


def nrmse(ref: np.ndarray, sim: np.ndarray) -> float:
    """Seed 004 eq. 12: RMS of the error normalised by the reference's range."""
    return float(np.sqrt(np.mean(((ref - sim) / np.ptp(ref)) ** 2)))


def timed(fn, repeats: int):
    walls, cpus, res = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), res


def run(variant: str, repeats: int, substeps: int | None = None, newton_tol: float | None = None,
        local_error_tol: float | None = None) -> None:
    cfg = load_config(plant="amt_actuator")
    solver = cfg.solver
    if substeps is not None or newton_tol is not None:  # a solver setting other than the plant's default
        solver = dataclasses.replace(solver, substeps=substeps or solver.substeps,
                                     newton_tol=newton_tol or solver.newton_tol)
    if local_error_tol is not None:
        solver = dataclasses.replace(solver, local_error_tol=local_error_tol)
    cfg = dataclasses.replace(cfg, solver=solver)
    if variant == "frictionless":
        cfg = cfg.with_params(F_s_pl=0.0, F_c_pl=0.0)
    plant = Plant(cfg)
    t, u = plant.model.profiles["engage"]()
    inp = Inputs.of(t, **u)
    sim_s = float(t[-1] - t[0])
    plant.simulate(inp)  # JIT / cache load, excluded
    w_fast, c_fast, res = timed(lambda: plant.simulate(inp), repeats)
    w_tight, _, tight = timed(lambda: generic_reference(plant, inp, rtol=1e-8), 1)
    w_rad, c_rad, rad = timed(lambda: generic_reference(plant, inp, rtol=1e-6), max(1, repeats // 3))
    print(f"--- amt_actuator, {variant} plunger friction, engage profile ({sim_s:.1f} s at 1 kHz output), "
          f"{cfg.solver.substeps} sub-step(s), newton_tol {cfg.solver.newton_tol:g}, "
          f"local_error_tol {cfg.solver.local_error_tol:g}{' (off: fixed step)' if not cfg.solver.local_error_tol else ''}")
    print(f"fast path      : {w_fast * 1e3:8.2f} ms wall ({c_fast * 1e3:.2f} ms CPU) -> real-time factor "
          f"{sim_s / w_fast:7.1f}x wall, {sim_s / c_fast:.1f}x CPU")
    print(f"Radau rtol 1e-6: {w_rad * 1e3:8.1f} ms wall ({c_rad * 1e3:.1f} ms CPU), nfev {int(rad['nfev'])} -> "
          f"ratio fast/Radau {w_rad / w_fast:.1f}x wall, {c_rad / c_fast:.1f}x CPU")
    print(f"tight Radau rtol 1e-8: {w_tight:.1f} s wall")
    for name in ("p_cyl", "x_piston"):
        print(f"NRMSE vs tight reference, {name:8s}: fast {100 * nrmse(tight[name], res[name]):.4f} %, "
              f"Radau 1e-6 {100 * nrmse(tight[name], rad[name]):.4f} %")
    per_s = c_fast / sim_s
    print(f"seed 004 Dymola: {DYMOLA_CPU_S} s CPU for {DYMOLA_SIM_S} s of the WHOLE AMT (engine, gearbox with "
          f"synchronisers, driveline, vehicle, clutch and valves; DASSL tol 1e-4, quad-core) = "
          f"{DYMOLA_SIM_S / DYMOLA_CPU_S:.1f}x real time; this actuator alone: {1 / per_s:.0f}x real time CPU "
          f"({per_s * DYMOLA_SIM_S:.3f} s CPU per 7 s). Their model is much bigger: not a like-for-like figure.")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--variant", choices=("nominal", "frictionless", "both"), default="both")
    ap.add_argument("--substeps", type=int, help="solver sub-steps per 1 ms sample (default: the plant's, 1)")
    ap.add_argument("--newton-tol", type=float, help="Newton tolerance (default: the plant's, 1e-3)")
    ap.add_argument("--local-error-tol", type=float,
                    help="local-error test tolerance (default: the plant's, and the fixed step 0 beside it)")
    a = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} {os.getloadavg()[1]:.2f} {os.getloadavg()[2]:.2f} "
          f"({os.cpu_count()} CPUs)")
    for v in (("nominal", "frictionless") if a.variant == "both" else (a.variant,)):
        run(v, a.repeats, a.substeps, a.newton_tol, a.local_error_tol)
        if a.local_error_tol is None and v == "nominal":  # the fixed step beside it, in the same run
            run(v, a.repeats, a.substeps, a.newton_tol, 0.0)
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
