#!/usr/bin/env bash
# Run the whole test suite on a fresh machine: sets up .venv, installs, runs pytest on both cores.
. "$(dirname "$0")/env.sh"
python -m pytest -n 2 --dist loadgroup -q "$@" test
