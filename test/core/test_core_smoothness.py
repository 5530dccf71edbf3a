"""The fast path is smooth in the parameters, so finite-difference calibration sees a usable gradient.

Newton tolerances, iteration counts and the pressure inversion must not put steps into p(theta): a forward
difference with a 1e-7 relative step agrees with one with 1e-5 (the calibration's least-squares relies on it).
"""
from __future__ import annotations

import numpy as np
import pytest

from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import step_profile


@pytest.fixture(scope="module")
def setup():
    cfg = load_config()
    t, i = step_profile(duration=0.6, t_off=0.4)
    inp = Inputs.make(t, i, 1e6)
    return cfg, inp, Plant(cfg).simulate(inp).p_clutch


@pytest.mark.parametrize("name", ["F_0", "C_d", "V_dead", "k_a", "k_pack"])
def test_finite_difference_sensitivity_is_step_independent(setup, name):
    cfg, inp, p0 = setup
    v = getattr(cfg.params, name)
    grads = {}
    for rel in (1e-7, 1e-5):
        p1 = Plant(cfg.with_params(**{name: v * (1 + rel)})).simulate(inp).p_clutch
        grads[rel] = (p1 - p0) / rel
    assert np.linalg.norm(grads[1e-5]) > 1e3  # the parameter matters
    err = np.linalg.norm(grads[1e-7] - grads[1e-5]) / np.linalg.norm(grads[1e-5])
    assert err < 0.02, f"{name}: FD sensitivity changes by {100 * err:.2f} % between steps 1e-7 and 1e-5"
