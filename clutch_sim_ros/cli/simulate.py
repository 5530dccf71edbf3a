"""`clutch-sim simulate`: drive the plant with a bench log (or a built-in profile) and write SIM.csv."""
from __future__ import annotations

import argparse
import os

import numpy as np

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate a bench log or a built-in profile",
                       description="Drive the plant with a log's current_cmd (and supply) or a built-in profile; "
                                   "write time_s,p_clutch_Pa,p_reduced_Pa,x_spool_m,x_piston_m,q_valve_m3s,current_A.")
    p.add_argument("log", nargs="?", help="bench log (.csv, .mcap or rosbag2 directory)")
    p.add_argument("--profile", choices=("step", "staircase", "shift"), help="built-in input instead of a log")
    p.add_argument("--duration", type=float, help="profile duration [s] (default per profile)")
    p.add_argument("--supply", type=float, help="supply pressure [Pa] (default: log's median p_supply, else nominal)")
    p.add_argument("--config", help="model YAML (default: bundled config/valve_clutch.yaml)")
    p.add_argument("--out", required=True, help="output SIM.csv")
    p.add_argument("--plot", help="write a PNG of the run (overlays the measured pressure when the log has one)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..core.params import load_config
    from ..core.plant import Inputs, Plant
    from ..plants.valve_clutch.profiles import make_profile
    from ..errors import ConfigError
    from ..io.benchlog import read_log, write_csv

    if (args.log is None) == (args.profile is None):
        raise ConfigError("give either a LOG or --profile step|staircase|shift")
    if args.duration is not None and not (0.01 <= args.duration <= 3600):
        raise ConfigError(f"--duration must be within 0.01..3600 s, got {args.duration}")
    cfg = load_config(args.config)
    plant = Plant(cfg)
    measured = None
    meta = {"generator": "clutch-sim simulate", "config": os.path.basename(cfg.source)}
    if args.log:
        log = read_log(args.log)
        t, cur = log.t, log.current_cmd
        supply = args.supply if args.supply is not None else log.supply_setpoint(cfg.params.p_s_nominal)
        measured = log.p_clutch
        meta["source_log"] = os.path.basename(args.log)
    else:
        t, cur = make_profile(args.profile, args.duration)
        supply = args.supply if args.supply is not None else cfg.params.p_s_nominal
        meta["profile"] = args.profile
    meta["p_supply_Pa"] = f"{supply:.6g}"
    res = plant.simulate(Inputs.make(t, cur, supply))
    cols = res.columns()
    write_csv(args.out, cols, meta)
    if args.plot:
        from ..analysis.plots import plot_simulation

        title = f"{args.log or args.profile}: supply {supply / 1e5:.1f} bar"
        plot_simulation(args.plot, t, cols, cur, measured, title=title)
    p = res.p_clutch
    print(f"simulated {t[-1] - t[0]:.3f} s ({t.size} samples): p_clutch {p.min() / 1e5:.3f}..{p.max() / 1e5:.3f} bar, "
          f"final {p[-1] / 1e5:.3f} bar -> {args.out}" + (f", plot {args.plot}" if args.plot else ""))
    if measured is not None:
        rng = float(np.ptp(measured))
        if rng > 0:
            nrmse = float(np.sqrt(np.mean(((measured - p) / rng) ** 2)))
            print(f"NRMSE vs measured p_clutch: {100 * nrmse:.2f} %")
    return 0
