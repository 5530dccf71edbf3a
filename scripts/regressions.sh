#!/usr/bin/env bash
# The slower tier: decisions pinned on benchmark cases, each diagnosed as the benchmark does (1-4 min per case,
# ~8 min on both cores). CI runs it after scripts/test.sh; run it after changing the diagnosis engine.
. "$(dirname "$0")/env.sh"
python -m clutch_sim_ros.core.warmup
python -m pytest -n 2 -q --durations=0 "$@" "$(dirname "$0")/../regressions"
