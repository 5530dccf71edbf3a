"""`clutch-sim convert IN OUT`: bench log CSV <-> MCAP (file or rosbag2 directory), lossless for shared signals."""
from __future__ import annotations

import argparse
import os

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("convert", help="convert a bench log CSV <-> MCAP",
                       description="Convert a bench log between the CSV format (plant reference §6) and a ros2 MCAP "
                                   "(OUT ending in .mcap: one file; any other OUT that is not .csv: a rosbag2 "
                                   "directory). Topic/column mapping: config/mcap_mapping.yaml. CSV metadata lines "
                                   "become MCAP metadata records and back. Values are copied bit for bit.")
    p.add_argument("input", metavar="IN", help="bench log: .csv, .mcap or rosbag2 directory")
    p.add_argument("output", metavar="OUT", help="output: .csv, .mcap, or a rosbag2 directory name")
    p.add_argument("--mapping", help="topic/column mapping YAML (default: bundled config/mcap_mapping.yaml)")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import CodecError
    from ..io.benchlog import read_bench_csv
    from ..io.mcap_log import read_bench_mcap, write_bench_mcap, write_csv_exact

    src, dst = args.input, args.output
    if os.path.abspath(src) == os.path.abspath(dst):
        raise CodecError(f"{dst}: output is the input")
    if os.path.exists(dst) and not args.force:
        raise CodecError(f"{dst}: exists (use --force to overwrite)")
    src_is_csv = not os.path.isdir(src) and not src.lower().endswith(".mcap")
    log = read_bench_csv(src) if src_is_csv else read_bench_mcap(src, mapping=args.mapping)
    if dst.lower().endswith(".csv"):
        write_csv_exact(dst, log)
        what = "CSV"
    else:
        if args.force and os.path.exists(dst):
            import shutil

            shutil.rmtree(dst) if os.path.isdir(dst) else os.unlink(dst)
        counts = write_bench_mcap(log, dst, mapping=args.mapping)
        what = f"MCAP ({sum(counts.values())} messages on {len(counts)} topics)"
    cols = [c for c in log.columns if c != "time_s"]
    print(f"{src} -> {dst}: {what}, {log.t.size} samples, {log.t[-1] - log.t[0]:.3f} s, columns {', '.join(cols)}, "
          f"{len(log.metadata)} metadata entries")
    return 0
