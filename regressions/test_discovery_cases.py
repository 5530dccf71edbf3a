"""Decisions pinned on benchmark cases (issue 14): each test regenerates one `clutch-sim benchmark-discovery` case
from its seed and diagnoses it as the benchmark does (the whole catalogue, three logs, leave one log out). Each takes
1-4 minutes, so they are a tier of their own, outside the suite run often: `bash scripts/regressions.sh`, which CI
runs after `bash scripts/test.sh`."""
import json
import os

from clutch_sim_ros.analysis.diagnose import DEFAULT_POLICY
from clutch_sim_ros.core.params import load_config


def _discovery_case(effect: str, case_seed: int, out_dir: str, wide_base: bool) -> dict:
    """A benchmark case regenerated from its seed and diagnosed as the benchmark does."""
    from clutch_sim_ros.analysis.discovery import _programme_order, run_case
    from clutch_sim_ros.truth import generate_case

    generate_case(effect, case_seed, out_dir, wide_base=wide_base)
    logs = _programme_order(out_dir, sorted(f for f in os.listdir(out_dir) if f.endswith(".csv")))
    return run_case(out_dir, logs, load_config(), jobs=2)[1]


def test_a_base_beyond_its_ranges_that_beats_the_effect_held_out_vetoes_it(tmp_path):
    """Discovery seed 72's effect-free case_006 (base C_d, V_dead, k_pack drawn outside the calibration ranges):
    the bounded base is pinned at its bounds and entrained_air passes every evidence gate, but the base refitted
    with the ranges widened reaches the held-out logs better than the model with the effect (excess ratio < 1):
    the effect is not named, the parameters beyond their ranges are flagged, and the report says why."""
    fig = _discovery_case("none", 72001, str(tmp_path), wide_base=True)
    riv = fig["decision"]["base_rival"]
    assert riv["effect"] == "entrained_air" and riv["vetoes"] and riv["excess_ratio"] < riv["rival_veto_ratio"]
    assert not riv["needed_beyond_rival"]  # fitted on top of the rival, the air adds too little
    assert riv["lr_off_on_rival"] >= -1e-6  # one start is the rival itself: the fit on top is never worse in-sample
    assert fig["predicted_effects"] == [] and fig["verdict"] in ("none", "unexplained")
    assert fig["widened_flags"] and set(fig["widened_flags"]) <= set(riv["beyond"]) | {"C_d", "V_dead", "k_pack"}
    assert "entrained_air came closest but is not named" in fig["explanation"] or fig["verdict"] == "unexplained"
    assert "reaches the held-out logs better" in json.dumps(fig)


def test_a_base_beyond_its_ranges_that_nearly_matches_the_effect_is_a_caveat(tmp_path):
    """Discovery seed 73's case_020 (a concealed deadband + coil pair on an in-range base): the deadband is named;
    the widened base comes within the rival ratio of it held out (a deadband is an F_0 offset on these logs) but
    does not beat it, so the effect stays named with a caveat and the widened parameters flagged."""
    fig = _discovery_case("current_deadband+coil_dynamics", 73005, str(tmp_path), wide_base=False)
    riv = fig["decision"]["base_rival"]
    assert fig["predicted_effects"][:1] == ["current_deadband"] and riv["effect"] == "current_deadband"
    assert riv["rivals"] and not riv["vetoes"]
    assert riv["rival_veto_ratio"] <= riv["excess_ratio"] <= riv["rival_ratio"] and riv["beyond"]
    assert set(fig["widened_flags"]) == set(riv["beyond"])
    assert "Caveat: the base alone" in fig["explanation"] and "check those parameters" in fig["explanation"]
    assert "nearly as well" in fig["explanation"]  # within the rival ratio, not below the veto's 1x


def test_forward_selection_refits_the_effects_it_named_with_each_new_candidate(tmp_path):
    """Fresh discovery seed 80's case_029 (a CAN dead time of 12.5 ms and a PI-driven coil of 6.7 ms on the
    truth rig): the dead time, fitted alone, also takes the coil's lag; held at that value in the second
    stage a coil on top of it removed nothing and the dead time was named alone. Refitted with each new
    candidate (as stepwise regression re-estimates every term), both are named with their values."""
    r = _discovery_case("dead_time+coil_dynamics", 80001, str(tmp_path / "case"), wide_base=False)
    assert r["verdict"] == "explained"
    assert sorted(r["predicted_effects"]) == ["coil_dynamics", "dead_time"]
    assert 0.010 < r["fitted"]["dead_time"]["delay_s"] < 0.017
    assert 0.003 < r["fitted"]["coil_dynamics"]["tau_coil_s"] < 0.010
    stage2 = r["decision"]["stages"][1]
    assert stage2["best"] == "coil_dynamics" and stage2["gain"] > 0.5
    assert r["heldout_after"] < 0.5 * r["heldout_before"]


def test_named_effects_that_leave_most_of_the_residual_far_out_are_no_answer(tmp_path):
    """Fresh discovery seed 82's case_014 (a 31 Hz sensor-line resonance, in no catalogue): a dead time passed
    the step's gate (27 % of the held-out excess removed, dBIC -224) and left 8.2 noise sigmas; nothing more
    was found. The answer is `unexplained`, the dead time closest with why it is not named."""
    r = _discovery_case("sensor_resonance", 82001, str(tmp_path / "case"), wide_base=False)
    assert r["verdict"] == "unexplained" and r["predicted_effects"] == []
    enough = r["decision"]["explains_enough"]
    assert not enough["explains"] and enough["named"] == ["dead_time"]
    assert enough["total_gain"] < 0.5 and enough["rest_sigma"] > 2.0
    assert "dead_time (the model with dead_time removes only" in r["explanation"]
    assert "oscillation" in r["explanation"]


def test_a_second_effect_is_looked_for_once_the_first_leaves_the_residual_below_the_first_gate(tmp_path):
    """Fresh discovery seed 84's case_020 (a dead time + entrained air): the first stage named a sensor lag
    (the dead time's equal on these logs), which left 1.8 noise sigmas in the fit logs, under the 2 needed to
    name a first effect, so the search stopped there. A further effect is looked for down to 1.5 sigmas, and
    the air, removing most of what was left held out, is named on top."""
    r = _discovery_case("dead_time+entrained_air", 84005, str(tmp_path / "case"), wide_base=False)
    assert r["verdict"] == "explained" and "entrained_air" in r["predicted_effects"]
    stage2 = r["decision"]["stages"][1]
    sigma = stage2["base_excess_fit_nrmse"] / stage2["noise_fit_nrmse"]
    assert stage2["name_sigma"] == DEFAULT_POLICY.next_sigma and DEFAULT_POLICY.next_sigma < sigma < 2.0
    assert stage2["best"] == "entrained_air" and stage2["gain"] >= DEFAULT_POLICY.next_min_gain
    assert r["heldout_after"] < 0.5 * r["heldout_before"]


def test_a_first_effect_that_absorbs_part_of_a_second_gives_way_to_a_runner_up(tmp_path):
    """Fresh discovery seed 86's case_003 (a deadband + line): greedy selection named entrained air first (the
    line's compliance), which left 13 noise sigmas held out that neither the deadband nor the line removed on top.
    The selection is run again from the runner-up of stage 1, the line, and the deadband is then named on top;
    that order leaves far less held out and is kept, the comparison in the report."""
    # (the whole catalogue, as the benchmark ran it: with six entries only, a dead time was named on top as well)
    r = _discovery_case("current_deadband+line_dynamics", 86000, str(tmp_path / "case"), wide_base=False)
    assert r["verdict"] == "explained"
    assert set(r["predicted_effects"]) == {"current_deadband", "line_dynamics"}
    other = r["decision"]["other_first"]
    greedy, kept = other["tried"][0], next(t for t in other["tried"] if t["first"] == other["kept"])
    assert greedy["first"] == "entrained_air" and other["kept"] == "line_dynamics"
    assert kept["rest_sigma_heldout"] ** 2 <= (1 - DEFAULT_POLICY.next_min_gain) * greedy["rest_sigma_heldout"] ** 2
    # another order is searched for at most other_first_effects (a bounded cost), and the rule says so
    assert all(len(t["named"]) <= DEFAULT_POLICY.other_first_effects for t in other["tried"][1:])
    assert f"at most {DEFAULT_POLICY.other_first_effects} effects" in other["rule"]
    assert r["heldout_after"] < 0.5 * r["heldout_before"]


def test_a_stop_whose_verdict_decides_nothing_skips_the_out_of_range_search_and_says_so(tmp_path):
    """Fresh discovery seed 99's case_022 (a dead time + line): both are named and leave 3.2 noise sigmas held
    out, under the 5 that start other orders, so the search that stops the selection decides only whether the
    answer says it may be partial. Its out-of-range search (30 of the case's 130 s) is skipped there, and the
    answer says the base beyond its ranges was not searched for that rest."""
    r = _discovery_case("dead_time+line_dynamics", 99005, str(tmp_path / "case"), wide_base=False)
    assert r["verdict"] == "explained" and set(r["predicted_effects"]) == {"dead_time", "line_dynamics"}
    enough = r["decision"]["explains_enough"]
    assert enough["explains"] and enough["rest_sigma"] < DEFAULT_POLICY.other_first_sigma
    stop = r["decision"]["next_search"]
    assert stop["verdict"] == "unexplained" and stop["out_of_range"]["searched"] is False
    assert r["decision"]["rest_unexplained"]["out_of_range_searched"] is False
    assert "The answer may be partial" in r["explanation"]
    assert f"not searched for a rest under {DEFAULT_POLICY.other_first_sigma:g} sigmas" in r["explanation"]
    assert "other_first" not in r["decision"]


def test_other_orders_stop_once_the_order_kept_leaves_under_the_bar_that_started_them(tmp_path):
    """Fresh discovery seed 103's case_027 (a single coil, driven by a PI current loop on the truth rig): the coil
    named first left 7.7 noise sigmas, so other first effects were tried. The line first, tried first, left 3.5
    and was kept; the sensor lag first, tried after it, cost 26 of the case's 123 s and left 5.9. An order kept
    under the 5 sigmas that start other orders settles it: no further order is tried."""
    r = _discovery_case("coil_dynamics", 103000, str(tmp_path / "case"), wide_base=False)
    with open(tmp_path / "case" / "truth.json", encoding="utf-8") as fh:
        assert json.load(fh)["case"] == "78a6d6f9f8"  # the benchmark's case, regenerated
    assert r["verdict"] == "explained" and "coil_dynamics" in r["predicted_effects"]
    other = r["decision"]["other_first"]
    greedy, last = other["tried"][0], other["tried"][-1]
    assert greedy["first"] == "coil_dynamics" and greedy["rest_sigma_heldout"] >= DEFAULT_POLICY.other_first_sigma
    assert other["kept"] == last["first"] and last["rest_sigma_heldout"] < DEFAULT_POLICY.other_first_sigma
    assert len(other["tried"]) == 2  # the second runner-up is not tried
    assert f"until the order kept leaves < {DEFAULT_POLICY.other_first_sigma:g} sigmas" in other["rule"]
    assert r["heldout_after"] < 0.7 * r["heldout_before"]


def test_a_sensor_lag_left_no_lag_share_by_the_joint_fit_is_named_as_the_dead_time_it_nests(tmp_path):
    """Fresh discovery seed 107's case_015 (a CAN-like dead time of 5 ms with jitter + entrained air that
    dissolves): stage 1 named a sensor lag (its lag share holding part of what the air does), the air was named on
    top, and in the final joint fit the sensor lag's lag share went to 0.0004: a pure delay, which the catalogue
    holds as the dead time with one parameter fewer. Occam is applied once more to the joint model, and the dead
    time is named beside the air."""
    r = _discovery_case("dead_time+entrained_air", 107000, str(tmp_path / "case"), wide_base=False)
    with open(tmp_path / "case" / "truth.json", encoding="utf-8") as fh:
        assert json.load(fh)["case"] == "eb92fc9559"  # the benchmark's case, regenerated
    assert r["verdict"] == "explained" and sorted(r["predicted_effects"]) == ["dead_time", "entrained_air"]
    assert r["decision"]["stages"][0]["best"] == "sensor_lag"
    (nested,) = r["decision"]["nested_final"]
    assert nested["named"] == "sensor_lag" and nested["kept"] == "dead_time"
    assert nested["delta_bic_richer_vs_simpler"] > DEFAULT_POLICY.strong_dbic
    assert 0.004 < r["fitted"]["dead_time"]["delay_s"] < 0.006 and "sensor_lag" not in r["fitted"]
    assert "so the simpler entry is named" in r["explanation"] and "sensor_lag" in r["look_alikes"]
    assert r["heldout_after"] < 0.5 * r["heldout_before"]


def test_a_rival_base_does_not_veto_an_effect_the_data_still_need_on_top_of_it(tmp_path):
    """Fresh discovery seed 97's case_000 (a single driver deadband of 27 mA with hysteresis, on an in-range base):
    the base refitted with its ranges widened (k_a, c_v, V_dead, k_pack beyond them) reached the held-out logs at
    0.76x the deadband model's excess error, which vetoed the deadband (answered `unexplained`). The veto now first
    fits the deadband on top of that rival: there it still removes most of the rival's held-out excess and its
    strength is distinct from off, so the data ask for it: it is named, with the rival as a caveat."""
    r = _discovery_case("current_deadband", 97000, str(tmp_path / "case"), wide_base=False)
    with open(tmp_path / "case" / "truth.json", encoding="utf-8") as fh:
        assert json.load(fh)["case"] == "e27b87651c"  # the benchmark's case, regenerated
    riv = r["decision"]["base_rival"]
    assert riv["effect"] == "current_deadband" and riv["excess_ratio"] < riv["rival_veto_ratio"]  # it would veto
    assert riv["needed_beyond_rival"] and not riv["vetoes"]
    assert riv["gain_over_rival"] >= DEFAULT_POLICY.min_total_gain and riv["lr_off_on_rival"] > DEFAULT_POLICY.strength_lr
    assert r["verdict"] == "explained" and r["predicted_effects"] == ["current_deadband"]
    assert "Caveat: the base alone" in r["explanation"]
    assert "slightly better" in r["explanation"] and "still removes" in r["explanation"]  # not "nearly as well"
    assert r["heldout_after"] < 0.6 * r["heldout_before"]


def test_what_the_named_effects_leave_is_judged_on_their_best_fit_the_next_search_refitted(tmp_path):
    """Fresh discovery seed 117's case_019 (a weak supply droop: regulator droop, pump flow limit and a gas
    accumulator): stage 1's supply_sag fit settled in a valley at R_sup 1.2e9 and removed only 47 % of the held-out
    excess, leaving 2.0 noise sigmas, so the answer was `unexplained`. The search after it refits the named droop
    with the uncertain values (its base is that model) and, by the same folds, leaves 0.46 sigmas: what the named
    effects leave is judged on that refit, the droop is named, and the final model starts from the refit."""
    r = _discovery_case("supply_sag", 117000, str(tmp_path / "case"), wide_base=False)
    with open(tmp_path / "case" / "truth.json", encoding="utf-8") as fh:
        assert json.load(fh)["case"] == "adf4b08f7d"  # the benchmark's case, regenerated
    enough = r["decision"]["explains_enough"]
    assert enough["judged_on"] == "the next search's refit"
    assert enough["excess_heldout_refit"] < 0.5 * enough["excess_heldout_named_stage"]
    assert enough["explains"] and enough["rest_sigma"] <= DEFAULT_POLICY.unexplained_sigma
    assert r["verdict"] == "explained" and r["predicted_effects"] == ["supply_sag"]
    assert r["decision"]["stages"][0]["gain"] < DEFAULT_POLICY.min_total_gain  # stage 1's own fit alone: not enough
    assert r["heldout_after"] < 0.7 * r["heldout_before"]


def test_a_weak_first_effect_below_the_gate_is_named_on_decisive_evidence(tmp_path):
    """Fresh discovery seed 123's case_016 (a weak supply droop): the base stood only 1.28 noise sigmas out in the
    fit logs, under the first gate's 2, so the answer was `none` although supply_sag removed 95 % of the held-out
    excess with dBIC -96. Between 1 and 2 sigmas a first effect is named on decisive evidence (>= 75 % removed,
    dBIC < -10), and the unseen fourth log improves."""
    r = _discovery_case("supply_sag", 123000, str(tmp_path / "case"), wide_base=False)
    with open(tmp_path / "case" / "truth.json", encoding="utf-8") as fh:
        assert json.load(fh)["case"] == "e76984521a"  # the benchmark's case, regenerated
    first = r["decision"].get("stages", [r["decision"]])[0]  # one stage: the decision is its own
    assert not first["stands_out_fit"] and first["named_below_gate"]
    assert first["base_excess_fit_nrmse"] > DEFAULT_POLICY.weak_sigma * first["noise_fit_nrmse"]
    assert r["verdict"] == "explained" and r["predicted_effects"] == ["supply_sag"]
    assert "named on decisive evidence" in r["explanation"]
    assert r["heldout_after"] < 0.8 * r["heldout_before"]



def test_an_effect_on_a_base_beyond_its_ranges_is_named_once_the_ranges_are_widened(tmp_path):
    """Benchmark kind single-wide-base, development seed 117's supply droop (case seed 117502, k_a, F_0, C_d and
    k_pack drawn beyond their ranges), through `clutch-sim diagnose` as a user runs it: within the stated ranges
    the base is pinned at its bounds, no candidate removes enough (seal friction closest, 19 %) and the answer was
    `unexplained`, while the base with its ranges widened removed 94 % of the in-sample excess power. The diagnosis
    runs once more on the widened ranges: the droop is named, the parameters beyond their ranges are flagged, the
    report passes the contract, and FITTED.yaml (holding the widened ranges) loads and holds those values."""
    from clutch_sim_ros.analysis.discovery import _programme_order
    from clutch_sim_ros.cli import main
    from clutch_sim_ros.truth import generate_case

    case = str(tmp_path / "case")
    generate_case("supply_sag", 117502, case, wide_base=True)
    with open(os.path.join(case, "truth.json"), encoding="utf-8") as fh:
        truth = json.load(fh)
    assert truth["kind"] == "single-wide-base" and truth["case"] == "9a00d97dcb"  # the case, regenerated
    logs = _programme_order(case, sorted(f for f in os.listdir(case) if f.endswith(".csv")))[:3]  # as the benchmark
    rep_path, fitted = str(tmp_path / "REPORT.json"), str(tmp_path / "FITTED.yaml")
    assert main(["diagnose", *logs, "--json", rep_path, "--save-model", fitted, "--jobs", "2", "--quiet"]) == 0
    with open(rep_path, encoding="utf-8") as fh:
        rep = json.load(fh)
    assert rep["verdict"] == "explained" and [e["effect"] for e in rep["effects"]] == ["supply_sag"]
    beyond = rep["decision"]["beyond_ranges"]
    assert beyond["verdict_within_ranges"] == "unexplained" and beyond["named_widened"] == ["supply_sag"]
    assert set(beyond["beyond"]) & set(truth["base_outside_ranges"])  # a parameter the rig has beyond its range
    flagged = {f["parameter"] for f in rep["flags"] if f["stage"] == "widened base calibration"}
    assert set(beyond["beyond"]) <= flagged
    assert "beyond its stated ranges" in rep["explanation"] and "check those parameters on the rig" in rep["explanation"]
    checker = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "..", "shared", "checks",
                           "report_contract.py")
    if os.path.isfile(checker):
        import importlib.util

        spec = importlib.util.spec_from_file_location("report_contract", checker)
        mod = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(mod)
        assert mod.problems(rep, logs) == []
    cfg, loaded = load_config(), load_config(fitted)  # its values within its own, widened, ranges
    assert "supply_sag" in loaded.effects
    assert any(not cfg.uncertain[p].min <= getattr(loaded.params, p) <= cfg.uncertain[p].max for p in beyond["beyond"])
