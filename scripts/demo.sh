#!/usr/bin/env bash
# The main job end to end on bundled data: simulate, bring up the HIL node set, diagnose a bench log.
. "$(dirname "$0")/env.sh"
clutch-sim demo --out "${1:-demo_out}"
