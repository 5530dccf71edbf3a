"""The candidate effect catalogue: contract, off = nominal, each effect changes the trace where its physics
says, YAML validation through load_config, and robustness over the whole parameter box."""
from __future__ import annotations

import importlib
import itertools
import os

import numpy as np
import pytest

from clutch_sim_ros.core.effects import EFFECTS, get_effect
from clutch_sim_ros.core.effects._discrete import delay, first_order_lag
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import staircase_profile, step_profile
from clutch_sim_ros.errors import ConfigError

REQUIRED = ("dead_time", "coil_dynamics", "spool_friction", "leakage", "supply_sag", "line_dynamics",
            "entrained_air", "current_deadband", "sensor_lag", "seal_friction")
BAR = 1e5


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def step_inputs():
    t, i = step_profile(duration=1.4)
    return Inputs.make(t, i, 1.0e6)


@pytest.fixture(scope="module")
def nominal(cfg, step_inputs):
    return Plant(cfg).simulate(step_inputs)


def _run(cfg, inputs, eid, values):
    return Plant(cfg.with_effects({eid: values})).simulate(inputs)


def _crossing(t, p, level):
    k = int(np.argmax(p >= level))
    assert p[k] >= level, f"trace never reaches {level / BAR} bar"
    return t[k - 1] + (level - p[k - 1]) / (p[k] - p[k - 1]) * (t[k] - t[k - 1])


def test_catalogue_has_required_ids_and_contract():
    for eid in REQUIRED + ("solenoid_dynamics",):  # the last for the shift plant (test/plants/test_shift_lesson.py)
        assert eid in EFFECTS, eid
    for eid in EFFECTS:
        eff = get_effect(eid)
        assert eff.id == eid
        assert 1 <= len(eff.params) <= 3
        names = [p.name for p in eff.params]
        assert len(set(names)) == len(names)
        for p in eff.params:
            assert p.min < p.max and p.min <= p.default <= p.max, (eid, p)
            assert p.unit and p.doc
            assert not (p.log_scale and p.min <= 0), (eid, p.name, "log-scale parameter needs min > 0")
        assert eff.params[0].default == 0.0 == eff.params[0].min, f"{eid}: strength parameter must be off at 0"
        assert set(eff.typical) == set(names)
        for p in eff.params:
            assert p.min <= eff.typical[p.name] <= p.max
        doc = importlib.import_module(EFFECTS[eid][0]).__doc__ or ""
        for word in ("Physics", "seed", "log", "Off value"):
            assert word in doc, f"{eid}: module docstring lacks '{word}'"
        assert eff.seed


@pytest.mark.parametrize("eid", REQUIRED)
def test_off_value_is_the_nominal_plant(cfg, step_inputs, nominal, eid):
    eff = get_effect(eid)
    off = _run(cfg, step_inputs, eid, eff.defaults())
    assert np.array_equal(off.p_clutch, nominal.p_clutch)
    # an explicit 0 for the strength parameter is off too, whatever the secondary parameters are
    vals = dict(eff.typical)
    vals[eff.params[0].name] = 0.0
    off2 = _run(cfg, step_inputs, eid, vals)
    assert np.array_equal(off2.p_clutch, nominal.p_clutch)


def test_dead_time_shifts_the_whole_response(cfg, step_inputs, nominal):
    t = step_inputs.t
    res = _run(cfg, step_inputs, "dead_time", {"delay_s": 0.012})
    for level in (1.0 * BAR, 3.0 * BAR):
        assert _crossing(t, res.p_clutch, level) - _crossing(t, nominal.p_clutch, level) == pytest.approx(0.012, abs=1.5e-3)
    assert abs(res.p_clutch[900] - nominal.p_clutch[900]) < 0.01 * BAR   # hold unchanged


def test_coil_dynamics_slows_edges_not_levels(cfg, step_inputs, nominal):
    t = step_inputs.t
    res = _run(cfg, step_inputs, "coil_dynamics", {"tau_coil_s": 0.01})
    assert _crossing(t, res.p_clutch, 3 * BAR) - _crossing(t, nominal.p_clutch, 3 * BAR) > 0.005
    assert abs(res.p_clutch[900] - nominal.p_clutch[900]) < 0.01 * BAR


def test_leakage_lowers_the_hold_pressure(cfg, step_inputs, nominal):
    res = _run(cfg, step_inputs, "leakage", {"G_leak": 1e-11})
    drop = nominal.p_clutch[900] - res.p_clutch[900]
    assert drop > 0.1 * BAR


def test_current_deadband_lowers_holds_by_slope_times_band(cfg, step_inputs, nominal):
    res = _run(cfg, step_inputs, "current_deadband", {"deadband_A": 0.03})
    drop = nominal.p_clutch[900] - res.p_clutch[900]
    assert 0.3 * BAR < drop < 1.0 * BAR    # ~19 bar/A x 30 mA


def test_sensor_lag_smooths_edges(cfg, step_inputs, nominal):
    res = _run(cfg, step_inputs, "sensor_lag", {"latency_sensor_s": 0.01, "lag_share": 1.0})
    slope = lambda p: np.max(np.abs(np.diff(p)))  # noqa: E731
    assert slope(res.p_clutch) < 0.7 * slope(nominal.p_clutch)
    assert abs(res.p_clutch[900] - nominal.p_clutch[900]) < 0.01 * BAR
    assert np.array_equal(res.p_clutch_true, nominal.p_clutch)   # the plant itself is untouched


def test_sensor_lag_is_a_lag_after_a_pure_delay(cfg, step_inputs, nominal):
    t = step_inputs.t
    late = _run(cfg, step_inputs, "sensor_lag", {"latency_sensor_s": 0.004, "lag_share": 0.0})
    # a pure measurement delay: the same trace, 4 ms later (sub-sample exact on this 1 ms grid)
    np.testing.assert_allclose(late.p_clutch[4:], nominal.p_clutch[:-4], rtol=0, atol=1e-6)
    both = _run(cfg, step_inputs, "sensor_lag", {"latency_sensor_s": 0.00525, "lag_share": 0.2})  # 1.05 ms lag, 4.2 ms delay
    late = _run(cfg, step_inputs, "sensor_lag", {"latency_sensor_s": 0.0042, "lag_share": 0.0})
    np.testing.assert_allclose(both.p_clutch, first_order_lag(t, late.p_clutch, 0.00105), rtol=0, atol=1e-6)
    assert _crossing(t, both.p_clutch, 3 * BAR) - _crossing(t, late.p_clutch, 3 * BAR) > 0.001


def test_entrained_air_slows_the_pressure_build_up(cfg, step_inputs, nominal):
    t = step_inputs.t
    res = _run(cfg, step_inputs, "entrained_air", {"V_air": 1e-6})
    assert _crossing(t, res.p_clutch, 3 * BAR) - _crossing(t, nominal.p_clutch, 3 * BAR) > 0.005
    assert abs(res.p_clutch[900] - nominal.p_clutch[900]) < 0.01 * BAR


def test_supply_sag_slows_the_fill_only(cfg, step_inputs, nominal):
    t = step_inputs.t
    res = _run(cfg, step_inputs, "supply_sag", {"R_sup": 5e9, "tau_sup_s": 0.05})
    assert _crossing(t, res.p_clutch, 3 * BAR) - _crossing(t, nominal.p_clutch, 3 * BAR) > 0.002
    assert abs(res.p_clutch[900] - nominal.p_clutch[900]) < 0.02 * BAR


def test_line_dynamics_changes_the_transient_not_the_hold(cfg, step_inputs, nominal):
    res = _run(cfg, step_inputs, "line_dynamics", {"I_line": 5e7, "R_line": 1e9, "C_valve": 5e-15})
    d = res.p_clutch - nominal.p_clutch
    assert np.max(np.abs(d[100:300])) > 0.3 * BAR
    assert abs(d[900]) < 0.01 * BAR


def test_seal_friction_raises_the_stroke_plateau(cfg, step_inputs, nominal):
    res = _run(cfg, step_inputs, "seal_friction", {"F_seal_N": 30.0})
    # the stroke starts at (F_r0 + F_seal)/A_p: during the nominal stroke plateau (1.3-1.7 bar, before
    # the release) the pressure is higher by about F_seal / A_p = 0.39 bar
    k = np.nonzero((nominal.p_clutch > 1.3 * BAR) & (nominal.p_clutch < 1.7 * BAR) & (step_inputs.t < 0.5))[0]
    assert k.size >= 5
    assert 0.2 * BAR < np.median(res.p_clutch[k] - nominal.p_clutch[k]) < 0.5 * BAR
    assert abs(res.p_clutch[900] - nominal.p_clutch[900]) < 0.01 * BAR


def test_spool_friction_opens_a_hysteresis_on_the_staircase(cfg):
    t, i = staircase_profile(duration=3.0)
    inp = Inputs.make(t, i, 1.0e6)
    dwell = (3.0 - 0.1) / 12

    def hyst(p):  # same command 0.6 A reached going up (level 3) and going down (level 7)
        up = p[int((0.1 + 4 * dwell) * 1000) - 5]
        down = p[int((0.1 + 8 * dwell) * 1000) - 5]
        return down - up

    h0 = hyst(Plant(cfg).simulate(inp).p_clutch)
    h1 = hyst(_run(cfg, inp, "spool_friction", {"F_coulomb_N": 0.3, "v_eps_mps": 1e-4}).p_clutch)
    assert abs(h1) > abs(h0) + 0.1 * BAR


@pytest.mark.parametrize("eid", REQUIRED)
def test_every_corner_of_the_parameter_box_simulates(cfg, eid):
    t, i = step_profile(duration=1.3)
    inp = Inputs.make(t, i, 1.0e6)
    eff = get_effect(eid)
    for corner in itertools.product(*[(p.min, p.max) for p in eff.params]):
        res = _run(cfg, inp, eid, dict(zip([p.name for p in eff.params], corner)))
        assert np.all(np.isfinite(res.p_clutch))


def _yaml_with_effects(tmp_path, text: str) -> str:
    base = open(load_config().source, encoding="utf-8").read()
    path = os.path.join(tmp_path, "model.yaml")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(base.replace("effects: {}", text))
    return path


def test_yaml_effects_section_validates(tmp_path):
    ok = load_config(_yaml_with_effects(tmp_path, "effects:\n  leakage: {G_leak: 1.0e-11}\n  dead_time: {delay_s: 0.01}"))
    assert ok.effects == {"leakage": {"G_leak": 1e-11}, "dead_time": {"delay_s": 0.01}}
    with pytest.raises(ConfigError, match="effects.valve_wobble"):
        load_config(_yaml_with_effects(tmp_path, "effects:\n  valve_wobble: {a: 1}"))
    with pytest.raises(ConfigError, match=r"effects\.leakage\.G_lake"):
        load_config(_yaml_with_effects(tmp_path, "effects:\n  leakage: {G_lake: 1.0e-11}"))
    with pytest.raises(ConfigError, match=r"effects\.dead_time\.delay_s = 0.5 lies outside"):
        load_config(_yaml_with_effects(tmp_path, "effects:\n  dead_time: {delay_s: 0.5}"))
    with pytest.raises(ConfigError, match=r"effects\.seal_friction\.F_seal_N"):
        load_config(_yaml_with_effects(tmp_path, "effects:\n  seal_friction: {F_seal_N: -1.0}"))


def test_lag_discretisation_is_exact_for_a_ramp():
    t = np.arange(0, 0.2, 1e-3)
    u = np.where(t < 0.05, 0.0, t - 0.05)       # piecewise linear: kink on a sample
    tau = 0.007
    y = first_order_lag(t, u, tau)
    s = np.maximum(t - 0.05, 0.0)
    exact = s - tau * (1.0 - np.exp(-s / tau))   # ramp response of the lag
    assert np.max(np.abs(y - exact)) < 1e-12
    assert first_order_lag(t, u, 0.0) is u


def test_delay_interpolates_sub_sample_shifts_exactly():
    t = np.arange(0, 0.1, 1e-3)
    u = 2.0 * t + 1.0
    d = delay(t, u, 0.0034)
    assert np.allclose(d[10:], 2.0 * (t[10:] - 0.0034) + 1.0, atol=1e-12)
    assert d[0] == u[0]


def test_dead_time_response_is_smooth_in_the_delay(cfg, step_inputs):
    # the fill end is faster than the sampling; a sub-sample delay of the command alone would move it
    # across a sample instant in one jump. Whole samples on the command + the rest interpolated on the
    # pressure keep every sample a continuous function of the delay (the fit's cost has no staircase).
    a, half, full = (_run(cfg, step_inputs, "dead_time", {"delay_s": d}).p_clutch for d in (0.00945, 0.0095, 0.00955))
    step_full, step_half = np.max(np.abs(full - a)), np.max(np.abs(half - a))
    assert step_full < 0.05 * float(np.ptp(a))
    assert step_half == pytest.approx(step_full / 2, rel=0.1)   # first order in the delay, no jump
    whole = _run(cfg, step_inputs, "dead_time", {"delay_s": 0.009})
    np.testing.assert_allclose(whole.p_clutch[9:], Plant(cfg).simulate(step_inputs).p_clutch[:-9], rtol=0, atol=1e-6)


@pytest.mark.parametrize(
    "eid, values",
    [
        ("dead_time", {"delay_s": 0.0063}),  # a sub-sample part too
        ("sensor_lag", {"latency_sensor_s": 0.009, "lag_share": 0.3}),
    ],
)
def test_a_look_alike_leaves_the_same_log(cfg, step_inputs, eid, values):
    """Effect.look_alikes: the look-alike in place of the effect (or of its part) gives the same pressure log;
    the report's "these logs cannot tell ... apart" rests on that."""
    eff = get_effect(eid)
    alikes = eff.look_alikes(values, {"lag_share": {"ci95_reaches_max": False}})
    assert alikes, eid
    ref = _run(cfg, step_inputs, eid, values).p_clutch
    for other, (vals, why) in alikes.items():
        assert "tell them apart" in why
        if eid == "sensor_lag":  # the transport part is the dead time; the lag part stays a sensor lag
            tau, _ = eff.split(values)
            swapped = {other: vals, eid: {"latency_sensor_s": tau, "lag_share": 1.0}}
        else:
            swapped = {other: vals}
        alt = Plant(cfg.with_effects(swapped)).simulate(step_inputs).p_clutch
        np.testing.assert_allclose(alt, ref, rtol=0, atol=2.0)  # Pa, of a 10 bar step
        # and a look-alike of another size does not: the check can fail
        off = {k: {n: 0.6 * v if n != "lag_share" else v for n, v in d.items()} for k, d in swapped.items()}
        worse = Plant(cfg.with_effects(off)).simulate(step_inputs).p_clutch
        assert np.max(np.abs(worse - ref)) > 0.1 * BAR


def test_a_transport_part_the_fit_cannot_tell_from_zero_has_no_look_alike():
    lag = get_effect("sensor_lag")
    vals = {"latency_sensor_s": 0.009, "lag_share": 0.9}
    assert lag.look_alikes(vals, {"lag_share": {"ci95_reaches_max": True}}) == {}
    assert lag.look_alikes(vals, {}) == {}  # no interval: not offered
    assert lag.look_alikes({"latency_sensor_s": 0.009, "lag_share": 1.0}, {"lag_share": {"ci95_reaches_max": False}}) == {}
    assert set(lag.look_alikes(vals, {"lag_share": {"ci95_reaches_max": False}})) == {"dead_time"}
    assert all(get_effect(e).look_alikes(get_effect(e).defaults(), {}) == {} for e in REQUIRED
               if e not in ("dead_time", "sensor_lag"))
