#!/usr/bin/env python3
"""Speed benchmark of the physics core (a benchmark script, not a timed test).

Prints, for 10 s of simulated time at 1 kHz (shift + staircase + shift + staircase profiles):
  * the fast path's real-time factor (Plant.simulate incl. the initial equilibration; median of runs),
  * the Radau reference's real-time factor at rtol 1e-9 and at the loosest rtol that reaches the fast
    path's accuracy, and the ratio fast / Radau in the same run,
  * the per-Stepper.step() cost from a Python loop (median, p99) as a node would call it,
  * batched throughput (simulated s per wall s) for 64 and 128 parameter sets drawn within the uncertain
    ranges, numba threads = 2,
  * the fast path's NRMSE vs Radau 1e-9, and the CLI start-up time with a cached JIT.

    python bench/plant_speed.py [--repeats 7] [--skip-radau] [--skip-cli] [--compare-rev REV [--rounds 4]]

`--compare-rev REV` checks REV out into a temporary git worktree and times it against this tree in the same
run, alternating rounds of both (bench/_plant_timing.py in a fresh process per round and tree): the plant
protocol port's before/after speed check (REV 41ab96e is the last commit before the port).

Wall-clock figures depend on the machine load (printed); CPU-time figures are printed next to them.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))

from clutch_sim_ros.core.batch import simulate_batch  # noqa: E402
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.plants.valve_clutch import PARAM_INDEX  # noqa: E402
from clutch_sim_ros.core.plant import Inputs, Plant  # noqa: E402
from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile, staircase_profile  # noqa: E402
from clutch_sim_ros.core.reference import reference_simulate  # noqa: E402

SUPPLY = 1.0e6


def ten_second_input() -> Inputs:
    """10 s at 1 kHz: shift (2 s), staircase (3 s), shift, staircase."""
    _, i1 = shift_profile(duration=2.0)
    _, i2 = staircase_profile(duration=3.0)
    cur = np.concatenate([i1[:-1], i2[:-1], i1[:-1], i2[:-1], [0.0]])
    t = np.arange(cur.size) / 1000.0
    return Inputs.make(t, cur, SUPPLY)


def nrmse(ref: np.ndarray, sim: np.ndarray) -> float:
    return float(np.sqrt(np.mean(((ref - sim) / np.ptp(ref)) ** 2)))


def timed(fn, repeats: int) -> tuple[float, float, object]:
    """(median wall s, median CPU s, last result)."""
    walls, cpus, res = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        res = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return float(np.median(walls)), float(np.median(cpus)), res


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--skip-radau", action="store_true")
    ap.add_argument("--skip-cli", action="store_true")
    ap.add_argument("--compare-rev", default="", help="time this git revision against the working tree, same run")
    ap.add_argument("--rounds", type=int, default=4, help="--compare-rev: alternating rounds per tree")
    args = ap.parse_args()
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    if args.compare_rev:
        return compare_revisions(args.compare_rev, args.rounds, args.repeats)

    cfg = load_config()
    plant = Plant(cfg)
    inp = ten_second_input()
    t_sim = float(inp.t[-1] - inp.t[0])
    rows: list[tuple[str, str]] = []
    print(f"load average before: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; 10 s at 1 kHz = {inp.t.size} samples")

    # ---- fast path ----
    plant.simulate(inp)  # JIT / cache load
    w, c, fast = timed(lambda: plant.simulate(inp), args.repeats)
    rtf_fast = t_sim / w
    rows.append(("fast path real-time factor (median wall)", f"{rtf_fast:.0f}x  ({1e3 * w:.1f} ms; CPU {t_sim / c:.0f}x)"))
    stp = plant.stepper(0.0, SUPPLY)
    wq, _, _ = timed(lambda: plant.stepper(0.63, SUPPLY), args.repeats)
    rows.append(("equilibration (Stepper construction)", f"{1e3 * wq:.2f} ms"))

    # ---- Radau reference ----
    if not args.skip_radau:
        w9, c9, ref9 = timed(lambda: reference_simulate(plant, inp, rtol=1e-9), 1)
        err_fast = nrmse(ref9["p_clutch"], fast.p_clutch)
        rows.append(("fast path NRMSE vs Radau rtol 1e-9", f"{100 * err_fast:.4f} %"))
        rows.append(("Radau rtol 1e-9 real-time factor", f"{t_sim / w9:.2f}x  ({w9:.2f} s; CPU {t_sim / c9:.2f}x)"))
        match = None
        for rtol in (1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6, 3e-7, 1e-7):
            wr, cr, refr = timed(lambda rtol=rtol: reference_simulate(plant, inp, rtol=rtol), 1)
            err = nrmse(ref9["p_clutch"], refr["p_clutch"])
            print(f"  Radau rtol {rtol:.0e}: NRMSE {100 * err:.4f} %, {t_sim / wr:.2f}x real time")
            if err <= err_fast:
                match = (rtol, wr, cr, err)
                break
        if match is not None:
            rtol, wr, cr, err = match
            rows.append((f"Radau at the same accuracy (rtol {rtol:.0e}, NRMSE {100 * err:.4f} %)",
                         f"{t_sim / wr:.2f}x  ({wr:.2f} s; CPU {t_sim / cr:.2f}x)"))
            rows.append(("ratio fast / Radau (same accuracy, same run)", f"{wr / w:.0f}x wall, {cr / c:.0f}x CPU"))
        rows.append(("ratio fast / Radau rtol 1e-9 (same run)", f"{w9 / w:.0f}x wall, {c9 / c:.0f}x CPU"))

    # ---- Stepper.step from a Python loop ----
    u = inp.current
    step = stp.step
    for k in range(1, 500):  # warm-up
        step(float(u[k]), SUPPLY, 1e-3)
    stp = plant.stepper(float(u[0]), SUPPLY)
    step = stp.step
    dts = np.empty(u.size - 1)
    clock = time.perf_counter_ns
    for k in range(1, u.size):
        uk = float(u[k])
        a = clock()
        step(uk, SUPPLY, 1e-3)
        dts[k - 1] = clock() - a
    dts *= 1e-3
    rows.append(("Stepper.step() from Python, median / p99", f"{np.median(dts):.2f} / {np.percentile(dts, 99):.2f} us"))

    # ---- batched ----
    import numba

    rng = np.random.default_rng(2024)
    base = cfg.params.to_array()
    simulate_batch(np.tile(base, (2, 1)), inp, threads=2)  # JIT / cache load
    for n in (64, 128):
        Pb = np.tile(base, (n, 1))
        for name, r in cfg.uncertain.items():
            Pb[:, PARAM_INDEX[name]] = rng.uniform(r.min, r.max, n)
        w0, c0 = time.perf_counter(), time.process_time()
        res = simulate_batch(Pb, inp, threads=2)
        wb, cb = time.perf_counter() - w0, time.process_time() - c0
        assert res.ok.all()
        rows.append((f"batched, {n} parameter sets x 10 s, 2 threads", f"{n * t_sim / wb:.0f} sim s / wall s  (CPU {cb:.2f} s, wall {wb:.2f} s)"))
    rows.append(("numba threads available", str(numba.config.NUMBA_NUM_THREADS)))

    # ---- CLI start-up ----
    if not args.skip_cli:
        out = os.path.join(tempfile.mkdtemp(), "x.csv")
        cmd = [sys.executable, "-m", "clutch_sim_ros", "simulate", "--profile", "step", "--out", out]
        subprocess.run(cmd, check=True, capture_output=True, cwd=os.path.dirname(HERE))  # populate the cache
        times = []
        for _ in range(3):
            w0 = time.perf_counter()
            subprocess.run(cmd, check=True, capture_output=True, cwd=os.path.dirname(HERE))
            times.append(time.perf_counter() - w0)
        rows.append(("CLI `simulate --profile step` start-to-end (cached JIT, median of 3)", f"{np.median(times):.2f} s"))

    print(f"load average after: {os.getloadavg()[0]:.2f}")
    width = max(len(r[0]) for r in rows)
    print("\n" + "-" * (width + 50))
    for k, v in rows:
        print(f"{k:<{width}}  {v}")
    print("-" * (width + 50))
    return 0


def compare_revisions(rev: str, rounds: int, repeats: int) -> int:
    """Before/after in one run: REV (a temporary worktree) and this tree, alternating, medians and ratios."""
    import json
    import shutil

    root = os.path.dirname(HERE)
    other = tempfile.mkdtemp(prefix="plant_speed_")
    shutil.rmtree(other)
    subprocess.run(["git", "-C", root, "worktree", "add", "--detach", other, rev], check=True, capture_output=True)
    probe = os.path.join(HERE, "_plant_timing.py")
    try:
        trees = {f"{rev} (before)": other, "working tree (after)": root}
        results: dict[str, dict[str, list[float]]] = {k: {"simulate_s": [], "simulate_cpu_s": [], "step_us": []}
                                                      for k in trees}
        per_round: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}  # (simulate, step) medians
        print(f"load average before: {os.getloadavg()[0]:.2f}; warming the numba caches of both trees ...")
        for name, tree in trees.items():  # populate each tree's numba cache (a cold compile is not timed)
            subprocess.run([sys.executable, probe, tree, "1"], check=True, capture_output=True, cwd=tree)
        for r in range(rounds):
            for name, tree in (trees.items() if r % 2 == 0 else reversed(list(trees.items()))):
                out = subprocess.run([sys.executable, probe, tree, str(repeats)], check=True, capture_output=True,
                                     text=True, cwd=tree).stdout.strip().splitlines()[-1]
                data = json.loads(out)
                for k in results[name]:
                    results[name][k] += data[k]
                per_round[name].append((float(np.median(data["simulate_s"])), float(np.median(data["step_us"]))))
        med = {n: (float(np.median(v["simulate_s"])), float(np.median(v["step_us"])),
                   float(np.percentile(v["step_us"], 99))) for n, v in results.items()}
        print(f"load average after: {os.getloadavg()[0]:.2f}")
        for n, (sim, st, p99) in med.items():
            print(f"{n:<28} simulate 10 s: {1e3 * sim:7.2f} ms ({10.0 / sim:5.0f}x real time)   "
                  f"Stepper.step median {st:5.2f} us, p99 {p99:5.2f} us")
        (b_sim, b_st, _), (a_sim, a_st, _) = med.values()
        print(f"after / before: simulate {a_sim / b_sim:.3f}, Stepper.step median {a_st / b_st:.3f} "
              f"({rounds} alternating rounds x {repeats} repeats per tree)")
        b_cpu, a_cpu = (float(np.median(v["simulate_cpu_s"])) for v in results.values())
        print(f"simulate thread CPU time: before {1e3 * b_cpu:.2f} ms, after {1e3 * a_cpu:.2f} ms, "
              f"after / before {a_cpu / b_cpu:.3f}")
        (b_rounds, a_rounds) = per_round.values()
        sim_r = [a[0] / b[0] for a, b in zip(a_rounds, b_rounds)]
        step_r = [a[1] / b[1] for a, b in zip(a_rounds, b_rounds)]
        print(f"per round (adjacent runs): simulate after/before median {np.median(sim_r):.3f} "
              f"[{min(sim_r):.3f}..{max(sim_r):.3f}], Stepper.step {np.median(step_r):.3f} "
              f"[{min(step_r):.3f}..{max(step_r):.3f}]")
    finally:
        subprocess.run(["git", "-C", root, "worktree", "remove", "--force", other], capture_output=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
