"""`clutch-sim`: one command-line entry point with subcommands.

Each subcommand lives in its own module with `register(subparsers)`; the parser only parses, and the
work function it sets (`args.func`) returns an exit code (rosbags' cli/commands split). Errors of the
`ClutchSimError` family (and bad arguments) print one line and exit 2 — no traceback.
"""
from __future__ import annotations

import argparse
import importlib
import os
import sys

__all__ = ["main", "build_parser", "ArgParser"]

# subcommand modules, in --help order; a module that is not importable is skipped with a note
SUBCOMMANDS = ("simulate", "linearize", "hil", "record", "convert", "recover", "compare", "diagnose",
               "benchmark_discovery", "byom", "fleet", "demo")


class ArgParser(argparse.ArgumentParser):
    """argparse that reports a bad argument in one line (and exit code 2)."""

    def error(self, message: str):  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = ArgParser(prog="clutch-sim", description="Electro-hydraulic wet-clutch simulator: plant, HIL nodes, logs and diagnosis.")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=ArgParser)
    sub.required = True
    for name in SUBCOMMANDS:
        try:
            mod = importlib.import_module(f"{__name__}.{name}")
        except ImportError as exc:
            if os.environ.get("CLUTCH_SIM_DEBUG"):
                print(f"note: subcommand module {name} unavailable ({exc})", file=sys.stderr)
            continue
        mod.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    parser = build_parser()
    args = parser.parse_args(argv)
    from ..errors import ClutchSimError

    try:
        return int(args.func(args) or 0)
    except ClutchSimError as exc:
        print(f"clutch-sim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except (OSError, ValueError) as exc:
        print(f"clutch-sim {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"clutch-sim {args.command}: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
