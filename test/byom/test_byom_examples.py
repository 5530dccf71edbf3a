"""Both worked examples end to end on the real recordings: the held-out improvement they report and the
physics they name. (Figures printed by `python examples/actuator.py` / `python examples/festo.py`.)"""
from __future__ import annotations

import filecmp
import importlib.util
import json
import os

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _example(name: str):
    spec = importlib.util.spec_from_file_location(f"byom_example_{name}", os.path.join(REPO, "examples", f"{name}.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def actuator_report(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("byom") / "actuator.json")
    rep = _example("actuator").run(path)
    with open(path, encoding="utf-8") as fh:
        return rep, json.load(fh)


@pytest.fixture(scope="module")
def festo_report(tmp_path_factory):
    path = str(tmp_path_factory.mktemp("byom") / "festo.json")
    rep = _example("festo").run(path)
    with open(path, encoding="utf-8") as fh:
        return rep, json.load(fh)


def test_actuator_baselines_reproduce_the_known_figures(actuator_report):
    rep, _ = actuator_report
    assert rep.baselines["training-mean predictor"] == pytest.approx(1.63, abs=0.01)
    assert rep.baselines["ARX(3,2,1) least squares, free run"] == pytest.approx(1.01, abs=0.02)


def test_actuator_diagnosis_names_the_load_resonance_and_improves_held_out(actuator_report):
    rep, js = actuator_report
    mean_rmse = rep.baselines["training-mean predictor"]
    arx_rmse = rep.baselines["ARX(3,2,1) least squares, free run"]
    assert rep.rmse_after < rep.rmse_before < mean_rmse
    assert rep.rmse_after < arx_rmse  # physics + 3 effect parameters beat the black-box ARX here
    line = [e for e in rep.effects if e in ("line_dynamics", "input_line_dynamics")]
    assert line, rep.table()
    fitted = rep.fitted_params[line[0]]
    assert fitted["zeta"]["value"] < 0.2  # lightly damped
    assert 0.15 < fitted["wn"]["value"] < 0.5  # rad/sample: a period of ~13-40 samples
    assert js["effect"] == rep.effect and js["rmse_after"] == pytest.approx(rep.rmse_after)
    assert js["nrmse_source"] == "clutch_sim_ros.analysis.metrics"
    assert {"effect", "explanation", "ranking", "rmse_before", "rmse_after", "nrmse_before", "nrmse_after"} <= set(js)


def test_festo_diagnosis_names_hysteresis_or_deadband_and_improves_held_out(festo_report):
    rep, js = festo_report
    assert rep.rmse_after < 0.5 * rep.rmse_before, rep.table()
    named = [e for e in rep.effects if e in ("backlash", "input_deadband", "input_deadband_backlash")]
    assert named, rep.table()
    vals = rep.fitted_params[named[0]]
    width = vals.get("width", vals.get("half_width"))["value"]
    assert 0.05 < width < 1.0  # a fraction of one staircase step (1 command unit)
    # every adopted effect lowered the held-out error of the stage before it
    adopted = sorted((r for r in js["ranking"] if r["adopted"]), key=lambda r: r["stage"])
    assert [r["effect"] for r in adopted] == rep.effects
    vals = [rep.rmse_before] + [r["rmse_validation"] for r in adopted]
    assert all(b < 0.95 * a for a, b in zip(vals, vals[1:])), vals
    assert vals[-1] == pytest.approx(rep.rmse_after)


def test_example_data_are_the_real_recordings_with_their_licences(shared_dir):
    ex = os.path.join(REPO, "examples", "data")
    pairs = [("hydraulic-actuator", "actuator.csv"), ("hydraulic-actuator", "LICENSE-redistribution.txt"),
             ("festo-bench", "MotorRotation.csv"), ("festo-bench", "LICENSE")]
    for d, f in pairs:
        assert filecmp.cmp(os.path.join(ex, d, f), os.path.join(shared_dir, "realdata", d, f), shallow=False), f
        assert os.path.isfile(os.path.join(ex, d, "SOURCE.md"))
