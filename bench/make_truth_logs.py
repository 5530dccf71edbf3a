#!/usr/bin/env python3
"""Generate a concealed-effect suite with the truth generator (the rig) and print how long it took.

    python bench/make_truth_logs.py --out /tmp/truth_suite --n-per-effect 3 --seed 1 [--jobs 2] [--check]

Prints seconds per case (per effect and overall; the first case includes loading numba's cache) and, with
--check, the residual RMS of every case against the nominal plant with that case's drawn base parameters,
in units of its sensor noise (how visible each concealed effect is; 'none' should read ~1).
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, help="suite directory (case_000/, ... and suite.json)")
    ap.add_argument("--n-per-effect", type=int, default=3)
    ap.add_argument("--n-none", type=int, default=None, help="effect-free cases (default 2 x n-per-effect)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--effects", nargs="*", help="subset of effect ids")
    ap.add_argument("--check", action="store_true", help="print residual RMS vs the nominal plant / noise")
    args = ap.parse_args(argv)

    import tempfile

    import numpy as np

    from clutch_sim_ros.errors import ClutchSimError
    from clutch_sim_ros.truth import generate_case, generate_suite

    try:
        t0 = time.perf_counter()
        with tempfile.TemporaryDirectory() as tmp:
            generate_case("none", 0, tmp, tests=[0])   # numba cache load / compile, not timed below
        warm = time.perf_counter() - t0
        t1 = time.perf_counter()
        infos = generate_suite(args.n_per_effect, args.seed, args.out, n_none=args.n_none, effects=args.effects,
                               jobs=args.jobs)
        wall = time.perf_counter() - t1
    except ClutchSimError as exc:
        print(f"make_truth_logs: {exc}", file=sys.stderr)
        return 2
    per = {}
    for i in infos:
        per.setdefault(i.effect, []).append(i.seconds)
    print(f"warm-up (numba cache load / compile): {warm:.1f} s")
    print(f"{len(infos)} cases x 4 logs in {wall:.1f} s wall with {args.jobs} job(s): "
          f"{wall / len(infos):.2f} s per case (wall), {statistics.mean(i.seconds for i in infos):.2f} s per case "
          f"(one core), max {max(i.seconds for i in infos):.2f} s")
    for eff in sorted(per):
        print(f"  {eff:17s} mean {statistics.mean(per[eff]):5.2f} s  max {max(per[eff]):5.2f} s  (n={len(per[eff])})")
    if args.check:
        from clutch_sim_ros.core.params import load_config
        from clutch_sim_ros.core.plant import Inputs, Plant
        from clutch_sim_ros.io.benchlog import read_log

        cfg = load_config()
        print("residual RMS vs nominal plant (drawn base parameters) / noise RMS, per log:")
        for i in sorted(infos, key=lambda x: x.effect):
            plant = Plant(cfg.with_params(**i.truth["base_params"]))
            ratios = []
            for path in i.logs:
                lg = read_log(path)
                sim = plant.simulate(Inputs.make(lg.t, lg.current_cmd, lg.supply_setpoint(1e6))).p_clutch
                ratios.append(float(np.sqrt(np.mean((lg.p_clutch - sim) ** 2))) / i.truth["noise_rms_Pa"])
            print(f"  {os.path.basename(i.case_dir)} {i.effect:17s} " + " ".join(f"{r:6.1f}" for r in ratios))
    return 0


if __name__ == "__main__":
    sys.exit(main())
