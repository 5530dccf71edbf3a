"""`clutch-sim record --topics ... --out DIR|FILE.mcap [--duration S]`: the recorder node, in this process."""
from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("record", help="record topics to a rosbag2-compatible MCAP",
                       description="Subscribe to topics (as their publishers appear) and write MCAP as rosbag2 does: "
                                   "FILE.mcap, or a rosbag2 directory with metadata.yaml. Ctrl-C/SIGTERM finish the "
                                   "file; after a SIGKILL use `clutch-sim recover`.")
    p.add_argument("--topics", nargs="+", metavar="TOPIC",
                   help="topics to record (default: every /bench, /clutch and /diagnostics topic)")
    p.add_argument("--out", required=True, help="FILE.mcap or a directory (rosbag2 layout)")
    p.add_argument("--duration", type=float, default=0.0, help="stop after S seconds (default: until Ctrl-C)")
    p.add_argument("--chunk-duration", type=float, default=1.0,
                   help="close a chunk after this many seconds [s] (bounds the loss on a crash; default 1)")
    p.add_argument("--qos-depth", type=int, default=5000,
                   help="subscription queue depth (default 5000 = 5 s of a 1 kHz topic)")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..errors import ConfigError
    from ..nodes.recorder_node import run_recorder

    if args.duration < 0:
        raise ConfigError(f"--duration must be >= 0, got {args.duration}")
    if not (0 < args.chunk_duration <= 60):
        raise ConfigError(f"--chunk-duration must be within (0, 60] s, got {args.chunk_duration}")
    print(run_recorder(args.topics, args.out, args.duration, args.chunk_duration, args.qos_depth), flush=True)
    return 0
