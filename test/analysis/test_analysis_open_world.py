"""Open-world diagnosis (issue 14): two concealed effects named together; physics in no catalogue -> unexplained."""
import json
import os

import pytest

from clutch_sim_ros.analysis.dataset import load_logs
from clutch_sim_ros.analysis.diagnose import DiagnoseOptions, diagnose
from clutch_sim_ros.core.params import load_config

from .helpers_analysis import make_logs, perturbed, resonant_sensor_line

OFF_CENTRE = {"k_a": 0.7, "F_0": 0.35, "C_d": 0.6, "c_v": 0.5, "V_dead": 0.4, "k_pack": 0.55}


def test_two_concealed_effects_are_both_named_with_their_values(tmp_path):
    cfg = load_config()
    truth = perturbed(cfg, OFF_CENTRE).with_effects({"dead_time": {"delay_s": 0.010},
                                                     "leakage": {"G_leak": 1.5e-11}})
    logs = load_logs(make_logs(truth, str(tmp_path), noise_Pa=1500.0, seed=12), cfg.params.p_s_nominal)
    d = diagnose(cfg, logs, DiagnoseOptions(candidates=["dead_time", "leakage", "entrained_air"], jobs=2,
                                            progress=False, polish_top=3))
    assert d.verdict == "explained"
    named = [e["effect"] for e in d.effects]
    assert sorted(named) == ["dead_time", "leakage"] and d.effect == named[0]
    vals = {e["effect"]: e["params"] for e in d.effects}
    assert 0.008 < vals["dead_time"]["delay_s"] < 0.012
    assert 0.9e-11 < vals["leakage"]["G_leak"] < 2.2e-11
    assert set(d.final_model.effects) == {"dead_time", "leakage"}     # the final model holds both
    for e in d.effects:
        assert e["gain_heldout"] > 0 and not e["uncertainty"][next(iter(e["uncertainty"]))]["ci95_reaches_min"]
    assert "leakage" in d.explanation and "dead" in d.explanation


def test_physics_in_no_catalogue_is_answered_unexplained_with_a_description(tmp_path):
    cfg = load_config()
    rig = perturbed(cfg, OFF_CENTRE)
    paths = make_logs(rig, str(tmp_path), noise_Pa=1500.0, seed=13, sensor=resonant_sensor_line(40.0, 0.06))
    logs = load_logs(paths, cfg.params.p_s_nominal)
    d = diagnose(cfg, logs, DiagnoseOptions(candidates=["sensor_lag", "dead_time", "line_dynamics"], jobs=2,
                                            progress=False, polish_top=3))
    assert d.verdict == "unexplained" and d.effect == "unexplained" and d.effects == []
    assert d.windows                                                   # where it shows
    osc = d.residual
    assert 30.0 < osc["oscillation_Hz"] < 50.0 and any("oscillation" in f for f in osc["features"])
    assert d.closest and all(c["rejected_because"] for c in d.closest)
    assert {c["effect"] for c in d.closest} <= {"sensor_lag", "dead_time", "line_dynamics"}
    assert "Unexplained" in d.explanation and "Hz" in d.explanation
    assert set(d.final_model.effects) == set()                         # the base model is the answer


def test_base_parameters_beyond_their_ranges_are_flagged_not_named_as_an_effect(tmp_path):
    """An effect-free rig whose base lies outside the calibration ranges (C_d and F_0 half a range beyond):
    the bounded calibration cannot reach it and the residual stands out, but the base refitted with the ranges
    widened leaves only noise, so the answer is `none` with the out-of-range parameters flagged, not a
    catalogue effect and not `unexplained`."""
    cfg = load_config()
    rig = perturbed(cfg, {**OFF_CENTRE, "C_d": 1.5, "F_0": -0.5})
    logs = load_logs(make_logs(rig, str(tmp_path), noise_Pa=1500.0, seed=14), cfg.params.p_s_nominal)
    d = diagnose(cfg, logs, DiagnoseOptions(candidates=["dead_time", "leakage", "current_deadband"], jobs=2,
                                            progress=False, polish_top=3))
    assert d.verdict == "none" and d.effects == [], (d.verdict, d.effect, d.decision.get("out_of_range"))
    oor = d.decision["out_of_range"]
    assert oor["explains"] and oor["sigmas_before"] > 2.0 >= oor["sigmas_widened"]
    widened = {f["parameter"]: f for f in d.flags if f.get("stage") == "widened base calibration"}
    assert "C_d" in widened and widened["C_d"]["bound"] == "max" and widened["C_d"]["value"] > cfg.uncertain["C_d"].max
    assert "beyond the stated range" in d.explanation


def test_a_base_beyond_its_ranges_is_reported_as_a_rival_of_the_named_effect(tmp_path):
    """Discovery seed 72's effect-free case_006 (base C_d, V_dead, k_pack drawn outside the calibration ranges):
    the bounded base is pinned at its bounds and entrained_air is named; the base refitted with the ranges
    widened reaches the held-out logs about as well, so the report says so — the rival's ratio, the parameters
    beyond their ranges flagged, a caveat in the explanation. (It does not veto the effect: on fresh seed 73 a
    veto turned three true deadband pairs into `none`, docs/diagnosis.md.)"""
    from clutch_sim_ros.analysis.discovery import _programme_order, run_case
    from clutch_sim_ros.truth import generate_case

    generate_case("none", 72001, str(tmp_path), wide_base=True)
    logs = _programme_order(str(tmp_path), sorted(f for f in os.listdir(tmp_path) if f.endswith(".csv")))
    _, fig = run_case(str(tmp_path), logs, load_config(), jobs=2)
    riv = fig["decision"]["base_rival"]
    assert riv["effect"] == "entrained_air" and fig["predicted_effects"][:1] == ["entrained_air"]
    assert riv["rivals"] and riv["excess_ratio"] <= riv["rival_ratio"] and riv["beyond"]
    assert "Caveat: the base alone" in fig["explanation"] and "check those parameters" in fig["explanation"]
