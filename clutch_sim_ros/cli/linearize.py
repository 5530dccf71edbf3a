"""`clutch-sim linearize`: the state-space model of seeds 001/003 at a steady operating point of the core."""
from __future__ import annotations

import argparse
import json

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("linearize", help="linearise the plant at a steady operating point (A, B, C, D, poles)",
                       description="Linearise the nonlinear valve-clutch core at the steady state of a constant current "
                                   "and supply: print A, the charging and discharging B matrices, C, D, eigenvalues, "
                                   "break frequencies (rad/s and Hz) and time constants.")
    p.add_argument("--config", help="model YAML (default: bundled config/valve_clutch.yaml)")
    p.add_argument("--plant", help="plant id (default: the model YAML's, else valve_clutch)")
    p.add_argument("--current", type=float, help="steady current command [A], e.g. 0.63 (plants with current_cmd)")
    p.add_argument("--input", action="append", default=[], metavar="NAME=VALUE",
                   help="steady value of an input by signal name (SI), repeatable; other plants than the wet clutch")
    p.add_argument("--supply", type=float, help="supply pressure [Pa] (default: the config's p_s_nominal)")
    p.add_argument("--json", action="store_true", help="print the model as JSON instead of text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..core.params import load_config
    from ..errors import ConfigError

    cfg = load_config(args.config, plant=args.plant)
    if cfg.plant_id == "valve_clutch" and not args.input:
        from ..plants.valve_clutch.linearize import format_report, linearize

        if args.current is None:
            raise ConfigError("--current is required for the wet clutch")
        lin = linearize(cfg, args.current, args.supply)
        print(json.dumps(lin.to_dict(), indent=1) if args.json else format_report(lin))
        return 0
    from ..core.linearize import format_plant_report, linearize_plant
    from ..core.plant import Plant

    u: dict[str, float] = {}
    if args.current is not None:
        u["current_cmd"] = args.current
    if args.supply is not None:
        u["p_supply"] = args.supply
    for item in args.input:
        name, sep, val = item.partition("=")
        try:
            u[name.strip()] = float(val)
        except ValueError:
            raise ConfigError(f"--input {item!r}: expected NAME=VALUE with a number") from None
        if not sep:
            raise ConfigError(f"--input {item!r}: expected NAME=VALUE")
    lin = linearize_plant(Plant(cfg), u)
    print(json.dumps(lin.to_dict(), indent=1) if args.json else format_plant_report(lin))
    return 0
