"""`clutch-sim diagnose`: calibrate, locate the mismatch, name the missing physics, write REPORT.json + FITTED.yaml."""
from __future__ import annotations

import argparse
import os
import sys
import time

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("diagnose", help="find the physics the model leaves out (calibrate, locate, rank effects)",
                       description="Calibrate the uncertain parameters over all logs, locate where the residual "
                                   "stands out of the noise, fit every candidate effect on the fit logs and rank "
                                   "the leaders with every log held out in turn (leave one log out, so the answer "
                                   "does not depend on the order of the logs); write REPORT.json and FITTED.yaml.")
    p.add_argument("logs", nargs="+", metavar="LOG", help="bench logs (.csv/.mcap), in any order")
    p.add_argument("--config", help="model YAML (default: bundled nominal plant)")
    p.add_argument("--plant", help="plant id (default: the model YAML's, else valve_clutch)")
    p.add_argument("--output", metavar="NAME", help="the measured output to judge (default: the plant's first "
                   "measured output each log carries; e.g. p_2ND for the shift plant's 2ND clutch)")
    p.add_argument("--json", required=True, metavar="REPORT.json", help="diagnosis report")
    p.add_argument("--save-model", required=True, metavar="FITTED.yaml", help="complete fitted model config")
    p.add_argument("--report", metavar="DIR", help="also write before/after PNGs and index.html here")
    p.add_argument("--jobs", type=int, help="parallel simulation threads (default: all cores)")
    p.add_argument("--candidates", help="comma-separated effect ids (default: the whole catalogue)")
    p.add_argument("--validate", type=int, action="append", metavar="K",
                   help="0-based index of a held-out log (repeatable; default: every log held out in turn)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..analysis.dataset import load_logs
    from ..analysis.diagnose import DiagnoseOptions, diagnose
    from ..analysis.report import report_dict, save_fitted, write_html_report, write_report_json
    from ..core.params import load_config
    from ..errors import ConfigError

    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    for path, what in ((args.json, "--json"), (args.save_model, "--save-model")):
        d = os.path.dirname(os.path.abspath(path))
        if not os.path.isdir(d):
            raise ConfigError(f"{what} {path}: directory {d} does not exist")
    cfg = load_config(args.config, plant=args.plant)
    logs = load_logs(args.logs, cfg, args.output)
    cands = [c.strip() for c in args.candidates.split(",") if c.strip()] if args.candidates else None
    t0 = time.perf_counter()
    opt = DiagnoseOptions(candidates=cands, validation=args.validate, jobs=args.jobs,
                          progress=not args.quiet and sys.stderr is not None)
    d = diagnose(cfg, logs, opt)
    save_fitted(args.save_model, d, cfg)
    rep = report_dict(d, cfg, fitted_path=args.save_model, runtime_s=time.perf_counter() - t0)
    write_report_json(args.json, rep)
    files = write_html_report(args.report, d, cfg, logs) if args.report else []
    print(f"verdict: {d.verdict}; effect{'s' if len(d.effects) > 1 else ''}: "
          f"{', '.join(e['effect'] for e in d.effects) or d.effect}")
    print(f"explanation: {d.explanation}")
    print(f"NRMSE before {100 * d.nrmse_before:.2f} % -> calibrated {100 * d.nrmse_calibrated:.2f} % -> after "
          f"{100 * d.nrmse_after:.2f} %  ({d.n_simulations} simulations, {time.perf_counter() - t0:.1f} s)")
    for f in d.flags:
        print(f"flag: {f['parameter']} at its {f['bound']} ({f['value']:.4g}) - {f['evidence']}")
    print(f"wrote {args.json}, {args.save_model}" + (f", {len(files)} files in {args.report}" if files else ""))
    return 0
