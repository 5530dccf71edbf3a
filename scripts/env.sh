# Sourced by the README commands and CI: create/reuse the virtualenv, install everything, set the ROS env.
# Network rule: DDS discovery stays on loopback; the PyPI ROS wheels need AMENT_PREFIX_PATH.
set -e
HERE="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${CLUTCH_SIM_VENV:-$HERE/.venv}"
PY="${PYTHON:-python3.11}"
command -v "$PY" >/dev/null 2>&1 || PY=python3
if [ ! -x "$VENV/bin/python" ]; then
  "$PY" -m venv "$VENV"
fi
# shellcheck disable=SC1091
. "$VENV/bin/activate"
stamp="$VENV/.clutch_sim_installed"
# the versions the suite passed with (constraints.txt); CLUTCH_SIM_UNPINNED=1 takes the newest releases instead
pins=(-c "$HERE/constraints.txt")
[ "${CLUTCH_SIM_UNPINNED:-0}" = "1" ] && pins=()
want="$(cat "$HERE/requirements.txt" "$HERE/requirements-test.txt" "$HERE/setup.py" "$HERE/constraints.txt" | sha1sum | cut -c1-16)${pins:+p}"
if [ ! -f "$stamp" ] || [ "$(cat "$stamp")" != "$want" ]; then
  python -m pip install -q --upgrade pip
  python -m pip install -q -r "$HERE/requirements.txt" -r "$HERE/requirements-test.txt" "${pins[@]}"
  echo "$want" > "$stamp"
fi
# the package itself (non-editable, so data_files land in share/ for get_package_share_directory);
# reinstalled only when its files change
pkg="$(cd "$HERE" && cat setup.py setup.cfg package.xml $(find clutch_sim_ros config launch bags -type f \( -name '*.py' -o -name '*.yaml' -o -name '*.dbc' -o -name '*.csv' -o -name '*.mcap' -o -name '*.md' \) 2>/dev/null | sort) | sha1sum | cut -c1-16)"
if [ "$(cat "$VENV/.clutch_sim_pkg" 2>/dev/null)" != "$pkg" ]; then
  python -m pip install -q --no-deps --no-build-isolation --force-reinstall "$HERE" >/dev/null
  # compile the installed copy's numba caches once here (node processes import it, not the source tree)
  (cd / && python -m clutch_sim_ros.core.warmup) || echo "note: numba warm-up of the installed package failed" >&2
  echo "$pkg" > "$VENV/.clutch_sim_pkg"
fi
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:-$VENV}"
export MPLBACKEND=Agg
cd "$HERE"
