"""`clutch-sim recover FILE.mcap [--out FIXED.mcap]`: rebuild a killed recording; the original stays untouched."""
from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("recover", help="repair an MCAP left by a killed recorder",
                       description="Copy every complete chunk of a damaged MCAP (SIGKILL, power loss, truncated copy) "
                                   "into a new valid, indexed file and say what was lost. The input is never modified.")
    p.add_argument("input", metavar="FILE", help="damaged .mcap (or rosbag2 directory)")
    p.add_argument("--out", help="output .mcap or rosbag2 directory (default: FILE.recovered.mcap / DIR_recovered)")
    p.add_argument("--force", action="store_true", help="overwrite --out if it exists")
    p.add_argument("--dry-run", action="store_true", help="only report what would be recovered and lost")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..io.mcap_recover import recover, scan

    if args.dry_run:
        rep = scan(args.input)
        print(f"{rep.path}: {rep.summary_line()}")
        return 0
    rep, out = recover(args.input, args.out, force=args.force)
    print(f"{rep.path} -> {out}: {rep.summary_line()}")
    return 0
