#!/usr/bin/env python3
"""Re-diagnose, with the current code, the cases of an earlier discovery run that a change can affect, and write
the run's results.json with those entries replaced to OUT (the other entries are kept as they were). By default
the cases whose verdict was `unexplained` (the only ones the out-of-range check can change: it runs only before
answering `unexplained`); with a third argument, the cases named there (comma-separated).

    python bench/discovery_rerun_unexplained.py /tmp/disc55 /tmp/disc55_v2
    python bench/discovery_rerun_unexplained.py /tmp/disc73 /tmp/disc73_v2 case_012,case_020,case_023
    python bench/discovery_table.py /tmp/disc55_v2/results.json
"""
import json
import os
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from clutch_sim_ros.analysis.discovery import CaseResult, _programme_order, run_case  # noqa: E402
from clutch_sim_ros.core.params import load_config  # noqa: E402

src, out = sys.argv[1], sys.argv[2]
chosen = set(sys.argv[3].split(",")) if len(sys.argv) > 3 else None
run = json.load(open(os.path.join(src, "results.json")))
config = load_config()
for k, r in enumerate(run["results"]):
    if (r["case"] not in chosen) if chosen is not None else (r["verdict"] != "unexplained"):
        continue
    cdir = os.path.join(src, "cases", r["case"])
    logs = _programme_order(cdir, sorted(f for f in os.listdir(cdir) if f.endswith(".csv")))
    t0 = time.time()
    predicted, fig = run_case(cdir, logs, config, jobs=2)
    new = {**r, **fig, "predicted": predicted}
    CaseResult(**new)  # the same fields
    print(f"{os.path.basename(src)} {r['case']} [{r['kind']}] truth {r['truth_effects'] or 'none'}: "
          f"{r['verdict']} -> {new['verdict']} {new['predicted_effects']} ({time.time() - t0:.0f} s) "
          f"oor {json.dumps(new['decision'].get('out_of_range', {}).get('beyond'))} "
          f"sigmas {new['decision'].get('out_of_range', {}).get('sigmas_before', 0):.1f}->"
          f"{new['decision'].get('out_of_range', {}).get('sigmas_widened', 0):.1f}", flush=True)
    run["results"][k] = new
os.makedirs(out, exist_ok=True)
json.dump(run, open(os.path.join(out, "results.json"), "w"), indent=1, default=str)
