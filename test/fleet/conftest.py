"""One small generated fleet and one diagnosis run of it, shared by the fleet tests (all in one xdist group)."""
from __future__ import annotations

import json

import pytest

from clutch_sim_ros.fleet.generate import generate_fleet
from clutch_sim_ros.fleet.run import run_fleet

FLEET_UNITS = 14
FLEET_SEED = 5
FLEET_SHARE = 0.6     # more leaking units than the demo's 0.4, so 14 units show the drift


def pytest_collection_modifyitems(items):
    for item in items:
        if "test/fleet/" in str(item.fspath).replace("\\", "/"):
            item.add_marker(pytest.mark.xdist_group("fleet"))


@pytest.fixture(scope="session")
def fleet(tmp_path_factory):
    out = tmp_path_factory.mktemp("fleet")
    return generate_fleet(str(out), units=FLEET_UNITS, seed=FLEET_SEED, jobs=2, share=FLEET_SHARE)


@pytest.fixture(scope="session")
def truth(fleet) -> dict[str, dict]:
    with open(fleet.truth_path, encoding="utf-8") as fh:
        return {u["unit"]: u for u in json.load(fh)["units"]}


@pytest.fixture(scope="session")
def fleet_results(fleet, tmp_path_factory) -> str:
    out = str(tmp_path_factory.mktemp("fleet_results") / "results.parquet")
    summary = run_fleet([fleet.log_dir], out, workers=2, progress=False, log=lambda msg: None)
    assert summary.n_done == FLEET_UNITS
    return out
