"""The fleet generator: metadata per log, truth kept apart, deterministic; grouping by a metadata key."""
from __future__ import annotations

import os
import random

from clutch_sim_ros.fleet.generate import DRIFT_ONSET_DAY, plan_units
from clutch_sim_ros.fleet.sets import expand_inputs, group_logs
from clutch_sim_ros.io.benchlog import read_log

from .conftest import FLEET_UNITS


def test_logs_carry_bench_metadata_and_no_truth(fleet, truth):
    logs = sorted(os.listdir(fleet.log_dir))
    assert len(logs) == 2 * FLEET_UNITS
    assert not any(f.endswith(".json") for f in logs)       # the truth lives outside the logs' folder
    for name in logs[:4]:
        log = read_log(os.path.join(fleet.log_dir, name))
        unit = truth[log.metadata["unit"]]
        assert log.metadata["rig"] == unit["rig"] in ("EOL-1", "EOL-2", "EOL-3")
        assert log.metadata["date"] == unit["date"] and log.metadata["test"]
        assert not any("leak" in v.lower() for v in log.metadata.values())
        assert 1.1 <= log.t[-1] <= 1.5 and log.p_clutch.max() > 4e5


def test_plan_is_deterministic_and_drifts(truth):
    assert plan_units(FLEET_UNITS, 5, 0.6) == plan_units(FLEET_UNITS, 5, 0.6)
    assert plan_units(FLEET_UNITS, 5, 0.6) != plan_units(FLEET_UNITS, 6, 0.6)
    leaky = sorted((u["day"], u["candidate_equivalent"]["G_leak"]) for u in truth.values() if u["effect"] != "none")
    assert leaky and all(d >= DRIFT_ONSET_DAY for d, _ in leaky)
    assert [g for _, g in leaky] == sorted(g for _, g in leaky)   # strength grows with the production day
    spread = {u["base_params"]["F_0"] for u in truth.values()}
    assert len(spread) == FLEET_UNITS                            # every unit its own tolerances


def test_grouping_does_not_depend_on_file_order(fleet, tmp_path):
    paths = expand_inputs([fleet.log_dir])
    shuffled = paths[:]
    random.Random(3).shuffle(shuffled)
    a, b = group_logs(paths), group_logs(shuffled)
    assert a == b and len(a) == FLEET_UNITS and all(len(s.paths) == 2 for s in a)
    by_rig = group_logs(paths, key="rig")
    assert {s.key for s in by_rig} <= {"EOL-1", "EOL-2", "EOL-3"} and sum(len(s.paths) for s in by_rig) == len(paths)
    orphan = tmp_path / "orphan.csv"
    orphan.write_text("# rig: EOL-1\ntime_s,current_cmd_A,p_clutch_Pa\n0,0,0\n0.001,0,1\n")
    (lone,) = group_logs([str(orphan)])
    assert lone.error and "no '# unit: ...' metadata line" in lone.error and str(orphan) in lone.error
