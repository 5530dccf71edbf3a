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


def test_actuator_runs_through_the_one_engine_and_meets_the_report_contract(actuator_report, monkeypatch):
    """The byom path on a real dataset through the one engine: the fits are analysis.calibrate's, the named
    effects carry standard errors from it, and REPORT.json passes the diagnose contract checker."""
    import numpy as np

    import clutch_sim_ros.analysis.calibrate as one_path
    from clutch_sim_ros.analysis.batchsim import Model
    from clutch_sim_ros.byom import fit
    from clutch_sim_ros.byom.adapter import ModelSimulator

    rep, js = actuator_report
    assert js["verdict"] == "explained" and [e["effect"] for e in js["effects"]] == rep.effects
    for e in js["effects"]:
        assert set(e) >= {"effect", "params", "uncertainty", "gain_heldout"} and e["gain_heldout"] > 0.05
        for name, un in e["uncertainty"].items():
            lo, hi = un["ci95"]
            assert un["se"] > 0 and lo <= e["params"][name] <= hi, (e["effect"], name, un)
    assert js["windows"] and all(w["t_start"] < w["t_end"] for w in js["windows"])
    checker = os.path.join(REPO, "..", "shared", "checks", "report_contract.py")
    if os.path.isfile(checker):  # the shared checker (tests may read ../shared; the project never needs it)
        spec = importlib.util.spec_from_file_location("report_contract", checker)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        assert mod.problems(js, []) == []
    # every least-squares step of a byom fit is the one fitting path's
    calls = []
    real = one_path.least_squares
    monkeypatch.setattr(one_path, "least_squares", lambda *a, **k: calls.append(1) or real(*a, **k))
    ex = _example("actuator")
    u, p = ex.load()
    res = fit(ex.base_model(), [], ex.dataset(u, p))
    assert calls and isinstance(res.fit, one_path.FitResult) and isinstance(res.simulator, ModelSimulator)
    y = res.simulator.simulate(Model(res.base_values, {}))
    assert np.allclose(y, res.y_sim)


def test_festo_deadband_indistinguishable_from_zero_is_not_named(festo_report):
    """On the Festo staircase the deadband lowers the validation error most at stage 3, but its half-width's
    95 % interval reaches zero (level 0 is the only plateau inside it): it is not named, the next one is."""
    rep, js = festo_report
    stage3 = [r for r in js["ranking"] if r["stage"] == 3]
    dead = next(r for r in stage3 if r["effect"] == "input_deadband")
    assert dead.get("rejected_because") and not dead["adopted"]
    assert "input_deadband" not in rep.effects and len(rep.effects) == 3
    for e in js["effects"]:
        un = next(iter(e["uncertainty"].values()))
        assert un["ci95"][0] > 0, e  # every named strength is distinguishable from zero


def test_byom_effects_are_the_one_effect_interface():
    """The bring-your-own catalogue's effects are core Effects (SignalEffect): the adapter drives them through
    transform_input / transform_output, identity where an effect does not act."""
    import numpy as np

    from clutch_sim_ros.byom import catalogue
    from clutch_sim_ros.byom.effects import SignalScale
    from clutch_sim_ros.core.effects.base import Effect as CoreEffect

    t = np.arange(200) * 0.01
    u = np.sin(t * 3)
    scale = SignalScale.from_signals(t, u, "s", u)
    for e in catalogue(scale):
        assert isinstance(e, CoreEffect), e
        on = {p.name: p.min + 0.5 * (p.max - p.min) for p in e.bound_params}
        other = e.transform_output(on, t, u) if e.where == "input" else e.transform_input(on, t, u)
        assert other is u  # the side it does not act on passes through untouched
        assert (e.input_unit == "*") == (e.where == "input") and (e.output_unit == "*") == (e.where == "output")


def test_no_second_fitting_path_in_byom():
    """byom has no optimiser of its own: no module of it imports scipy.optimize."""
    import ast

    for f in os.listdir(os.path.join(REPO, "clutch_sim_ros", "byom")):
        if f.endswith(".py"):
            tree = ast.parse(open(os.path.join(REPO, "clutch_sim_ros", "byom", f), encoding="utf-8").read())
            mods = [n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)]
            mods += [a.name for n in ast.walk(tree) if isinstance(n, ast.Import) for a in n.names]
            assert not [m for m in mods if m and m.startswith("scipy.optimize")], f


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
