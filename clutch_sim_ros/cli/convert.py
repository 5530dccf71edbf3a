"""`clutch-sim convert IN OUT`: a bench log between CSV, Parquet and MCAP (file or rosbag2 directory), lossless."""
from __future__ import annotations

import argparse
import os
import shutil

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("convert", help="convert a bench log between CSV, Parquet and MCAP",
                       description="Convert a bench log between the CSV format (plant reference §6), Parquet and a "
                                   "ros2 MCAP, in any direction. The form follows the name: .csv, .parquet, .mcap "
                                   "(one file) or a name without suffix (a rosbag2 directory). Column names keep "
                                   "their units (converted to SI on reading), metadata is kept (CSV '# key: value' "
                                   "lines, Parquet schema metadata, MCAP metadata records), values are copied bit "
                                   "for bit. Topic/column mapping: config/mcap_mapping.yaml.")
    p.add_argument("input", metavar="IN", help="bench log: .csv, .parquet, .mcap or rosbag2 directory")
    p.add_argument("output", metavar="OUT", help="output: .csv, .parquet, .mcap, or a rosbag2 directory name")
    p.add_argument("--mapping", help="topic/column mapping YAML (default: bundled config/mcap_mapping.yaml)")
    p.add_argument("--require", default="time_s,current_cmd_A", metavar="COLS",
                   help="comma-separated SI columns IN must have (default: time_s,current_cmd_A, the wet-clutch "
                        "bench log; another plant's log: e.g. time_s)")
    p.add_argument("--force", action="store_true", help="overwrite OUT if it exists")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import CodecError
    from ..io.benchlog import output_format, read_log, write_log

    src, dst = args.input, args.output
    if os.path.abspath(src) == os.path.abspath(dst):
        raise CodecError(f"{dst}: output is the input")
    if os.path.exists(dst) and not args.force:
        raise CodecError(f"{dst}: exists (use --force to overwrite)")
    fmt = output_format(dst)
    required = tuple(c.strip() for c in args.require.split(",") if c.strip())
    log = read_log(src, required=required, mapping=args.mapping)
    if args.force and os.path.exists(dst):
        shutil.rmtree(dst) if os.path.isdir(dst) else os.unlink(dst)
    counts = write_log(dst, log.columns, log.metadata, lossless=True, mapping=args.mapping, source=log.path)
    what = {"csv": "CSV", "parquet": "Parquet", "mcap": "MCAP"}[fmt]
    if counts is not None:
        what += f" ({sum(counts.values())} messages on {len(counts)} topics)"
    cols = [c for c in log.columns if c != "time_s"]
    print(f"{src} -> {dst}: {what}, {log.t.size} samples, {log.t[-1] - log.t[0]:.3f} s, columns {', '.join(cols)}, "
          f"{len(log.metadata)} metadata entries")
    return 0
