"""Seed 002's lesson end to end (examples/shift_lesson.py): bench logs of the 2ND clutch from the full model,
a base without the solenoid model; calibrated, the base misses the held-out 150 psi operating point; the
diagnosis names solenoid_dynamics, and the refit brings the discharge coefficients back to the physical
(seed 002 Table 3) values with the held-out error down."""
from __future__ import annotations

import importlib.util
import os

import numpy as np
import pytest

from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.shift_hydraulics.schedule import shift_programme

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _example():
    spec = importlib.util.spec_from_file_location("shift_lesson", os.path.join(REPO, "examples", "shift_lesson.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def lesson(tmp_path_factory):
    rep, summary = _example().run(str(tmp_path_factory.mktemp("lesson")), jobs=2)
    return rep, summary


def test_without_the_solenoid_the_calibrated_base_fails_on_the_held_out_operating_point(lesson):
    rep, _ = lesson
    les = rep["lesson"]
    per = {p["log"]: p for p in rep["per_log"]}
    held = les["held_out_log"]
    assert "150psi" in held and per[held]["role"] == "validation"
    # far outside the noise: the base does not hold at the other line pressure
    assert les["nrmse_heldout_base"] > 0.02 and les["nrmse_heldout_base"] > 10 * per[held]["noise_nrmse"]
    # nor on the fit logs: calibration within the physical ranges cannot absorb the missing dynamics
    fit_after = [les["base_calibrations"]["both"]["nrmse"][n] for n in per if n != held]
    assert min(fit_after) > 5 * max(per[n]["noise_nrmse"] for n in per)


def test_the_diagnosis_names_the_solenoid_dynamics_and_the_refit_is_physical(lesson):
    rep, summary = lesson
    les = rep["lesson"]
    assert rep["verdict"] == "explained" and [e["effect"] for e in rep["effects"]] == ["solenoid_dynamics"]
    share = rep["uncertainty"]["solenoid_dynamics.sol_share"]
    assert abs(share["value"] - 1.0) < 0.05 and not share["ci95_reaches_min"]  # the plant's solenoid model
    truth = load_config(plant="shift_hydraulics").params
    fitted = les["fitted"]
    assert fitted["Cd_inc_2ND"] == pytest.approx(truth.Cd_inc_2ND, abs=0.03)  # Table 3: 0.7, from a 0.61 start
    for name in ("Cd_inf_2ND", "Cd_exf_2ND"):
        assert fitted[name] == pytest.approx(0.61, abs=0.04), name  # Table 3: the theoretical 0.61
    assert les["nrmse_heldout_after"] < les["nrmse_heldout_base"] / 3.0
    assert "| Cd_inc_2ND |" in summary and "solenoid_dynamics" in summary


def test_the_lesson_report_meets_the_contract(lesson):
    rep, _ = lesson
    checker = os.path.join(REPO, "..", "shared", "checks", "report_contract.py")
    if not os.path.isfile(checker):
        pytest.skip("../shared/checks/report_contract.py is not next to this checkout")
    spec = importlib.util.spec_from_file_location("report_contract", checker)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.problems(rep, []) == []


def test_solenoid_share_spans_the_lag_model_and_the_solenoid_model():
    """sol_share 0 is the fixed-lag base exactly; 1 is the solenoid model (the lag state aside, integrated but
    unseen); the lag model's command pressure settles at (1 - duty) p_line."""
    full = load_config(plant="shift_hydraulics")
    base = full.with_params(solenoid_model=0.0)
    t = np.arange(1601) / 1000.0
    u = shift_programme(t, 3, [(0.6, 4)])
    ref = Plant(full).simulate(Inputs.of(t, **u))
    lag = Plant(base).simulate(Inputs.of(t, **u))
    off = Plant(base.with_effects({"solenoid_dynamics": {"sol_share": 0.0}})).simulate(Inputs.of(t, **u))
    on = Plant(base.with_effects({"solenoid_dynamics": {"sol_share": 1.0}})).simulate(Inputs.of(t, **u))
    assert np.array_equal(off["p_2ND"], lag["p_2ND"])
    assert np.max(np.abs(on["p_2ND"] - ref["p_2ND"])) < 50.0  # Pa (Newton's norm sees one more state)
    assert np.sqrt(np.mean((lag["p_2ND"] - ref["p_2ND"]) ** 2)) > 0.02 * np.ptp(ref["p_2ND"])
    k = t.size - 1  # 4th gear held: 2ND at duty 0, the command pressure at line pressure
    assert lag["p_cmd_2ND"][k] == pytest.approx(lag["p_line"][k], rel=1e-3)
    hold = np.flatnonzero((t > 0.5) & (t < 0.6))  # 3rd gear: 2ND released (duty 1): no command pressure
    assert np.all(np.abs(lag["p_cmd_2ND"][hold]) < 1e3)


def test_the_switched_first_attempt_runs_its_discharge_coefficients_to_the_bounds_and_fails_held_out(lesson):
    """Seed 002 Table 2 as it came about: the first attempt (command pressure switched with each pulse) tuned
    on the two 90 psi logs fits them better with a discharge coefficient at its bound, and does worse than
    untuned on the held-out 150 psi log."""
    rep, summary = lesson
    first = rep["lesson"]["switched_first_attempt"]
    held = rep["lesson"]["held_out_log"]
    assert any(f.startswith("Cd_") for f in first["flags"]), first["flags"]
    fit_logs = [n for n in first["nrmse"] if n != held]
    for n in fit_logs:
        assert first["nrmse"][n] < 0.7 * first["nrmse_nominal"][n], (n, first)
    assert first["nrmse"][held] > first["nrmse_nominal"][held], first
    assert first["nrmse"][held] > 1.5 * max(first["nrmse"][n] for n in fit_logs), first
    assert "switched first attempt" in summary


def test_the_seeds_first_attempt_switches_the_command_pressure_with_each_pulse():
    """solenoid_model = 0 with pwm_switched = 1: the command pressure is line pressure while the pulse is off
    (normally open valve) and zero while it is on, through tau_cmd_lag (seed 002: "fills ... instantaneously")."""
    import dataclasses

    from clutch_sim_ros.core.params import config_from_dict
    from clutch_sim_ros.errors import ConfigError

    d = load_config(plant="shift_hydraulics").to_dict()
    d["parameters"].update(solenoid_model=0.0, pwm_switched=1.0, tau_cmd_lag=5e-4)
    cfg = config_from_dict(d, "m.yaml")
    cfg = dataclasses.replace(cfg, solver=dataclasses.replace(cfg.solver, substeps=10))
    t = np.arange(0, 601) / 1000.0
    duty = {f"duty_{c}": np.ones_like(t) for c in ("LR", "2ND", "UD", "OD")}
    duty["duty_2ND"] = np.where(t < 0.1, 1.0, 0.4)
    res = Plant(cfg).simulate(Inputs.of(t, **duty))
    late = t > 0.4
    pl = float(np.mean(res.p_line[late]))
    cmd = res.p_cmd_2ND[late]
    assert np.max(cmd) > 0.9 * pl and np.min(cmd) < 0.1 * pl  # switched, not averaged
    # the share of samples near line pressure is the pulse-off share, 1 - duty
    assert np.mean(cmd > 0.5 * pl) == pytest.approx(0.6, abs=0.05)
    d["parameters"].update(solenoid_model=0.5, pwm_switched=0.0)
    with pytest.raises(ConfigError, match="solenoid_model must be 0"):
        config_from_dict(d, "m.yaml")
