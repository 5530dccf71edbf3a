"""`clutch-sim fleet`: generate a synthetic production fleet, diagnose many log sets on Dask, report in HTML."""
from __future__ import annotations

import argparse
import os
import sys

__all__ = ["register"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("fleet", help="diagnose many end-of-line log sets on Dask and summarise them",
                       description="Fleet scale: group bench logs into diagnosis sets by a metadata key, "
                                   "diagnose each set as one Dask task, write one row per set to a Parquet "
                                   "file, and summarise the fleet in an HTML report.")
    fsub = p.add_subparsers(dest="fleet_command", metavar="ACTION", parser_class=type(p))
    fsub.required = True

    g = fsub.add_parser("generate", help="write a synthetic fleet of short unit logs (+ truth.json kept apart)")
    g.add_argument("outdir", metavar="OUTDIR", help="writes OUTDIR/logs/*.csv and OUTDIR/truth.json")
    g.add_argument("--units", type=int, default=200, help="units built (default 200)")
    g.add_argument("--seed", type=int, default=1)
    g.add_argument("--share", type=float, default=0.4, help="share of the units built after the drift onset that "
                   "come from the leaking seal lot (default 0.4)")
    g.add_argument("--jobs", type=int, default=os.cpu_count() or 1, help="generator processes (default: all cores)")
    g.set_defaults(func=_generate)

    d = fsub.add_parser("diagnose", help="diagnose every log set (resumable) into RESULTS.parquet")
    d.add_argument("inputs", nargs="+", metavar="DIR_OR_GLOB", help="log directories (recursive), globs or files")
    d.add_argument("--out", required=True, metavar="RESULTS.parquet", help="results, one row per set")
    d.add_argument("--scheduler", metavar="tcp://HOST:PORT", help="an existing Dask scheduler (default: a "
                   "LocalCluster on this machine)")
    d.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes, 1 thread each (default 2)")
    d.add_argument("--group-by", default="unit", metavar="KEY", help="metadata key that forms a set (default unit)")
    d.add_argument("--preset", default="fleet-fast", help="diagnosis preset (fleet-fast, full; docs/fleet.md)")
    d.add_argument("--config", help="model YAML (default: bundled nominal plant); must exist on every worker")
    d.add_argument("--retry-errors", action="store_true", help="diagnose sets whose stored row is an error again")
    d.add_argument("--quiet", action="store_true", help="no progress bar")
    d.set_defaults(func=_diagnose)

    r = fsub.add_parser("report", help="HTML summary of a RESULTS.parquet (index.html + PNGs + per-set pages)")
    r.add_argument("results", metavar="RESULTS.parquet")
    r.add_argument("--out", required=True, metavar="DIR")
    r.set_defaults(func=_report)


def _generate(args: argparse.Namespace) -> int:
    from ..fleet.generate import generate_fleet

    info = generate_fleet(args.outdir, units=args.units, seed=args.seed, jobs=args.jobs, share=args.share)
    n_eff = sum(u["effect"] != "none" for u in info.units)
    print(f"wrote {2 * len(info.units)} logs of {len(info.units)} units to {info.log_dir} "
          f"({n_eff} with the concealed drifting effect); truth kept apart in {info.truth_path}")
    return 0


def _diagnose(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from ..fleet.run import run_fleet

    d = os.path.dirname(os.path.abspath(args.out))
    if not os.path.isdir(d):
        raise ConfigError(f"--out {args.out}: directory {d} does not exist")
    if args.config and not os.path.isfile(args.config):
        raise ConfigError(f"--config {args.config}: no such file")
    s = run_fleet(args.inputs, args.out, group_by=args.group_by, scheduler=args.scheduler, workers=args.workers,
                  preset_name=args.preset, config_path=os.path.abspath(args.config) if args.config else None,
                  retry_errors=args.retry_errors, progress=not args.quiet and sys.stderr is not None)
    rate = 60.0 * s.n_done / s.seconds if s.seconds > 0 else 0.0
    print(f"{s.n_done} sets diagnosed ({s.n_errors} with errors), {s.n_skipped} skipped as already done, "
          f"in {s.seconds:.1f} s ({rate:.1f} sets/min); results in {args.out}")
    return 0


def _report(args: argparse.Namespace) -> int:
    from ..fleet.report import write_fleet_report

    files = write_fleet_report(args.results, args.out)
    print(f"wrote {os.path.join(args.out, 'index.html')} ({len(files)} files)")
    return 0
