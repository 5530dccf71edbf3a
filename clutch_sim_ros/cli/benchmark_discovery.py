"""`clutch-sim benchmark-discovery`: the diagnosis run blind on concealed-effect truth cases; prints the scores."""
from __future__ import annotations

import argparse

__all__ = ["register", "run"]


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("benchmark-discovery", help="blind discovery benchmark on truth-generator cases",
                       description="Generate N random truth draws per concealed catalogue effect, pairs of "
                                   "concealed effects, rig-only physics in no catalogue, effect-free cases and "
                                   "single effects on a base beyond its ranges, "
                                   "diagnose each blind on three logs, score on the held-out fourth; print the "
                                   "confusion matrix, the figures per case kind and the held-out NRMSE.")
    p.add_argument("--cases", type=int, default=3, metavar="N", help="draws per effect (default 3)")
    p.add_argument("--none", type=int, metavar="M", help="effect-free cases, every other one with base parameters "
                                                         "partly outside the calibration ranges (default: 2 N)")
    p.add_argument("--pairs", type=int, metavar="M", help="cases with two concealed effects (default: 3 N)")
    p.add_argument("--ooc", type=int, metavar="M", help="cases with rig-only physics in no catalogue (default: 2 N)")
    p.add_argument("--wide", type=int, default=0, metavar="M",
                   help="single catalogue effects on a base drawn partly outside the calibration ranges, the "
                        "effects in turn (default 0)")
    p.add_argument("--seed", type=int, default=1, help="suite seed (default 1)")
    p.add_argument("--out", default="discovery", metavar="DIR", help="cases and results.json go here (reused when the same suite)")
    p.add_argument("--effects", help="comma-separated subset of effect ids")
    p.add_argument("--jobs", type=int, help="parallel threads/processes (default: all cores)")
    p.set_defaults(func=run)


def _correct(r) -> bool:
    named = set(r.predicted_effects or [])
    if r.kind == "pair":
        return set(r.truth_effects or []) <= named
    if r.kind == "out-of-catalogue":
        return not named
    return r.predicted == r.truth


def run(args: argparse.Namespace) -> int:
    from ..analysis.discovery import format_summary, run_benchmark, summarise
    from ..errors import ConfigError

    if args.cases < 0:
        raise ConfigError(f"--cases must be >= 0, got {args.cases}")
    for opt in ("none", "pairs", "ooc", "wide"):
        v = getattr(args, opt)
        if v is not None and v < 0:
            raise ConfigError(f"--{opt} must be >= 0, got {v}")
    if args.jobs is not None and args.jobs < 1:
        raise ConfigError(f"--jobs must be >= 1, got {args.jobs}")
    effects = [e.strip() for e in args.effects.split(",") if e.strip()] if args.effects else None

    def show(r) -> None:
        named = "+".join(r.predicted_effects or []) or r.predicted
        ok = "OK  " if _correct(r) else "MISS"
        print(f"{ok} {r.case} [{r.kind}]: truth {r.truth:16s} diagnosed {named:16s} held-out NRMSE "
              f"{100 * r.heldout_before:.2f} % -> {100 * r.heldout_after:.2f} % ({r.runtime_s:.1f} s)", flush=True)

    res = run_benchmark(args.cases, args.seed, args.out, n_none=args.none, effects=effects, jobs=args.jobs,
                        on_case=show, n_pair=args.pairs, n_ooc=args.ooc, n_wide=args.wide)
    print(format_summary(summarise(res)))
    print(f"per-case results: {args.out}/results.json")
    return 0
