"""The real-time Stepper and the offline simulate run the same kernel and give the same trajectory."""
from __future__ import annotations

import numpy as np

from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch import kernel as K
from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile


def test_stepper_matches_simulate_on_shift_profile():
    plant = Plant(load_config())
    t, i = shift_profile(duration=0.8)
    res = plant.simulate(Inputs.make(t, i, 1e6))
    stp = plant.stepper(float(i[0]), 1e6)
    p = [stp.p_clutch]
    x = [stp.output(K.OUT_X)]
    for k in range(1, t.size):
        stp.step(float(i[k]), 1e6, float(t[k] - t[k - 1]))
        p.append(stp.p_clutch)
        x.append(stp.output(K.OUT_X))
    np.testing.assert_allclose(p, res.p_clutch, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(x, res.x_spool, rtol=1e-9, atol=1e-15)
    assert abs(stp.t - t[-1]) < 1e-9


def test_stepper_picks_up_changed_parameters():
    """The kernel caches derived constants per parameter vector; a changed vector must not reuse them."""
    cfg = load_config()
    a = Plant(cfg)
    b = Plant(cfg.with_params(F_0=cfg.params.F_0 * 1.05))
    s = a.stepper(0.63, 1e6)
    for _ in range(50):
        s.step(0.63, 1e6, 1e-3)
    p_a = s.p_clutch
    # the same memory (its derived constants cached for a's vector) with b's parameters: must follow b
    s._mem.P[:] = b.P  # noqa: SLF001 - the stepper's parameter snapshot
    for _ in range(1500):
        s.step(0.63, 1e6, 1e-3)
    assert s.p_clutch < p_a - 0.1e5  # more preload -> lower pressure
    ref_b = b.stepper(0.63, 1e6)
    assert abs(ref_b.p_clutch - s.p_clutch) < 1.0


def test_substeps_converge_to_the_same_answer():
    """More sub-steps per sample change the result by far less than the accuracy target."""
    from dataclasses import replace

    cfg = load_config()
    t, i = shift_profile(duration=0.8)
    inp = Inputs.make(t, i, 1e6)
    p1 = Plant(cfg).simulate(inp).p_clutch
    p4 = Plant(replace(cfg, solver=replace(cfg.solver, substeps=4))).simulate(inp).p_clutch
    assert np.sqrt(np.mean(((p1 - p4) / np.ptp(p4)) ** 2)) < 5e-4
