#!/usr/bin/env python3
"""The benchmark table per case kind from `clutch-sim benchmark-discovery` runs (their results.json).

    clutch-sim benchmark-discovery --cases 3 --seed 31 --out /tmp/disc_s31 --jobs 2
    python bench/discovery_table.py /tmp/disc_s31/results.json [/tmp/disc_s32/results.json ...] \
        [--write README.md docs/diagnosis.md]

Prints one markdown table (a column per seed, and their total) and, with --write, replaces the text between
the markers `<!-- discovery-table -->` and `<!-- /discovery-table -->` in each file given.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)

BEGIN, END = "<!-- discovery-table -->", "<!-- /discovery-table -->"
ROWS = [("single", "top1", "single effect: top-1", ">= 95 %"),
        ("pair", "both_named", "two effects: both named", ">= 80 %"),
        ("pair", "both_named_or_look_alike",
         "two effects: both named, or one as a look-alike the report gives (not the target)", "-"),
        ("pair", "at_least_one", "two effects: at least one named", ">= 95 %"),
        ("single", "wrong_names", "single effect: named an effect the rig does not have", "-"),
        ("pair", "wrong_names", "two effects: named an effect the rig does not have", "-"),
        ("out-of-catalogue", "no_catalogue_name", "out of catalogue: no catalogue name", ">= 90 %"),
        ("out-of-catalogue", "unexplained", "out of catalogue: answered `unexplained`", "-"),
        ("effect-free", "false_alarms", "effect-free: false alarms", "<= 5 %"),
        ("single-wide-base", "top1", "single effect on a base beyond its ranges: top-1", ">= 95 % (single's)"),
        ("single-wide-base", "wrong_names", "single effect on a base beyond its ranges: named an effect the rig "
         "does not have", "-"),
        ("single-wide-base", "beyond_flagged", "single effect on a base beyond its ranges: a parameter beyond its "
         "range flagged", "-")]


def table(runs: list[dict]) -> str:
    from clutch_sim_ros.analysis.discovery import CaseResult, per_kind

    cols = []
    everything = []
    for run in runs:
        res = [CaseResult(**r) for r in run["results"]]
        everything += res
        partial = "" if run.get("complete", True) else f" (partial: {len(res)} cases)"
        cols.append((f"seed {run['seed']}{partial}", per_kind(res)))
    if len(runs) > 1:
        cols.append(("all", per_kind(everything)))
    head = "| measure | " + " | ".join(c for c, _ in cols) + " | target |"
    lines = [head, "|---" * (len(cols) + 2) + "|"]
    for kind, key, label, target in ROWS:
        cells = []
        for _, kinds in cols:
            row = kinds.get(kind)
            cells.append("-" if row is None or key not in row
                         else f"{row[key]}/{row['n']} ({100 * row[key] / row['n']:.0f} %)")
        lines.append(f"| {label} | " + " | ".join(cells) + f" | {target} |")
    cells = []
    for _, kinds in cols:
        imp = [r["heldout_improved_when_named"] for r in kinds.values()]
        a, b = sum(x[0] for x in imp), sum(x[1] for x in imp)
        cells.append(f"{a}/{b}" if b else "-")
    lines.append("| held-out error improved when something is named | " + " | ".join(cells) + " | every time |")
    times = [max(r["median_runtime_s"] for r in kinds.values()) for _, kinds in cols]
    lines.append("| median diagnosis time per case (worst kind) | " + " | ".join(f"{t:.0f} s" for t in times)
                 + " | <= 120 s |")
    over = [(sum(r.get("over_120_s", 0) for r in kinds.values()), max(r.get("max_runtime_s", 0.0) for r in kinds.values()))
            for _, kinds in cols]
    lines.append("| cases over 120 s (slowest) | " + " | ".join(f"{n} ({t:.0f} s)" for n, t in over) + " | none |")
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", nargs="+", help="results.json of benchmark-discovery runs")
    ap.add_argument("--write", nargs="*", default=[], metavar="FILE", help="replace the marked table in these files")
    a = ap.parse_args()
    runs = []
    for path in a.results:
        with open(path, encoding="utf-8") as fh:
            runs.append(json.load(fh))
    text = table(runs)
    print(text)
    for path in a.write:
        with open(path, encoding="utf-8") as fh:
            doc = fh.read()
        if BEGIN not in doc or END not in doc:
            print(f"{path}: no {BEGIN} ... {END} markers", file=sys.stderr)
            return 2
        doc = re.sub(re.escape(BEGIN) + ".*?" + re.escape(END), lambda _m: f"{BEGIN}\n{text}\n{END}", doc, flags=re.S)
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(doc)
    return 0


if __name__ == "__main__":
    sys.exit(main())
