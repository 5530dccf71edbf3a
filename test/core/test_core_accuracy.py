"""Fast path vs the tight Radau reference (rtol 1e-9) and the plant reference's §5 sanity targets.

The Radau runs are the slow part (~1-8x real time): profiles are kept at 1.5-2 s and every reference
solution is computed once per module.
"""
from __future__ import annotations

import numpy as np
import pytest

from clutch_sim_ros.plants.valve_clutch import kernel as K
from clutch_sim_ros.plants.valve_clutch.linearize import operating_point
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile, staircase_profile, step_profile
from clutch_sim_ros.core.reference import reference_simulate

SUPPLY = 1.0e6
BAR = 1.0e5
T_ON, T_OFF = 0.1, 1.0


def _nrmse(ref: np.ndarray, sim: np.ndarray) -> float:
    return float(np.sqrt(np.mean(((ref - sim) / np.ptp(ref)) ** 2)))


PROFILES = {
    "step": lambda: step_profile(duration=1.5, t_on=T_ON, t_off=T_OFF),
    "staircase": lambda: staircase_profile(duration=2.0),
    "shift": lambda: shift_profile(duration=1.5),
}


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(load_config())


@pytest.fixture(scope="module")
def runs(plant):
    """{profile: (inputs, fast SimResult, Radau 1e-9 solution)} computed once for the module."""
    out = {}
    for name, make in PROFILES.items():
        t, i = make()
        inp = Inputs.make(t, i, SUPPLY)
        out[name] = (inp, plant.simulate(inp), reference_simulate(plant, inp, rtol=1e-9))
    return out


@pytest.mark.parametrize("name", list(PROFILES))
def test_fast_path_within_0p2_percent_of_radau(runs, name):
    inp, fast, ref = runs[name]
    err = _nrmse(ref["p_clutch"], fast.p_clutch)
    assert err <= 2e-3, f"{name}: NRMSE {100 * err:.4f} % vs Radau rtol 1e-9"
    # the spool follows too (normalised by its own range)
    assert _nrmse(ref["x_spool"], fast.x_spool) <= 1e-2


@pytest.mark.parametrize("name", list(PROFILES))
def test_outputs_are_finite_and_start_in_steady_state(runs, name):
    inp, fast, ref = runs[name]
    for col, arr in fast.columns().items():
        assert np.all(np.isfinite(arr)), col
    # both start at the steady state of the first input (§3 initial condition): same pressure to < 0.01 Pa
    assert abs(fast.p_clutch[0] - ref["p_clutch"][0]) < 1e-2


def test_step_steady_pressure_and_spool_travel(runs):
    """§5 a/b: 630 mA at 10 bar settles at 4.5-5.5 bar; the spool stays within the +-1 mm stops."""
    inp, fast, _ = runs["step"]
    t = inp.t
    p_hold = fast.p_clutch[(t > T_OFF - 0.1) & (t < T_OFF)]
    assert 4.5 * BAR <= p_hold.mean() <= 5.5 * BAR
    assert np.ptp(p_hold) < 0.02 * BAR  # settled
    assert np.max(np.abs(fast.x_spool)) <= 1.0e-3 + 1e-6
    assert fast.x_spool.max() > 0.2e-3 and fast.x_spool.min() < -0.2e-3  # it does travel both ways


def test_step_shows_four_stages_and_t90(runs, plant):
    """§5 c: fill at ~0 bar, jump to p_pre, stroke plateau p_pre..p_con, rise to the final pressure."""
    inp, fast, _ = runs["step"]
    t, p = inp.t, fast.p_clutch
    p_pre, p_con = plant.config.params.p_pre, plant.config.params.p_con
    after = t >= T_ON
    ta, pa = t[after] - T_ON, p[after]
    p_end = p[(t > T_OFF - 0.05) & (t < T_OFF)].mean()
    # stage 1 (fill): pressure stays below 0.1 bar for 30..100 ms
    t_fill = ta[np.argmax(pa > 0.1 * BAR)]
    assert 0.03 <= t_fill <= 0.1, t_fill
    # stage 2 -> 3: the jump reaches the prestress pressure within a few ms of the end of fill
    t_pre = ta[np.argmax(pa > 0.9 * p_pre)]
    assert t_pre - t_fill < 0.01
    # stage 3 (stroke): a visible plateau between p_pre and p_con lasting >= 15 ms
    in_plateau = (pa > 0.95 * p_pre) & (pa < 1.02 * p_con) & (ta < 0.3)
    assert in_plateau.sum() * 1e-3 >= 0.015
    slope_plateau = np.median(np.gradient(pa[in_plateau], ta[in_plateau]))
    # stage 4 (plates compressed): rises to the end pressure, much steeper than the stroke plateau
    stage4 = (pa > 1.1 * p_con) & (pa < 0.8 * p_end) & (ta < 0.3)
    assert stage4.any()
    slope4 = np.median(np.gradient(pa, ta)[stage4])
    assert slope4 > 2.5 * slope_plateau > 0
    t90 = ta[np.argmax(pa > 0.9 * p_end)]
    assert 0.05 <= t90 <= 0.3, t90


def test_release_drops_below_0p2_bar_within_150_ms(runs):
    """§5 d: current -> 0 empties the clutch to < 0.2 bar within ~150 ms."""
    inp, fast, _ = runs["step"]
    t, p = inp.t, fast.p_clutch
    rel = t >= T_OFF
    t_rel = t[rel][np.argmax(p[rel] < 0.2 * BAR)] - T_OFF
    assert 0.0 < t_rel <= 0.15, t_rel
    assert p[-1] < 0.1 * BAR


def test_static_curve_threshold_and_slope(plant):
    """§5 e: p(i) is linear above a threshold ~0.36 A with a slope ~19.3 bar/A (0.35-0.75 A, 10 bar)."""
    cur = np.linspace(0.35, 0.75, 9)
    p = np.array([operating_point(plant, float(i), SUPPLY)[5] for i in cur])
    slope, icpt = np.polyfit(cur, p / BAR, 1)
    threshold = -icpt / slope
    r2 = 1 - np.sum((p / BAR - (slope * cur + icpt)) ** 2) / np.sum((p / BAR - np.mean(p / BAR)) ** 2)
    assert 16.0 <= slope <= 23.0, slope
    assert 0.32 <= threshold <= 0.40, threshold
    assert r2 > 0.97
    # saturates at the supply pressure for large currents
    assert operating_point(plant, 1.0, SUPPLY)[5] > 0.95 * SUPPLY


def test_fastest_time_constant_is_about_0p12_ms(plant):
    """§5 f: the stiffness that the fixed 1 ms step has to cope with (max |lambda| ~ 1/0.12 ms)."""
    from clutch_sim_ros.plants.valve_clutch.linearize import linearize

    lam = np.abs(linearize(plant, 0.63, SUPPLY).eigenvalues("charging")).max()
    assert 0.08e-3 <= 1.0 / lam <= 0.2e-3


def test_equilibrium_is_a_fixed_point_of_the_step(plant):
    """The steady state found by Newton does not drift when stepped at constant input."""
    stp = plant.stepper(0.63, SUPPLY)
    p0 = stp.p_clutch
    for _ in range(200):
        stp.step(0.63, SUPPLY, 1e-3)
    assert abs(stp.p_clutch - p0) < 1e-3
    assert abs(stp.output(K.OUT_X) - operating_point(plant, 0.63, SUPPLY)[1]) < 1e-12
