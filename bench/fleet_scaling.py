#!/usr/bin/env python3
"""Sets per minute of `fleet diagnose` with 1 and 2 Dask workers on the same generated fleet, in one run.

    python bench/fleet_scaling.py [--units 16] [--seed 1] [--fleet DIR] [--workers 1 2]

Each worker count gets a fresh LocalCluster (processes, 1 thread each); the clock starts once its workers
have loaded the kernel (the warm-up plugin), so cluster start-up is not counted. Prints the load average
too: the figures only mean something on a quiet machine. Also checks that every set's result is the same
whatever the number of workers.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("MPLBACKEND", "Agg")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--units", type=int, default=16)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--fleet", help="generated fleet directory (created if missing; default: a temp dir)")
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args(argv)

    from distributed import Client, LocalCluster

    from clutch_sim_ros.fleet.generate import LOG_DIR, generate_fleet
    from clutch_sim_ros.fleet.results import read_results
    from clutch_sim_ros.fleet.run import PLUGIN_NAME, kernel_warmup_plugin, run_fleet

    tmp = tempfile.TemporaryDirectory()
    fleet = args.fleet or os.path.join(tmp.name, "fleet")
    if not os.path.isdir(os.path.join(fleet, LOG_DIR)):
        t0 = time.perf_counter()
        generate_fleet(fleet, units=args.units, seed=args.seed, jobs=os.cpu_count() or 1)
        print(f"generated {args.units} units in {time.perf_counter() - t0:.1f} s")
    results, rates = {}, {}
    print(f"{'workers':>7} {'sets':>5} {'wall s':>8} {'sets/min':>9} {'load avg (1 min) before/after':>31}")
    for n in args.workers:
        out = os.path.join(tmp.name, f"results_{n}.parquet")
        with LocalCluster(n_workers=n, threads_per_worker=1, processes=True, host="127.0.0.1",
                          dashboard_address=None) as cluster, Client(cluster) as client:
            client.register_plugin(kernel_warmup_plugin(), name=PLUGIN_NAME)
            client.wait_for_workers(n)
            load0 = os.getloadavg()[0]
            t0 = time.perf_counter()
            s = run_fleet([os.path.join(fleet, LOG_DIR)], out, client=client, progress=False, log=lambda m: None)
            wall = time.perf_counter() - t0
        results[n] = {r["set_key"]: (r["effect"], r["nrmse_after"]) for r in read_results(out)}
        rates[n] = 60 * s.n_done / wall
        print(f"{n:7d} {s.n_done:5d} {wall:8.1f} {60 * s.n_done / wall:9.2f} {load0:15.2f} / {os.getloadavg()[0]:.2f}")
    first = results[args.workers[0]]
    same = all(r == first for r in results.values())
    print(f"results identical across worker counts: {'yes' if same else 'NO'}")
    if len(args.workers) >= 2:
        a, b = args.workers[0], args.workers[1]
        print(f"speed-up {b} vs {a} worker(s): {rates[b] / rates[a]:.2f}x (ideal {b / a:.1f}x on {os.cpu_count()} cores)")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
