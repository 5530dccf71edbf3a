"""current_deadband: the deadband with a play (hysteresis) — identity when off, up/down thresholds 2 h
apart, continuity, agreement with a plain reference implementation, and the effect on a staircase."""
from __future__ import annotations

import numpy as np
import pytest

from clutch_sim_ros.core.effects import get_effect
from clutch_sim_ros.core.effects.current_deadband import play_deadband
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import staircase_profile

BAR = 1e5
EFF = get_effect("current_deadband")


def _reference(u, db, h):
    """Textbook play operator (centred on the first sample), then a symmetric deadband; h capped at db."""
    h = min(h, db)
    z = u[0]
    out = []
    for x in u:
        z = min(max(z, x - h), x + h)
        out.append(np.sign(z) * max(abs(z) - db, 0.0))
    return np.array(out)


def _apply(u, db, h):
    return EFF.transform_input({"deadband_A": db, "hysteresis_half_A": h}, np.arange(u.size) * 1e-3, u)


def _thresholds(db, h):
    """Commands at which a slow ramp 0 -> 0.2 -> 0 A switches the driver on (going up) and off (going down)."""
    up = np.linspace(0.0, 0.2, 20001)
    u = np.concatenate([up, up[::-1]])
    y = _apply(u, db, h)
    on = u[np.argmax(y > 0.0)]
    down = np.nonzero(y[up.size:] > 0.0)[0][-1]
    off = u[up.size + down]
    return on, off


def test_off_values_return_the_input_itself():
    u = np.linspace(-0.3, 0.9, 500)
    assert _apply(u, 0.0, 0.0) is u
    assert _apply(u, 0.0, 0.01) is u          # no deadband: the play is capped at it, so off whatever h


def test_zero_hysteresis_is_the_plain_deadband():
    u = np.random.default_rng(0).uniform(-0.5, 0.9, 3000)
    db = 0.035
    assert np.allclose(_apply(u, db, 0.0), np.sign(u) * np.maximum(np.abs(u) - db, 0.0), atol=0.0)


@pytest.mark.parametrize("db, h", [(0.03, 0.0), (0.03, 0.005), (0.04, 0.01), (0.025, 0.003)])
def test_up_and_down_thresholds_are_2h_apart(db, h):
    on, off = _thresholds(db, h)
    step = 0.2 / 20000
    assert on == pytest.approx(db + h, abs=2 * step)
    assert off == pytest.approx(db - h, abs=2 * step)
    assert on - off == pytest.approx(2 * h, abs=2 * step)


def test_active_branches_are_shifted_by_plus_minus_h():
    db, h = 0.03, 0.007
    u = np.concatenate([np.linspace(0.0, 0.8, 801), np.linspace(0.8, 0.0, 801)])
    y = _apply(u, db, h)
    rising = (np.arange(u.size) < 801) & (u > db + h)
    falling = (np.arange(u.size) > 801) & (u < 0.8 - 2 * h) & (u > db - h)
    assert np.allclose(y[rising], u[rising] - db - h)
    assert np.allclose(y[falling], u[falling] - db + h)
    assert y[-1] == 0.0                       # back to zero at zero command


def test_matches_the_reference_on_a_random_command():
    rng = np.random.default_rng(1)
    u = np.cumsum(rng.normal(0.0, 0.01, 12000)) + 0.3
    for db, h in [(0.03, 0.007), (0.02, 0.05), (0.1, 0.03), (0.035, 0.0)]:
        assert np.allclose(_apply(u, db, h), _reference(u, db, h), rtol=0.0, atol=1e-15)


def test_output_is_continuous_in_the_command_and_the_parameters():
    rng = np.random.default_rng(2)
    u = np.cumsum(rng.normal(0.0, 0.01, 3000)) + 0.3
    y = _apply(u, 0.03, 0.007)
    assert np.max(np.abs(np.diff(y))) <= np.max(np.abs(np.diff(u))) + 1e-15     # 1-Lipschitz, no jumps
    eps = 1e-6
    for db, h in [(0.03 + eps, 0.007), (0.03, 0.007 + eps)]:
        assert np.max(np.abs(_apply(u, db, h) - y)) <= 2 * eps + 1e-15
    assert np.max(np.abs(_apply(u, eps, 0.007) - u)) <= 2 * eps + 1e-15    # toward the off value


def test_play_deadband_accepts_any_sequence():
    y = play_deadband([0.0, 0.1, 0.2, 0.1], 0.02, 0.01)
    assert np.allclose(y, [0.0, 0.07, 0.17, 0.09])


def test_staircase_holds_split_up_and_down_by_about_2h_times_slope():
    cfg = load_config()
    t, i = staircase_profile(duration=3.0)
    inp = Inputs.make(t, i, 1.0e6)
    dwell = (3.0 - 0.1) / 12

    def gap(p):  # same command 0.6 A reached going up (level 3) and going down (level 7)
        return p[int((0.1 + 8 * dwell) * 1000) - 5] - p[int((0.1 + 4 * dwell) * 1000) - 5]

    plain = Plant(cfg.with_effects({"current_deadband": {"deadband_A": 0.03}})).simulate(inp).p_clutch
    play = Plant(cfg.with_effects({"current_deadband": {"deadband_A": 0.03, "hysteresis_half_A": 0.008}}))
    split = gap(play.simulate(inp).p_clutch) - gap(plain)
    assert 0.15 * BAR < split < 0.5 * BAR     # 2 x 8 mA x ~19 bar/A ~ 0.3 bar
