"""`clutch-sim simulate`: drive a plant with a bench log (or a built-in profile) and write SIM.csv."""
from __future__ import annotations

import argparse
import os

import numpy as np

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("simulate", help="simulate a bench log or a built-in profile",
                       description="Drive the plant with a log's command inputs (the wet clutch: current_cmd, and "
                                   "the supply set point) or a built-in profile; write time_s and the plant's outputs "
                                   "(the wet clutch: p_clutch_Pa,p_reduced_Pa,x_spool_m,x_piston_m,q_valve_m3s,"
                                   "current_A).")
    p.add_argument("log", nargs="?", help="bench log (.csv, .parquet, .mcap or rosbag2 directory)")
    p.add_argument("--profile", help="built-in input instead of a log (the wet clutch: step, staircase, shift; "
                                     "see `--plant X --profile list`)")
    p.add_argument("--plant", help="plant id (default: the model YAML's, else valve_clutch)")
    p.add_argument("--duration", type=float, help="profile duration [s] (default per profile)")
    p.add_argument("--supply", type=float, help="supply pressure [Pa] (default: log's median p_supply, else nominal)")
    p.add_argument("--config", help="model YAML (default: the plant's bundled nominal model)")
    p.add_argument("--out", required=True, help="output SIM.csv (or .parquet)")
    p.add_argument("--plot", help="write a PNG of the run (overlays the measured outputs when the log has them)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..analysis.dataset import log_inputs, required_columns
    from ..core.params import load_config
    from ..core.plant import Inputs, Plant
    from ..errors import ConfigError
    from ..io.benchlog import read_log, write_csv

    if (args.log is None) == (args.profile is None):
        raise ConfigError("give either a LOG or --profile NAME")
    if args.duration is not None and not (0.01 <= args.duration <= 3600):
        raise ConfigError(f"--duration must be within 0.01..3600 s, got {args.duration}")
    cfg = load_config(args.config, plant=args.plant)
    plant = Plant(cfg)
    model = cfg.plant
    overrides = {}
    if args.supply is not None:
        if "p_supply" not in model.input_index():
            raise ConfigError(f"--supply: plant {model.id} has no supply-pressure input")
        overrides["p_supply"] = args.supply
    measured: dict[str, np.ndarray] = {}
    meta = {"generator": "clutch-sim simulate", "plant": model.id, "config": os.path.basename(cfg.source)}
    if args.log:
        log = read_log(args.log, required=required_columns(model))
        t = log.t
        values = log_inputs(model, log, cfg.params, args.log, overrides)
        measured = {s.name: log.columns[s.column] for s in model.measured_outputs() if s.column in log.columns}
        meta["source_log"] = os.path.basename(args.log)
    else:
        if args.profile not in model.profiles:
            raise ConfigError(f"--profile: plant {model.id} has no profile '{args.profile}' "
                              f"(profiles: {', '.join(model.profiles) or 'none'})")
        t, values = model.profiles[args.profile](duration=args.duration)
        values = {**values, **overrides}
        meta["profile"] = args.profile
    for sig in model.inputs:
        if sig.role == "condition":
            v = values.get(sig.name, model.default_input(sig, cfg.params))
            meta[f"{sig.column}"] = f"{float(np.median(v)):.6g}"
    res = plant.simulate(Inputs.of(t, **values))
    cols = res.columns()
    write_csv(args.out, cols, meta)
    if args.plot:
        _plot(args, model, res, t, values, cols, measured)
    main_out = model.measured_outputs()[0]
    y = res[main_out.name]
    unit, fac = ("bar", 1e-5) if main_out.unit == "Pa" else (main_out.unit, 1.0)
    print(f"simulated {t[-1] - t[0]:.3f} s ({t.size} samples): {main_out.name} {y.min() * fac:.3f}..{y.max() * fac:.3f} "
          f"{unit}, final {y[-1] * fac:.3f} {unit} -> {args.out}" + (f", plot {args.plot}" if args.plot else ""))
    for name, m in measured.items():
        rng = float(np.ptp(m))
        if rng > 0:
            nrmse = float(np.sqrt(np.mean(((m - res[name]) / rng) ** 2)))
            print(f"NRMSE vs measured {name}: {100 * nrmse:.2f} %")
    return 0


def _plot(args, model, res, t, values, cols, measured) -> None:
    title = f"{args.log or args.profile} ({model.id})"
    own = getattr(model, "plot", None)
    if own is not None:  # a plant's own picture (the shift hydraulics' shift plots)
        own(res, args.plot, measured=measured, title=title)
        return
    if model.id == "valve_clutch":
        from ..analysis.plots import plot_simulation

        supply = float(np.median(values.get("p_supply", cols["p_clutch_Pa"] * 0)))
        plot_simulation(args.plot, t, cols, np.asarray(values["current_cmd"]), measured.get("p_clutch"),
                        title=f"{args.log or args.profile}: supply {supply / 1e5:.1f} bar")
        return
    from ..analysis.plots import plot_signals

    idx = model.output_index()
    shown = model.sim_columns or tuple(idx)
    plot_signals(args.plot, t,
                 {s.name: (s.unit, np.broadcast_to(np.asarray(values[s.name], dtype=float), t.shape))
                  for s in model.command_inputs() if s.name in values},
                 {n: (model.outputs[idx[n]].unit, res[n]) for n in shown}, measured, title=title)
