#!/usr/bin/env bash
# Refresh constraints.txt: the exact versions the test suite passed with (scripts/env.sh installs with -c).
#
#   bash scripts/freeze-constraints.sh        # fresh venv, newest releases, full suite, then freeze
#
# It builds a throw-away venv with every requirement unpinned, runs the suite there, and only when the suite is
# green writes constraints.txt from that venv's `pip freeze`. Commit the new constraints.txt with the change
# that needed it.
set -euo pipefail
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
TMPV="$(mktemp -d)/venv"
CLUTCH_SIM_VENV="$TMPV" CLUTCH_SIM_UNPINNED=1 bash "$HERE/scripts/test.sh"
"$TMPV/bin/python" -m pip freeze --exclude clutch_sim_ros | grep -v '^-e \|@ file:' > "$HERE/constraints.txt"
echo "constraints.txt: $(wc -l < "$HERE/constraints.txt") pinned packages from a green run"
