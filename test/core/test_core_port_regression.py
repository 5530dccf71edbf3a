"""The wet clutch on the plant protocol reproduces the monolithic kernel it replaced (issue 12: <= 1 Pa).

test/data/preport_valve_clutch.npz was recorded on commit 41ab96e, before the port, by
test/data/make_preport_reference.py: the three standard profiles, nominal and with every catalogue effect at
its typical strength, and a 1 kHz stepper trace of the shift profile.
"""
from __future__ import annotations

import os

import numpy as np
import pytest

from clutch_sim_ros.core.effects import effect_ids, get_effect
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import make_profile

REF = np.load(os.path.join(os.path.dirname(__file__), "..", "data", "preport_valve_clutch.npz"))
SUPPLY = 1.0e6
TOL_PA = 1.0


@pytest.mark.parametrize("profile", ["step", "staircase", "shift"])
def test_nominal_outputs_match_the_pre_port_kernel(profile):
    t, cur = make_profile(profile)
    assert np.array_equal(t, REF[f"{profile}/t"]) and np.array_equal(cur, REF[f"{profile}/current_cmd"])
    res = Plant(load_config()).simulate(Inputs.make(t, cur, SUPPLY))
    for name in ("p_clutch", "p_reduced", "p_supply"):
        assert np.max(np.abs(res[name] - REF[f"{profile}/none/{name}"])) <= TOL_PA, name
    for name, tol in (("x_spool", 1e-9), ("x_piston", 1e-9), ("q_valve", 1e-9), ("current", 1e-9),
                      ("v_spool", 1e-6)):
        assert np.max(np.abs(res[name] - REF[f"{profile}/none/{name}"])) <= tol, name


@pytest.mark.parametrize("effect", [e for e in effect_ids() if not get_effect(e).not_applicable(load_config().plant)])
def test_every_effect_matches_the_pre_port_kernel(effect):
    cfg = load_config()
    for profile in ("step", "staircase", "shift"):
        t, cur = make_profile(profile)
        res = Plant(cfg, effects={effect: dict(get_effect(effect).typical)}).simulate(Inputs.make(t, cur, SUPPLY))
        assert np.max(np.abs(res.p_clutch - REF[f"{profile}/{effect}/p_clutch"])) <= TOL_PA, profile


def test_stepper_matches_the_pre_port_kernel():
    t, cur = make_profile("shift")
    stp = Plant(load_config()).stepper(float(cur[0]), SUPPLY)
    p = np.empty(t.size)
    p[0] = stp.p_clutch
    for k in range(1, t.size):
        stp.step(float(cur[k]), SUPPLY, float(t[k] - t[k - 1]))
        p[k] = stp.p_clutch
    assert np.max(np.abs(p - REF["stepper/shift/p_clutch"])) <= TOL_PA


@pytest.mark.parametrize("effect", [e for e in effect_ids()
                                    if get_effect(e).input_unit or get_effect(e).output_unit])
def test_stepper_applies_input_and_sensor_effects_as_offline(effect):
    """Dead time, lags and deadbands act in the real-time stepper exactly as in Plant.simulate."""
    cfg = load_config()
    t, cur = make_profile("shift")
    plant = Plant(cfg, effects={effect: dict(get_effect(effect).typical)})
    offline = plant.simulate(Inputs.make(t, cur, SUPPLY)).p_clutch
    nominal = Plant(cfg).simulate(Inputs.make(t, cur, SUPPLY)).p_clutch
    stp = plant.stepper(float(cur[0]), SUPPLY)
    live = [stp.p_clutch]
    for k in range(1, t.size):
        stp.step(float(cur[k]), SUPPLY, 1e-3)
        live.append(stp.p_clutch)
    assert np.max(np.abs(offline - nominal)) > 100.0  # the effect does something on this profile
    assert np.max(np.abs(np.array(live) - offline)) <= 1e-3
