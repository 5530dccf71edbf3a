#!/usr/bin/env bash
# Run the whole test suite on a fresh machine: sets up .venv, installs, runs pytest on both cores.
. "$(dirname "$0")/env.sh"
# the habits tools keep (issue 12): lint and type-check the library layers first, stop on the first failure
python -m ruff check clutch_sim_ros/core clutch_sim_ros/plants clutch_sim_ros/io clutch_sim_ros/analysis
python -m ruff format --check clutch_sim_ros/core clutch_sim_ros/plants clutch_sim_ros/io clutch_sim_ros/analysis
python -m mypy clutch_sim_ros/core clutch_sim_ros/plants clutch_sim_ros/io clutch_sim_ros/analysis
# the fleet report test opens the HTML in a real browser: headless Chromium from the Debian packages,
# installed once (idempotent); without root or the archive the browser test skips and says why
if ! command -v chromium >/dev/null 2>&1 && command -v apt-get >/dev/null 2>&1; then
  SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo -n"
  { $SUDO apt-get update -qq && DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq chromium; } >/dev/null 2>&1 \
    || echo "note: could not install chromium with apt-get; the fleet browser test will skip" >&2
fi
# the tests import the source tree: compile (or load) its numba caches once here, not in both test workers at once
python -m clutch_sim_ros.core.warmup
python -m pytest -n 2 --dist loadgroup -q --durations=20 "$@" test
