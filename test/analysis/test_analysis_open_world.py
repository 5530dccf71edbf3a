"""Open-world diagnosis (issue 14): two concealed effects named together; physics in no catalogue -> unexplained."""
import os

from clutch_sim_ros.analysis.dataset import load_logs
from clutch_sim_ros.analysis.diagnose import DEFAULT_POLICY, DiagnoseOptions, diagnose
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


def test_the_widened_base_is_fitted_beyond_the_basin_of_its_bounds(tmp_path):
    """An effect-free rig with C_d half a range below its minimum and k_pack beyond its maximum: the bounded
    calibration pins C_d at its bound; calibrated with the ranges widened from there, a local search stays in
    the bound's basin. The widened fit's second start (every pinned parameter half a range beyond its bound)
    reaches the rig's C_d and halves the cost, so the rival check weighs a base fitted as well as the effect."""
    import numpy as np

    from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model
    from clutch_sim_ros.analysis.calibrate import bound_flags, calibrate, uncertain_fit_params
    from clutch_sim_ros.analysis.diagnose import _widened, _widened_fit

    cfg = load_config()
    rig = perturbed(cfg, {"k_a": 0.6, "F_0": 0.4, "C_d": -0.5, "c_v": 0.5, "V_dead": -0.3, "k_pack": 1.25})
    logs = load_logs(make_logs(rig, str(tmp_path), noise_Pa=1500.0, seed=3), cfg.params.p_s_nominal)
    sim = BatchSimulator(cfg, logs)
    unc = uncertain_fit_params(cfg, None)
    nominal = Model({n: getattr(cfg.params, n) for n in cfg.uncertain}, {})
    idx = list(range(len(logs)))
    base = calibrate(sim, unc, nominal, idx, max_nfev=30)
    assert {f["parameter"]: f["bound"] for f in bound_flags(base)}.get("C_d") == "min"
    wide = [_widened(p) for p in unc]
    from_bound = np.array([w.to_unit(p.from_unit(z)) for p, w, z in zip(unc, wide, base.z)])
    one = calibrate(sim, wide, nominal, idx, z0=from_bound, max_nfev=30)
    _, two = _widened_fit(sim, unc, nominal, idx, base, 30)
    k = [p.name for p in unc].index("C_d")
    c_d = {"one": wide[k].from_unit(one.z[k]), "two": wide[k].from_unit(two.z[k])}
    true_c_d = rig.params.C_d
    assert two.cost < 0.7 * one.cost
    assert abs(c_d["two"] - true_c_d) < 0.5 * abs(c_d["one"] - true_c_d)
    assert c_d["two"] < cfg.uncertain["C_d"].min


def test_the_out_of_range_check_searches_the_whole_widened_box(tmp_path):
    """Discovery seed 77's effect-free case_028 (its base outside five of six ranges): the widened fit from the
    local starts (the bounded fit, pushed beyond its bounds) ends in a valley 7 noise sigmas out and the check
    would answer "unexplained"; the global search (quasi-random starts over the widened box) reaches the logs
    within the noise threshold, so the out-of-range base explains the residual ("none", parameters flagged)."""
    from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model
    from clutch_sim_ros.analysis.calibrate import calibrate, uncertain_fit_params
    from clutch_sim_ros.analysis.diagnose import _out_of_range_check, _widened_fit
    from clutch_sim_ros.analysis.discovery import _programme_order
    from clutch_sim_ros.analysis.metrics import noise_floor
    from clutch_sim_ros.truth import generate_case

    out = str(tmp_path)
    generate_case("none", 77003, out, wide_base=True)
    fit_logs = _programme_order(out, sorted(f for f in os.listdir(out) if f.endswith(".csv")))[:-1]
    cfg = load_config()
    logs = load_logs(fit_logs, cfg.params.p_s_nominal)
    sim = BatchSimulator(cfg, logs)
    unc = uncertain_fit_params(cfg, None)
    nominal = Model({n: getattr(cfg.params, n) for n in cfg.uncertain}, {})
    idx = list(range(len(logs)))
    noise_n = [noise_floor(lg.p_meas) / lg.span for lg in logs]
    noise_fit = float(sum(n**2 for n in noise_n) / len(noise_n)) ** 0.5
    base = calibrate(sim, unc, nominal, idx, max_nfev=30)

    def check(global_search: bool) -> dict:
        wide = _widened_fit(sim, unc, nominal, idx, base, 30, global_search=global_search)
        return _out_of_range_check(wide, unc, idx, base, noise_n, noise_fit, DEFAULT_POLICY)

    local, whole = check(False), check(True)
    assert not local["explains"] and local["sigmas_widened"] > 2 * DEFAULT_POLICY.unexplained_sigma
    assert whole["explains"] and whole["sigmas_widened"] <= DEFAULT_POLICY.unexplained_sigma
    assert len(whole["beyond"]) >= 2 and whole["flags"]


def test_another_first_effect_is_tried_only_on_an_unexplained_rest_and_kept_only_when_clearly_better():
    pol = DEFAULT_POLICY
    assert pol.tries_other_first(13.4, True) and not pol.tries_other_first(13.4, False)
    assert not pol.tries_other_first(4.5, True)  # 84_030, a dead time + seal friction named in full, left 4.5
    assert pol.other_first(0.0340, 0.0386) and not pol.other_first(0.0081, 0.0142)  # 86_003's line; 86_013's lag
    assert pol.prefers_other_first(13.4, 4.5) and not pol.prefers_other_first(4.5, 3.5)
    # 103_027: the line first kept at 3.5 sigmas settles it (the sensor lag first not tried after); 5.9 would not
    assert pol.settles_other_first(3.5) and not pol.settles_other_first(pol.other_first_sigma)
    assert not pol.settles_other_first(5.9)


def test_below_the_first_gate_a_further_effect_must_remove_most_of_what_is_left():
    pol = DEFAULT_POLICY
    # 83_012, a true coil lag named: a dead time on top took 24 % of a 1.67-sigma rest with dBIC -34
    assert pol.names(1.2, 1.0, 1.67, 1.0, 0.24, -34.0, 1.1, True, later=True) is False
    assert pol.names(1.2, 1.0, 1.67, 1.0, 0.71, -83.0, 0.6, True, later=True)  # 84_020's air on a sensor lag
    assert not pol.names(1.2, 1.0, 1.67, 1.0, 0.71, -83.0, 0.6, True)  # a first effect: 2 sigmas, or decisive
    assert not pol.names(1.2, 1.0, 1.4, 1.0, 0.9, -83.0, 0.3, True, later=True)  # under the later gate too
    assert pol.names(3.0, 1.0, 2.5, 1.0, 0.24, -34.0, 1.1, True, later=True)  # above 2 sigmas: the usual shares
    assert "1.5 for a further effect" in pol.rule


def test_a_first_effect_below_the_gate_is_named_only_on_decisive_evidence():
    pol = DEFAULT_POLICY
    # fresh seed 123 case_016, a weak supply droop: the base 1.28 sigmas out, supply_sag removed 95 % with dBIC -96
    assert pol.names(1.28, 1.0, 1.28, 1.0, 0.95, -95.6, 0.29, True)
    assert pol.decisive_below_gate(0.95, -95.6, 1.28, 1.0, later=False)
    # effect-free 122_025: 1.20 sigmas, a deadband removed 77 % but with dBIC -9.2 (not very strong evidence)
    assert not pol.names(1.2, 1.0, 1.2, 1.0, 0.77, -9.2, 0.5, True)
    # effect-free 118_029: 1.72 sigmas, a deadband removed 54 % with dBIC -339 (a share a form mismatch reaches)
    assert not pol.names(1.72, 1.0, 1.72, 1.0, 0.54, -339.0, 1.2, True)
    # 120_014, a true entrained air: 74.9 % is short of the three quarters
    assert not pol.names(1.43, 1.0, 1.34, 1.0, 0.749, -118.0, 0.7, True)
    assert not pol.names(0.9, 1.0, 0.9, 1.0, 0.99, -200.0, 0.1, True)  # within 1 sigma: never
    assert not pol.decisive_below_gate(0.95, -95.6, 1.28, 1.0, later=True)  # later stages have their own gate
    assert not pol.names(0.4, 1.0, 1.28, 1.0, 0.95, -95.6, 0.29, True)  # the held-out excess must stand out too
    assert "> 1 for a first effect removing >= 75 % with dBIC < -10" in pol.rule


def _joint_fit_naming(cfg, logs, effects):
    """A joint fit of the uncertain parameters and every effect's fitted parameters from the given values (as
    `_combine` makes of a forward selection), on all logs."""
    from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model
    from clutch_sim_ros.analysis.calibrate import calibrate, effect_fit_params, uncertain_fit_params

    sim = BatchSimulator(cfg, logs)
    unc = uncertain_fit_params(cfg)
    params = [p for c in effects for p in effect_fit_params(c)] + unc
    nominal = dict(cfg.params.items())
    start = Model({p.name: float(nominal[p.name]) for p in unc}, effects)
    z0 = [p.to_unit(start.params[p.name] if p.effect is None else effects[p.effect][p.name]) for p in params]
    return sim, unc, calibrate(sim, params, start, list(range(len(logs))), z0=z0, max_nfev=6)


def test_a_named_effect_that_the_joint_fit_reduces_to_a_simpler_entry_is_named_as_that_entry(tmp_path):
    """Occam on the final joint model (107_015: a sensor lag + air whose lag share went to 0.0004 once the air
    joined it): a sensor lag with no lag share left is the dead time it nests, and is named so; one with a real
    lag share keeps its name."""
    from clutch_sim_ros.analysis.diagnose import _simpler_nested_final

    cfg = load_config()
    opt = DiagnoseOptions(progress=False, jobs=2)
    (tmp_path / "delay").mkdir()
    (tmp_path / "lag").mkdir()
    delayed = cfg.with_effects({"dead_time": {"delay_s": 0.006}, "leakage": {"G_leak": 1.5e-11}})
    logs = load_logs(make_logs(delayed, str(tmp_path / "delay"), noise_Pa=1500.0, seed=21), cfg.params.p_s_nominal)
    sim, unc, joint = _joint_fit_naming(
        cfg, logs, {"sensor_lag": {"latency_sensor_s": 0.006, "lag_share": 0.01}, "leakage": {"G_leak": 1.5e-11}})
    named, kept, records = _simpler_nested_final(sim, unc, joint, ["sensor_lag", "leakage"], 500.0, opt)
    assert named == ["dead_time", "leakage"] and set(kept.model.effects) == {"dead_time", "leakage"}
    assert abs(kept.model.effects["dead_time"]["delay_s"] - 0.006) < 0.001
    assert kept.cost <= 1.05 * joint.cost
    assert records[0]["kept"] == "dead_time" and records[0]["delta_bic_richer_vs_simpler"] > DEFAULT_POLICY.strong_dbic

    lagged = cfg.with_effects({"sensor_lag": {"latency_sensor_s": 0.008, "lag_share": 0.7},
                               "leakage": {"G_leak": 1.5e-11}})
    logs = load_logs(make_logs(lagged, str(tmp_path / "lag"), noise_Pa=1500.0, seed=22), cfg.params.p_s_nominal)
    sim, unc, joint = _joint_fit_naming(
        cfg, logs, {"sensor_lag": {"latency_sensor_s": 0.008, "lag_share": 0.7}, "leakage": {"G_leak": 1.5e-11}})
    named, kept, records = _simpler_nested_final(sim, unc, joint, ["sensor_lag", "leakage"], 500.0, opt)
    assert named == ["sensor_lag", "leakage"] and kept is joint
    assert records[0]["kept"] == "sensor_lag" and records[0]["delta_bic_richer_vs_simpler"] <= DEFAULT_POLICY.strong_dbic


def test_what_named_effects_leave_is_judged_on_the_better_of_their_stage_fit_and_the_next_searchs_refit():
    """The search after the last named effect has that model as its base, refitted and validated by the same
    folds: when it leaves less held out than the stage's own fit, that is what the named effects leave (fresh
    seed 117 case_019's figures); when it leaves more, the stage's fit stands."""
    from types import SimpleNamespace

    from clutch_sim_ros.analysis.diagnose import _explains_enough, _refit_is_better

    stage = SimpleNamespace(decision={"base_excess_nrmse": 0.00865, "noise_nrmse": 0.00309, "gain": 0.47})
    alone = _explains_enough(stage, stage, DEFAULT_POLICY)
    assert not alone["explains"] and 2.0 < alone["rest_sigma"] < 2.1 and "judged_on" not in alone
    better = SimpleNamespace(decision={"base_excess_nrmse": 0.00141, "noise_nrmse": 0.00309})
    judged = _explains_enough(stage, stage, DEFAULT_POLICY, refit=better)
    assert judged["explains"] and _refit_is_better(judged)
    assert abs(judged["rest_sigma"] - 0.00141 / 0.00309) < 1e-9 and judged["total_gain"] > 0.95
    worse = SimpleNamespace(decision={"base_excess_nrmse": 0.0080, "noise_nrmse": 0.00309})
    kept = _explains_enough(stage, stage, DEFAULT_POLICY, refit=worse)
    assert not _refit_is_better(kept) and kept["rest_sigma"] == alone["rest_sigma"] and not kept["explains"]
    # the same model refitted, equal but for the last digits (125_021: 2e-15): the stage's fit stands
    e_named = 0.00865 * (1.0 - 0.47) ** 0.5
    same = SimpleNamespace(decision={"base_excess_nrmse": e_named * (1.0 - 1e-13), "noise_nrmse": 0.00309})
    tied = _explains_enough(stage, stage, DEFAULT_POLICY, refit=same)
    assert not _refit_is_better(tied) and tied["judged_on"] == "the last named stage's fit"
    assert tied["rest_sigma"] == alone["rest_sigma"]
