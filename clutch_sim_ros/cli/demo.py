"""`clutch-sim demo`: the README's main job, end to end on bundled data.

1. simulate the built-in TCU shift profile and plot it;
2. bring up the ROS 2 node set (plant + TCU) in sim time and run a shift over real DDS;
3. diagnose a bundled bench log set that carries a concealed effect, printing the named effect,
   the explanation and the before/after NRMSE.
"""
from __future__ import annotations

import argparse
import glob
import json
import os
import time

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="end-to-end demo on bundled data (simulate, HIL bring-up, diagnose)",
                       description="Simulate the shift profile, run the ROS 2 node set in sim time, and diagnose a "
                                   "bundled bench log set with a concealed effect.")
    p.add_argument("--out", default="demo_out", help="output directory (default: demo_out)")
    p.add_argument("--skip-hil", action="store_true", help="skip the ROS 2 bring-up step")
    p.add_argument("--skip-diagnose", action="store_true", help="skip the diagnosis step")
    p.set_defaults(func=run)


def _bags_dir() -> str:
    here = os.path.dirname(os.path.abspath(__file__))
    cands = [os.path.join(here, "..", "..", "bags")]
    try:
        from ament_index_python.packages import get_package_share_directory

        cands.append(os.path.join(get_package_share_directory("clutch_sim_ros"), "bags"))
    except Exception:  # noqa: BLE001 - not installed as a ROS package: source tree only
        pass
    for c in cands:
        if os.path.isdir(c):
            return os.path.normpath(c)
    raise FileNotFoundError("bundled bags/ directory not found")


def run(args: argparse.Namespace) -> int:
    from . import main as cli_main

    os.makedirs(args.out, exist_ok=True)
    t0 = time.perf_counter()
    print("== 1/3 simulate the TCU shift profile ==", flush=True)
    rc = cli_main(["simulate", "--profile", "shift", "--out", os.path.join(args.out, "shift_sim.csv"),
                   "--plot", os.path.join(args.out, "shift_sim.png")])
    if rc:
        return rc
    if not args.skip_hil:
        print("\n== 2/3 ROS 2 node set in sim time: TCU shift over DDS ==", flush=True)
        rc = cli_main(["hil", "--sim-time", "--duration", "2.5", "--scenario", "shift", "--out", os.path.join(args.out, "hil")])
        if rc:
            return rc
    if not args.skip_diagnose:
        print("\n== 3/3 diagnose a bench log set with a concealed effect ==", flush=True)
        logs = sorted(glob.glob(os.path.join(_bags_dir(), "concealed_*.csv")))
        if not logs:
            raise FileNotFoundError(f"no bags/concealed_*.csv logs in {_bags_dir()}")
        report = os.path.join(args.out, "REPORT.json")
        rc = cli_main(["diagnose", *logs, "--json", report, "--save-model", os.path.join(args.out, "FITTED.yaml"),
                       "--report", os.path.join(args.out, "diagnosis")])
        if rc:
            return rc
        with open(report, encoding="utf-8") as fh:
            rep = json.load(fh)
        print(f"\nnamed effect : {rep['effect']}")
        print(f"explanation  : {rep['explanation']}")
        print(f"NRMSE        : {100 * rep['nrmse_before']:.2f} % before -> {100 * rep['nrmse_after']:.2f} % after")
    print(f"\ndemo finished in {time.perf_counter() - t0:.1f} s; outputs in {args.out}/")
    return 0
