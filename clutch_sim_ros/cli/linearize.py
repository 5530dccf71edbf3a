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
    p.add_argument("--current", type=float, required=True, help="steady current command [A], e.g. 0.63")
    p.add_argument("--supply", type=float, help="supply pressure [Pa] (default: the config's p_s_nominal)")
    p.add_argument("--json", action="store_true", help="print the model as JSON instead of text")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..plants.valve_clutch.linearize import format_report, linearize
    from ..core.params import load_config

    cfg = load_config(args.config)
    lin = linearize(cfg, args.current, args.supply)
    print(json.dumps(lin.to_dict(), indent=1) if args.json else format_report(lin))
    return 0
