"""Named diagnosis option sets for fleet runs (DiagnoseOptions presets).

A fleet of short end-of-line logs needs a set diagnosed in seconds, not the minute the full catalogue takes
on a 4-log programme. `fleet-fast` keeps the decision rules of analysis/diagnose.py unchanged and cuts the
search: the effects an end-of-line test of a valve + clutch can tell apart in two short logs, and fewer
least-squares evaluations at every stage. `full` is the single-set default (the whole catalogue).
Every preset runs the numba kernel on one thread (a Dask worker is one process with one thread), so a
set's result is the same whatever the number of workers.
"""
from __future__ import annotations

from dataclasses import replace

from ..analysis.diagnose import DiagnoseOptions
from ..errors import ConfigError

__all__ = ["FLEET_FAST_CANDIDATES", "PRESETS", "preset"]

# the faults an end-of-line programme (step + shift) is meant to catch: seals, timing, driver, supply, valve
FLEET_FAST_CANDIDATES = ("leakage", "dead_time", "current_deadband", "supply_sag", "spool_friction")

PRESETS: dict[str, DiagnoseOptions] = {
    "fleet-fast": DiagnoseOptions(candidates=FLEET_FAST_CANDIDATES, jobs=1, base_nfev=15, polish_nfev=4, final_nfev=4,
                                  polish_top=3, refine_top=1, refine_nfev=6, profile_nfev=2, progress=False),
    "full": DiagnoseOptions(jobs=1, progress=False),
}


def preset(name: str) -> DiagnoseOptions:
    """A copy of the named preset (unknown name: ConfigError listing the known ones)."""
    if name not in PRESETS:
        raise ConfigError(f"unknown diagnosis preset '{name}' (known: {', '.join(PRESETS)})")
    return replace(PRESETS[name])
