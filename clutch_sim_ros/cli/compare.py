"""`clutch-sim compare`: NRMSE of the model against bench logs, overall and per clutch phase, with pictures."""
from __future__ import annotations

import argparse
import json

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("compare", help="model vs bench logs: NRMSE overall and per phase, noise floor, plots",
                       description="Simulate each log with the model and report the NRMSE (plant reference §7) "
                                   "overall and per phase (fill, stroke, engagement, hold, release), residual "
                                   "statistics, the noise floor estimated from the data, and residual windows.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="bench logs (.csv/.mcap)")
    p.add_argument("--config", help="model YAML (default: bundled nominal plant)")
    p.add_argument("--plant", help="plant id (default: the model YAML's, else valve_clutch)")
    p.add_argument("--output", metavar="NAME", help="the measured output to judge (default: the plant's first "
                   "measured output each log carries; e.g. p_2ND for the shift plant's 2ND clutch)")
    p.add_argument("--report", metavar="DIR", help="write a PNG per log (measured vs simulated vs residual)")
    p.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..analysis.compare import compare_logs, plot_compare
    from ..analysis.dataset import load_logs
    from ..analysis.report import clean_json
    from ..core.params import load_config

    cfg = load_config(args.config, plant=args.plant)
    logs = load_logs(args.logs, cfg, args.output)
    res = compare_logs(cfg, logs)
    for r in res["logs"]:
        rs = r["residual"]
        print(f"{r['log']}: NRMSE {100 * r['nrmse']:.3f} %  residual rms {rs['rms_Pa'] / 1e5:.4f} bar, mean "
              f"{rs['mean_Pa'] / 1e5:+.4f} bar, max |r| {rs['max_abs_Pa'] / 1e5:.4f} bar; noise floor "
              f"{r['noise_floor_Pa'] / 1e5:.4f} bar ({100 * r['noise_nrmse']:.3f} %)")
        print("    per phase: " + ", ".join(f"{k} {100 * v['nrmse']:.3f} %" for k, v in r["per_phase"].items()))
        for w in r["windows"][:5]:
            print(f"    window {w['t_start']:.3f}-{w['t_end']:.3f} s {w['phase']}: {w['rms'] / 1e5:.3f} bar rms, {w['shape']}")
    print(f"mean NRMSE over {len(logs)} log(s): {100 * res['nrmse_mean']:.3f} %")
    if args.report:
        files = plot_compare(args.report, res, logs)
        print(f"wrote {len(files)} plot(s) to {args.report}")
    if args.json:
        data = {k: v for k, v in res.items() if k != "logs"}
        data["logs"] = [{k: v for k, v in r.items() if not k.startswith("_")} for r in res["logs"]]
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(clean_json(data), fh, indent=2)
    return 0
