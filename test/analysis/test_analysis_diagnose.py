"""Diagnosis end to end on short synthetic logs (core plant + one effect + noise), through the real CLI."""
import csv
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from clutch_sim_ros.analysis.policy import EvidencePolicy
from clutch_sim_ros.cli import main
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.io.benchlog import read_log

from .helpers_analysis import make_logs, perturbed

CANDIDATES = "dead_time,sensor_lag,leakage"
OFF_CENTRE = {"k_a": 0.7, "F_0": 0.35, "C_d": 0.6, "c_v": 0.5, "V_dead": 0.4, "k_pack": 0.55}


def _env(repo):
    return dict(os.environ, PYTHONPATH=repo + os.pathsep + os.environ.get("PYTHONPATH", ""),
                ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", AMENT_PREFIX_PATH=sys.prefix)


# the tests on the one diagnosed case run in one test worker, so the module fixture is computed once
ON_THE_CASE = pytest.mark.xdist_group("dead_time_case")


@pytest.fixture(scope="module")
def dead_time_case(tmp_path_factory):
    d = tmp_path_factory.mktemp("dead_time_case")
    cfg = perturbed(load_config(), OFF_CENTRE).with_effects({"dead_time": {"delay_s": 0.012}})
    logs = make_logs(cfg, str(d), noise_Pa=1500.0, seed=11)
    rep, fitted, html = d / "REPORT.json", d / "FITTED.yaml", d / "html"
    rc = main(["diagnose", *logs, "--json", str(rep), "--save-model", str(fitted), "--report", str(html),
               "--candidates", CANDIDATES, "--jobs", "2", "--quiet"])
    assert rc == 0
    return logs, json.load(open(rep)), str(rep), str(fitted), str(html)


@ON_THE_CASE
def test_diagnose_names_the_concealed_effect_and_improves_the_heldout_log(dead_time_case):
    logs, rep, *_ = dead_time_case
    assert rep["effect"] == "dead_time"
    top = rep["ranking"][0]
    assert top["effect"] == "dead_time"
    assert top["nrmse_validation"] < 0.5 * rep["base"]["nrmse_validation"]  # held-out log, never fitted
    assert rep["validation_logs"] == sorted(os.path.basename(p) for p in logs)  # each held out in turn
    assert rep["nrmse_after"] < 0.5 * rep["nrmse_calibrated"] < rep["nrmse_before"]
    delay = top["params"]["delay_s"]
    assert 0.009 < delay < 0.015
    assert "dead time" in rep["explanation"] and "ms" in rep["explanation"]
    assert rep["windows"] and {"log", "t_start", "t_end", "phase", "rms", "shape"} <= set(rep["windows"][0])
    assert {w["log"] for w in rep["windows"]} <= {os.path.basename(p) for p in logs}


@ON_THE_CASE
def test_report_passes_the_contract_checker(dead_time_case, shared_dir, repo):
    logs, _, rep_path, _, _ = dead_time_case
    chk = os.path.join(shared_dir, "checks", "report_contract.py")
    out = subprocess.run([sys.executable, chk, rep_path, *logs], capture_output=True, text=True, env=_env(repo))
    assert out.returncode == 0, out.stdout + out.stderr
    assert "report contract: OK" in out.stdout


@ON_THE_CASE
def test_fitted_yaml_resimulates_through_the_cli(dead_time_case, tmp_path, repo):
    logs, rep, _, fitted, _ = dead_time_case
    assert "dead_time" in load_config(fitted).effects
    sim_csv = tmp_path / "SIM.csv"
    out = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "simulate", "--config", fitted, logs[0],
                          "--out", str(sim_csv)], capture_output=True, text=True, env=_env(repo), cwd=repo)
    assert out.returncode == 0, out.stderr
    sim = read_log(str(sim_csv), required=("time_s",))
    meas = read_log(logs[0])
    e = float(np.sqrt(np.mean(((meas.p_clutch - sim.p_clutch) / np.ptp(meas.p_clutch)) ** 2)))
    per_log = {p["log"]: p for p in rep["per_log"]}
    assert e == pytest.approx(per_log[os.path.basename(logs[0])]["nrmse_after"], rel=1e-3, abs=1e-5)


@ON_THE_CASE
def test_html_report_has_before_after_plots(dead_time_case):
    *_, html = dead_time_case
    files = os.listdir(html)
    assert "index.html" in files
    assert len([f for f in files if f.endswith(".png")]) == 3
    text = open(os.path.join(html, "index.html"), encoding="utf-8").read()
    assert "dead_time" in text and "<img" in text


def test_effect_free_logs_answer_none_without_reading_the_truth(tmp_path):
    from clutch_sim_ros.analysis.discovery import run_case

    cfg = load_config()
    paths = make_logs(perturbed(cfg, OFF_CENTRE), str(tmp_path), noise_Pa=2000.0, seed=5)
    (tmp_path / "truth.json").mkdir()  # a truth.json the diagnosis could not even open
    effect, fig = run_case(str(tmp_path), paths, cfg, candidates=CANDIDATES.split(","))
    assert effect == "none", fig
    assert fig["fitted"] == {}
    assert fig["heldout_after"] == pytest.approx(fig["heldout_before"])  # the base model is the answer
    assert fig["heldout_before"] < 0.5 * fig["heldout_nominal"]         # calibration alone closes the gap
    assert "No candidate" in fig["explanation"]


def test_benchmark_summary_counts_confusions_and_false_alarms():
    from clutch_sim_ros.analysis.discovery import CaseResult, format_summary, summarise

    def case(truth, pred, before, after):
        return CaseResult("c", truth, pred, "h.csv", 0.05, before, after, 0.0, 0.0, 1.0, "", {}, {})

    res = [case("leakage", "leakage", 0.02, 0.01), case("leakage", "none", 0.02, 0.02),
           case("dead_time", "dead_time", 0.03, 0.01), case("none", "none", 0.01, 0.01),
           case("none", "sensor_lag", 0.01, 0.009)]
    s = summarise(res)
    assert s["confusion"]["leakage"]["none"] == 1 and s["confusion"]["none"]["sensor_lag"] == 1
    assert s["top1_accuracy"] == pytest.approx(2 / 3)
    assert s["false_alarm_rate"] == pytest.approx(0.5)
    assert s["heldout_improved_fraction"] == pytest.approx(2 / 3)
    assert s["median_heldout_before"] == pytest.approx(0.02)
    text = format_summary(s)
    assert "top-1 accuracy on effect cases: 66.7 %" in text and "false-alarm rate on none cases: 50.0 %" in text


def _run_cli(args, repo):
    return subprocess.run([sys.executable, "-m", "clutch_sim_ros", *args], capture_output=True, text=True,
                          env=_env(repo), cwd=repo)


def test_bad_inputs_give_one_line_and_exit_2(tmp_path, repo, capsys):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,current_cmd_A,p_clutch_Pa\n0.0,0.0,0\n0.001,abc,0\n")
    good = make_logs(load_config(), str(tmp_path), noise_Pa=1000.0)[:1]
    nop = tmp_path / "nopressure.csv"
    with open(nop, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["time_s", "current_cmd_A"])
        for k in range(30):
            w.writerow([k * 1e-3, 0.5])
    out_args = ["--json", str(tmp_path / "R.json"), "--save-model", str(tmp_path / "F.yaml")]
    cases = [
        (["diagnose", str(tmp_path / "missing.csv"), *out_args], "missing.csv"),
        (["diagnose", str(bad), *out_args], "bad.csv:3"),
        (["diagnose", str(nop), *out_args], "clutch-pressure"),
        (["diagnose", *good, *out_args, "--candidates", "warp_drive"], "warp_drive"),
        (["diagnose", *good, *out_args, "--jobs", "0"], "--jobs"),
        (["diagnose", *good, "--json", str(tmp_path / "nodir" / "R.json"), "--save-model", str(tmp_path / "F.yaml")], "nodir"),
        (["compare", str(bad)], "bad.csv:3"),
    ]
    r = _run_cli(cases[0][0], repo)  # the installed entry point, as a process
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "missing.csv" in r.stderr
    assert "Traceback" not in r.stderr
    for args, needle in cases:  # the same CLI in-process (no interpreter start-up per case)
        capsys.readouterr()
        rc = main(args)
        err = capsys.readouterr().err
        assert rc == 2, (args, err)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and needle in lines[0], (args, err)


def test_compare_reports_nrmse_per_phase_and_plots(tmp_path, repo):
    logs = make_logs(perturbed(load_config(), OFF_CENTRE), str(tmp_path), noise_Pa=1500.0)
    rep = tmp_path / "cmp"
    js = tmp_path / "cmp.json"
    r = _run_cli(["compare", *logs, "--report", str(rep), "--json", str(js)], repo)
    assert r.returncode == 0, r.stderr
    assert "per phase:" in r.stdout and "noise floor" in r.stdout
    data = json.load(open(js))
    assert len(data["logs"]) == 3
    step = data["logs"][0]
    assert {"fill", "stroke", "engagement", "hold", "release"} <= set(step["per_phase"])
    assert step["noise_floor_Pa"] == pytest.approx(1500.0, rel=0.25)
    # the nominal model is off the perturbed rig by more than the noise
    assert step["nrmse"] > step["noise_nrmse"]
    assert len([f for f in os.listdir(rep) if f.endswith(".png")]) == 3


def test_profile_start_undoes_what_the_base_calibration_absorbed(tmp_path):
    from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model
    from clutch_sim_ros.analysis.calibrate import calibrate, effect_fit_params, uncertain_fit_params
    from clutch_sim_ros.analysis.dataset import load_logs
    from clutch_sim_ros.analysis.diagnose import _grid, _profile_starts
    from clutch_sim_ros.analysis.metrics import nrmse

    cfg = load_config()
    truth = perturbed(cfg, OFF_CENTRE).with_effects({"dead_time": {"delay_s": 0.006}})
    logs = load_logs(make_logs(truth, str(tmp_path), noise_Pa=1000.0, seed=2), cfg.params.p_s_nominal)
    sim, unc, fit = BatchSimulator(cfg, logs), uncertain_fit_params(cfg), [0, 1]
    nominal = Model({p.name: getattr(cfg.params, p.name) for p in unc}, {})
    base = calibrate(sim, unc, nominal, fit, max_nfev=20)  # absorbs part of the delay into the fill timing
    models = [Model(dict(base.model.params), {"dead_time": g}) for g in _grid("dead_time", effect_fit_params("dead_time"))]
    screen = sim.run(models, fit)
    best_screened = min(sum(nrmse(logs[k].p_meas, s) ** 2 for k, s in zip(fit, sims)) for sims in screen)
    starts = _profile_starts(sim, unc, nominal, base, fit, logs, models, [("dead_time", 0)] * len(models), screen, 4)
    cost, start, zu = starts["dead_time"]
    assert cost < 0.5 * best_screened
    assert 0.003 < start["delay_s"] < 0.013 and zu.shape == base.z.shape


def test_candidates_beyond_polish_top_are_listed_as_screened(tmp_path):
    from clutch_sim_ros.analysis.dataset import load_logs
    from clutch_sim_ros.analysis.diagnose import DiagnoseOptions, diagnose

    cfg = load_config()
    truth = perturbed(cfg, OFF_CENTRE).with_effects({"dead_time": {"delay_s": 0.012}})
    logs = load_logs(make_logs(truth, str(tmp_path), noise_Pa=1500.0, seed=11), cfg.params.p_s_nominal)
    # (no nested pair among them: a nested simpler candidate is also fitted from the richer one's fit)
    d = diagnose(cfg, logs, DiagnoseOptions(candidates=["dead_time", "leakage", "entrained_air"], jobs=2,
                                            progress=False, polish_top=1, refine_top=1))
    assert [c.effect for c in d.ranking if not c.screened_only] == ["dead_time"]
    screened = [c for c in d.ranking if c.screened_only]
    assert len(screened) == 2 and all(np.isfinite(c.nrmse_fit) and c.params for c in screened)


def _cand(effect, val, bic, score):
    from clutch_sim_ros.analysis.diagnose import Candidate
    return Candidate(effect, {}, {}, 0.004, val, bic, bic, score, 7)


def test_nested_candidate_leads_unless_the_extra_freedom_is_strongly_evidenced():
    from clutch_sim_ros.analysis.diagnose import _prefer_nested
    # a sensor lag that fits no better than the dead time it nests (BIC only paying its extra parameter)
    ranking = [_cand("sensor_lag", 0.0040, -640.0, 0.0039), _cand("dead_time", 0.0042, -646.0, 0.0041),
               _cand("leakage", 0.0100, -20.0, 0.0100)]
    assert [c.effect for c in _prefer_nested(ranking)] == ["dead_time", "sensor_lag", "leakage"]
    # a sensor lag whose lag share is strongly evidenced keeps the lead
    strong = [_cand("sensor_lag", 0.0040, -760.0, 0.0039), _cand("dead_time", 0.0060, -600.0, 0.0061)]
    assert [c.effect for c in _prefer_nested(strong)] == ["sensor_lag", "dead_time"]
    # the rule only concerns declared nestings
    other = [_cand("leakage", 0.0040, -100.0, 0.0039), _cand("dead_time", 0.0041, -101.0, 0.0040)]
    assert _prefer_nested(other)[0].effect == "leakage"


def test_decision_accepts_small_heldout_gain_only_with_very_strong_insample_evidence():
    from clutch_sim_ros.analysis.diagnose import evidenced
    assert evidenced(0.30, -3.0)
    assert not evidenced(0.30, -1.0)          # held-out gain alone is not enough
    assert not evidenced(0.20, -5.0)          # small gain, ordinary evidence
    assert evidenced(0.20, -34.0)             # small gain confirming very strong evidence
    assert not evidenced(0.05, -134.0)        # the held-out log must still confirm it


@ON_THE_CASE
def test_report_lists_the_named_effects_with_confidence_intervals(dead_time_case):
    _, rep, *_ = dead_time_case
    assert rep["verdict"] == "explained"
    assert rep["effects"][0]["effect"] == rep["effect"] == "dead_time"
    first = rep["effects"][0]
    assert {"effect", "params", "uncertainty", "gain_heldout"} <= set(first)
    assert first["gain_heldout"] >= 0.25
    delay = first["uncertainty"]["delay_s"]
    lo, hi = delay["ci95"]
    assert 0.0 < lo < first["params"]["delay_s"] < hi      # distinguishable from no delay at all
    assert lo < 0.012 < hi and hi - lo < 0.005              # covers the concealed 12 ms, and is informative
    assert delay["se"] > 0
    assert rep["decision"]["strength_distinct_from_off"] is True
    assert rep["decision"]["strength_lr_off"] > 3.84                # the profile likelihood excludes it as well


def test_a_strength_is_distinct_when_its_wald_interval_or_else_its_profile_likelihood_excludes_off():
    """The Wald interval (the Jacobian's) decides where it is informative; where it reaches the off value, the
    profile-likelihood ratio at the off value (the refitted base) must exceed the chi-square(1) 95 % quantile.
    Seed 78 case_009's line (dBIC -501, 87 % of the held-out excess removed) had a Wald interval spanning its
    whole range: it is distinct by the profile likelihood; an absent effect is distinct by neither."""
    from clutch_sim_ros.analysis.policy import EvidencePolicy

    pol = EvidencePolicy()
    assert pol.strength_distinct(wald_reaches_off=False, lr_off=0.0)
    assert pol.strength_distinct(wald_reaches_off=True, lr_off=500.0)
    assert not pol.strength_distinct(wald_reaches_off=True, lr_off=3.0)     # within the chi-square(1) 95 % quantile
    assert not pol.strength_distinct(wald_reaches_off=True, lr_off=-1.0)    # the effect fits worse than the base


def test_an_absent_effect_is_not_distinguishable_from_zero(tmp_path):
    from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model
    from clutch_sim_ros.analysis.calibrate import calibrate, effect_fit_params, uncertain_fit_params, uncertainty
    from clutch_sim_ros.analysis.dataset import load_logs

    cfg = load_config()
    logs = load_logs(make_logs(perturbed(cfg, OFF_CENTRE), str(tmp_path), noise_Pa=1500.0, seed=3), cfg.params.p_s_nominal)
    sim, unc = BatchSimulator(cfg, logs), uncertain_fit_params(cfg)
    fps = effect_fit_params("leakage")
    nominal = Model({p.name: getattr(cfg.params, p.name) for p in unc}, {})
    base = calibrate(sim, unc, nominal, [0, 1, 2], max_nfev=30)        # as the diagnosis: the base first
    start = Model(dict(base.model.params), {"leakage": {"G_leak": 1e-14}})   # nested in the base, as step 6b
    z0 = np.concatenate([[fps[0].to_unit(1e-14)], base.z])
    res = calibrate(sim, fps + unc, start, [0, 1, 2], z0=z0, max_nfev=12)
    u = uncertainty(sim, res, [0, 1, 2], corr_length=3.0)
    assert u["leakage.G_leak"]["ci95_reaches_min"]           # the data cannot tell it from no leakage
    assert not u["k_a"]["ci95_reaches_min"] and not u["k_a"]["ci95_reaches_max"]  # a determined parameter


def test_a_base_parameter_beyond_its_range_is_flagged_with_evidence(tmp_path):
    from clutch_sim_ros.analysis.dataset import load_logs
    from clutch_sim_ros.analysis.diagnose import DiagnoseOptions, diagnose

    cfg = load_config()
    rig = perturbed(cfg, {**OFF_CENTRE, "F_0": 1.6})          # spring preload 6 % of its range beyond the max
    logs = load_logs(make_logs(rig, str(tmp_path), noise_Pa=1500.0, seed=8), cfg.params.p_s_nominal)
    d = diagnose(cfg, logs, DiagnoseOptions(candidates=["leakage"], jobs=2, progress=False, polish_top=1, max_effects=1))
    flag = next(f for f in d.flags if f["parameter"] == "F_0")
    assert flag["bound"] == "max" and flag["stage"] == "base calibration"
    assert flag["pushes_beyond_range"] and "beyond the stated range" in flag["evidence"]
    assert flag["ci95"] is not None


def _contract_checker(repo):
    import importlib.util

    path = os.path.join(repo, "..", "shared", "checks", "report_contract.py")
    if not os.path.isfile(path):
        pytest.skip(f"the shared contract checker is not at {os.path.abspath(path)}")
    spec = importlib.util.spec_from_file_location("report_contract", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@ON_THE_CASE
def test_open_world_fields_pass_the_contract_checker(dead_time_case, repo):
    logs, rep, *_ = dead_time_case
    checker = _contract_checker(repo)
    assert {"verdict", "effects", "flags", "effect", "ranking"} <= set(rep)
    assert checker.problems(rep, logs) == []
    wrong = dict(rep, verdict="none")                  # the checker does look at the added fields
    assert checker.problems(wrong, logs)


def test_a_small_gain_on_a_residual_that_still_stands_far_out_is_not_an_explanation():
    from clutch_sim_ros.analysis.diagnose import evidenced
    assert evidenced(0.20, -34.0, rest_sigma=1.2)       # a weak droop: what is left is near the noise
    assert not evidenced(0.11, -60.0, rest_sigma=23.0)  # the least bad entry on an out-of-catalogue residual
    assert evidenced(0.60, -60.0, rest_sigma=23.0)      # a clear gain still names the effect


def test_benchmark_figures_per_kind_and_the_table_script(tmp_path, repo):
    from clutch_sim_ros.analysis.discovery import CaseResult, per_kind, summarise

    def case(kind, truth, named, before=0.02, after=0.01, verdict=None, alikes=None, runtime=10.0, outside=(),
             flags=()):
        concealed = [] if truth == "none" else truth.split("+")
        pred = named[0] if named else (verdict or "none")
        return CaseResult("c", truth, pred, "h.csv", 0.05, before, after, 0.0, 0.0, runtime, "", {}, {}, kind=kind,
                          truth_effects=concealed, predicted_effects=named,
                          verdict=verdict or ("explained" if named else "none"), look_alikes=alikes,
                          truth_base_outside=list(outside), widened_flags=list(flags))

    res = [case("single", "leakage", ["leakage"]), case("single", "dead_time", ["sensor_lag"]),
           case("pair", "dead_time+leakage", ["leakage", "dead_time"]), case("pair", "dead_time+leakage", ["leakage"]),
           case("pair", "dead_time+leakage", ["dead_time", "leakage", "supply_sag"]),
           case("pair", "dead_time+sensor_lag", ["sensor_lag"], alikes=["dead_time"], runtime=150.0),
           case("out-of-catalogue", "sensor_resonance", [], verdict="unexplained"),
           case("out-of-catalogue", "sensor_resonance", ["line_dynamics"], after=0.03),
           case("effect-free", "none", []), case("effect-free", "none", [], verdict="unexplained"),
           case("single-wide-base", "leakage", ["leakage"], outside=["F_0", "c_v"], flags=["c_v"]),
           case("single-wide-base", "leakage", ["leakage", "dead_time"], outside=["F_0"], flags=["c_v"]),
           case("single-wide-base", "seal_friction", [], outside=["V_dead"])]
    k = per_kind(res)
    wide = k["single-wide-base"]  # top-1 as single; a flag counts only on a parameter the rig has beyond its range
    assert (wide["n"], wide["top1"], wide["wrong_names"], wide["beyond_flagged"]) == (3, 2, 1, 1)
    assert k["single"]["top1"] == 1 and k["pair"]["both_named"] == 2 and k["pair"]["at_least_one"] == 4
    assert k["pair"]["both_named_or_look_alike"] == 3  # the dead time as the sensor lag's look-alike
    assert k["pair"]["over_120_s"] == 1 and k["pair"]["max_runtime_s"] == 150.0
    assert k["single"]["wrong_names"] == 1 and k["pair"]["wrong_names"] == 1  # sensor_lag; the third, supply_sag
    assert k["out-of-catalogue"]["no_catalogue_name"] == 1 and k["out-of-catalogue"]["unexplained"] == 1
    assert k["effect-free"]["false_alarms"] == 1                      # an `unexplained` there is an alarm too
    assert k["out-of-catalogue"]["heldout_improved_when_named"] == (0, 1)
    assert summarise(res)["n_cases"] == 4                              # the confusion matrix: single + effect-free
    path = tmp_path / "results.json"
    path.write_text(json.dumps({"seed": 99, "results": [r.to_dict() for r in res]}))
    doc = tmp_path / "DOC.md"
    doc.write_text("a\n<!-- discovery-table -->\nold\n<!-- /discovery-table -->\nb\n")
    out = subprocess.run([sys.executable, os.path.join(repo, "bench", "discovery_table.py"), str(path), "--write",
                          str(doc)], capture_output=True, text=True, env=_env(repo))
    assert out.returncode == 0, out.stderr
    text = doc.read_text()
    assert "old" not in text and "| two effects: both named | 2/4 (50 %) | >= 80 % |" in text
    assert "| two effects: both named, or one as a look-alike the report gives (not the target) | 3/4 (75 %) | - |" in text
    assert "| two effects: named an effect the rig does not have | 1/4 (25 %) | - |" in text
    assert "| cases over 120 s (slowest) | 1 (150 s) | none |" in text
    assert "| single effect on a base beyond its ranges: top-1 | 2/3 (67 %) | >= 95 % (single's) |" in text
    assert text.startswith("a\n") and text.endswith("b\n")


def test_an_answer_removes_most_of_the_residual_or_leaves_it_near_the_noise():
    from clutch_sim_ros.analysis.policy import EvidencePolicy

    pol = EvidencePolicy()
    assert pol.explains_enough(0.6, 5.0)  # most of it removed, the rest still out: another effect may be missing
    assert pol.explains_enough(0.3, 1.5)  # a small share, but what is left is near the noise
    assert not pol.explains_enough(0.27, 8.2)  # a quarter removed, 8 sigmas left: the least bad entry
    assert not EvidencePolicy(min_total_gain=0.7).explains_enough(0.6, 5.0)


def test_a_none_below_the_naming_gate_says_which_candidate_came_closest():
    from clutch_sim_ros.analysis.diagnose import _below_naming_gate

    # fresh seed 85 case_030, a weak supply droop: the base stood 1.9 sigmas out, supply_sag removed 98 %
    below = {"noise_fit_nrmse": 0.0042, "base_excess_fit_nrmse": 0.0079, "best": "supply_sag", "gain": 0.98,
             "name_sigma": 2.0, "min_gain": 0.25, "stands_out_fit": False}
    hint = _below_naming_gate(below)
    assert "1.9 noise sigmas" in hint and "supply_sag came closest" in hint and "98 %" in hint
    assert _below_naming_gate({**below, "stands_out_fit": True}) == ""  # above the gate: not the reason
    assert _below_naming_gate({**below, "gain": 0.1}) == ""                     # a poor candidate is no hint
    assert _below_naming_gate({**below, "best": "none"}) == ""
    decisive = {"sigma": 1.0, "min_gain": 0.75, "max_delta_bic": -10.0}  # the first stage's decisive path, stated
    assert "or 1 with decisive evidence: >= 75 % removed, dBIC < -10" in _below_naming_gate(
        {**below, "gain": 0.6, "delta_bic": -40.0, "decisive_below_gate": decisive}
    )


def test_an_answer_that_leaves_an_unexplained_rest_says_it_is_partial():
    from types import SimpleNamespace

    from clutch_sim_ros.analysis.diagnose import _partial_answer, _rest_unexplained

    # fresh seed 86 case_003 (a deadband + line): air named, 91 % removed, 13 sigmas left, the next search
    # `unexplained`
    nxt = SimpleNamespace(
        decision={"base_excess_fit_nrmse": 0.0337, "noise_fit_nrmse": 0.0026},
        residual={"features": ["hysteresis", "lag"]},
        closest=[{"effect": "seal_friction", "rejected_because": ["dBIC +3.0 (needs < -2)"], "gain_heldout": 0.03}],
    )
    rest = _rest_unexplained(nxt, {"rest_sigma": 13.4, "total_gain": 0.91}, EvidencePolicy())
    assert rest["closest"] == [{"effect": "seal_friction", "gain_heldout": 0.03,
                                "rejected_because": ["dBIC +3.0 (needs < -2)"]}]
    assert 12.5 < rest["sigma_fit"] < 13.5
    text = _partial_answer({"rest_unexplained": rest})
    assert "partial" in text and "13.4 noise sigmas" in text and "hysteresis, lag" in text
    assert "closest: seal_friction removing 3 %" in text
    assert "beyond their stated ranges" not in text  # the stop searched the base beyond its ranges
    assert _partial_answer({}) == ""  # nothing left unexplained: no such sentence
    # a rest under the sigmas that start other orders: the stop skipped that search, and the answer says so
    nxt.decision["out_of_range"] = {"searched": False, "explains": False}
    small = _rest_unexplained(nxt, {"rest_sigma": 3.2, "total_gain": 0.9}, EvidencePolicy())
    assert small["out_of_range_searched"] is False
    assert "or base parameters beyond their stated ranges (not searched for a rest under 5 sigmas)" in (
        _partial_answer({"rest_unexplained": small})
    )


def test_a_stop_searches_the_base_beyond_its_ranges_only_where_its_verdict_decides():
    from types import SimpleNamespace

    from clutch_sim_ros.analysis.diagnose import _stop_verdict_decides

    def stage(excess, gain=0.0):
        return SimpleNamespace(decision={"base_excess_nrmse": excess, "noise_nrmse": 0.002, "gain": gain})

    policy = EvidencePolicy()
    first = stage(0.02, 0.9)  # 10 sigmas of excess; 90 % of its power removed: 3.2 sigmas left
    assert not _stop_verdict_decides([first], policy)  # under 5 sigmas: other orders are not tried
    assert _stop_verdict_decides([stage(0.04, 0.9)], policy)  # 6.3 sigmas left: the verdict decides other orders
    assert not _stop_verdict_decides([stage(0.04, 0.2)], policy)  # does not explain enough: the answer is stage 1's
    assert not _stop_verdict_decides([stage(0.04, 0.9), stage(0.0126, 0.6)], policy)  # the pair leaves 4 sigmas


@ON_THE_CASE
def test_a_named_dead_time_gives_the_sensor_latency_it_cannot_be_told_from(dead_time_case):
    _, rep, *_ = dead_time_case
    (dead,) = [e for e in rep["effects"] if e["effect"] == "dead_time"]
    (alike,) = dead["look_alikes"]
    assert alike["effect"] == "sensor_lag" and alike["params"]["lag_share"] == 0.0
    assert alike["params"]["latency_sensor_s"] == pytest.approx(dead["params"]["delay_s"], rel=1e-9)
    assert "cannot tell the command dead time (dead_time) from a pressure-sensor lag (sensor_lag" in rep["explanation"]
    assert "is the same model on these logs" not in rep["explanation"]  # said once, not twice


def test_an_unexplained_answer_is_searched_again_with_the_ranges_widened_only_where_the_base_beyond_them_helps():
    from types import SimpleNamespace

    from clutch_sim_ros.analysis.diagnose import _unexplained_beyond_ranges, _widened_config, _widened_values
    from clutch_sim_ros.core.params import load_config

    cfg, policy = load_config(), EvidencePolicy()

    def answer(verdict, before, widened, beyond=("C_d",), vetoed=False):
        oor = {"beyond": list(beyond), "sigmas_before": before, "sigmas_widened": widened}
        return SimpleNamespace(verdict=verdict, decision={"out_of_range": oor, "base_rival": {"vetoes": vetoed}})

    assert _unexplained_beyond_ranges(answer("unexplained", 8.7, 2.1), policy)  # a droop on a wide base (117_006)
    assert _unexplained_beyond_ranges(answer("unexplained", 6.5, 5.4), policy)  # 31 % of the excess power removed
    assert not _unexplained_beyond_ranges(answer("unexplained", 23.3, 22.6), policy)  # a resonance: 6 %, no search
    assert not _unexplained_beyond_ranges(answer("none", 8.7, 2.1), policy)  # nothing stands out
    assert not _unexplained_beyond_ranges(answer("unexplained", 18.0, 3.7, vetoed=True), policy)  # asked already
    assert not _unexplained_beyond_ranges(answer("unexplained", 8.7, 2.1, beyond=()), policy)
    assert not _unexplained_beyond_ranges(SimpleNamespace(verdict="unexplained", decision={}), policy)
    wide = _widened_config(cfg)
    for name, r in cfg.uncertain.items():  # one width beyond each end (a positive one above half its minimum)
        w = r.max - r.min
        assert wide.uncertain[name].max == pytest.approx(r.max + w)
        assert wide.uncertain[name].min == pytest.approx(max(r.min - w, 0.5 * r.min) if r.min > 0 else r.min - w)
    assert wide.params == cfg.params and cfg.uncertain["C_d"].max < wide.uncertain["C_d"].max  # the config kept
    found = {"values": {"C_d": 0.61, "F_seal_N": 40.0}}  # a later stage's rival holds an effect's value too
    assert _widened_values(SimpleNamespace(decision={"out_of_range": found}), cfg) == {"C_d": 0.61}
    assert _widened_values(SimpleNamespace(decision={"base_rival": found}), cfg) == {"C_d": 0.61}
    assert _widened_values(SimpleNamespace(decision={}), cfg) is None
