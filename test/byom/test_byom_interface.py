"""The bring-your-own-model interface: parameters, both model forms, the effect kernels, the diagnosis
on synthetic rigs (a concealed effect is named; no effect -> 'none'; a registered rig-specific effect)."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clutch_sim_ros.byom import (BaseModel, Dataset, Effect, Param, SignalScale, catalogue, deadzone, diagnose, fit,
                                 play_operator, predict)
from clutch_sim_ros.byom.effects import _first_order, _second_order, _zoh_second_order
from clutch_sim_ros.errors import ConfigError, SimulationError


def first_order_ode() -> BaseModel:
    return BaseModel("first_order_ode",
                     [Param("K", 1.0, 0.1, 10.0, "1"), Param("tau", 0.5, 0.05, 5.0, "s", log_scale=True)],
                     rhs=lambda t, x, u, p: np.array([(p["K"] * u[0] - x[0]) / p["tau"]]),
                     output=lambda t, x, u, p: x[0], x0=[0.0], solver="rk4", substeps=2)


def first_order_exact(params, t, u):
    a = math.exp(-(t[1] - t[0]) / params["tau"])
    y = np.zeros_like(t)
    for k in range(1, t.size):
        y[k] = a * y[k - 1] + (1 - a) * params["K"] * u[k - 1]
    return y


def test_param_rejects_bad_bounds_and_names():
    with pytest.raises(ConfigError, match="min < max"):
        Param("K", 5.0, 0.0, 1.0)
    with pytest.raises(ConfigError, match="identifier"):
        Param("bad name", 0.0, -1.0, 1.0)
    with pytest.raises(ConfigError, match="log_scale"):
        Param("tau", 0.5, 0.0, 1.0, log_scale=True)
    p = Param("tau", 0.5, 0.01, 10.0, "s", log_scale=True)
    assert p.from_unit(p.to_unit(0.37)) == pytest.approx(0.37)


def test_model_needs_exactly_one_form():
    with pytest.raises(ConfigError, match="exactly one"):
        BaseModel("m", [Param("K", 1, 0, 2)])
    with pytest.raises(ConfigError, match="output="):
        BaseModel("m", [Param("K", 1, 0, 2)], rhs=lambda t, x, u, p: x)


@pytest.mark.parametrize("solver", ["rk4", "scipy"])
def test_ode_form_matches_the_exact_held_input_solution(solver):
    t = np.arange(0, 3, 0.05)
    u = np.where(t > 0.5, 1.0, 0.0) + 0.3 * np.sin(3 * t)
    m = first_order_ode()
    m.solver = solver
    got = m.simulate({"K": 2.0, "tau": 0.4}, t, u)
    exact = first_order_exact({"K": 2.0, "tau": 0.4}, t, u)
    assert np.max(np.abs(got - exact)) < (1e-4 if solver == "rk4" else 1e-5)


def test_simulate_reports_a_non_finite_output():
    m = BaseModel("blowup", [Param("K", 1, 0, 2)], simulate=lambda p, t, u: np.full(t.size, np.nan))
    with pytest.raises(SimulationError, match="non-finite"):
        m.simulate({"K": 1.0}, np.arange(5.0), np.ones(5))


def test_play_operator_and_deadzone_kernels():
    x = np.array([0.0, 1.0, 2.0, 1.5, 1.0, 0.0, 0.5])
    np.testing.assert_allclose(play_operator(x, 1.0), [0.0, 0.5, 1.5, 1.5, 1.5, 0.5, 0.5])
    np.testing.assert_allclose(play_operator(x, 0.0), x)
    np.testing.assert_allclose(deadzone(np.array([-2.0, -0.5, 0.0, 0.3, 2.0]), 0.5, 0.0), [-1.5, 0.0, 0.0, 0.0, 1.5])


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-5, 5, allow_nan=False), min_size=2, max_size=60), st.floats(0.0, 3.0))
def test_play_operator_stays_within_half_the_play_and_only_moves_when_pushed(xs, width):
    x = np.array(xs)
    y = play_operator(x, width)
    assert np.all(np.abs(y - x) <= width / 2 + 1e-12)
    moved = np.abs(np.diff(y)) > 1e-12
    assert np.all(np.isclose(np.abs(y[1:][moved] - x[1:][moved]), width / 2))  # moves only when dragged


def test_filters_have_unit_static_gain_and_match_scipy():
    from scipy.signal import cont2discrete

    for dt, wn, z in [(1.0, 0.28, 0.05), (0.02, 30.0, 1.0), (0.001, 500.0, 1.7)]:
        num, den, _ = cont2discrete(([wn * wn], [1, 2 * z * wn, wn * wn]), dt, method="zoh")
        b, a = _zoh_second_order(dt, wn, z)
        np.testing.assert_allclose(b, num.ravel()[1:], rtol=1e-6, atol=1e-12)
        np.testing.assert_allclose(a, den, rtol=1e-9)
    step = np.r_[np.zeros(10), np.ones(2000)]
    assert _second_order(step, 1.0, 0.3, 0.05)[-1] == pytest.approx(1.0, abs=1e-3)
    assert _second_order(step, 1.0, 0.3, 0.05).max() > 1.7  # lightly damped: ~85 % overshoot
    np.testing.assert_allclose(_first_order(step, 1.0, 1e-6), step, atol=1e-12)


def test_every_catalogue_effect_is_off_at_its_off_value():
    t = np.arange(0, 10, 0.01)
    u = np.clip(np.sin(t), 0, None) * 3
    scale = SignalScale.from_signals(t, u, y=u)
    off = {"dead_time": {"delay": 0.0}, "backlash": {"width": 0.0},
           "input_deadband": {"half_width": 0.0, "center": 0.0},
           "input_deadband_backlash": {"half_width": 0.0, "width": 0.0, "center": 0.0},
           "asymmetric_gain": {"ratio": 1.0}, "sensor_lag": {"tau": 1e-9}}
    for e in catalogue(scale):
        if e.id in off:
            np.testing.assert_allclose(e.apply(u, t, off[e.id]), u, atol=1e-9, err_msg=e.id)
        assert 1 <= len(e.bound_params) <= 3
        for p in e.bound_params:
            assert p.min <= p.value <= p.max


def _synthetic(truth_input=None, n=1500, seed=1, noise=0.005):
    """A first-order rig driven by a multi-level staircase; the truth's extra physics is applied in a
    form written here, not by the catalogue code."""
    rng = np.random.default_rng(seed)
    dt = 0.01
    t = np.arange(n) * dt
    levels = np.repeat(rng.uniform(-1, 1, n // 50), 50)
    u = levels[:n]
    drive = u if truth_input is None else truth_input(u)
    y = first_order_exact({"K": 2.0, "tau": 0.08}, t, drive) + noise * rng.standard_normal(n)
    k = np.arange(n)
    return Dataset(t, u, y, fit=k < n // 2, validate=k >= n // 2, name="synthetic")


def sim_first_order(p, t, u):
    return first_order_exact(p, t, u)


FIRST_ORDER = BaseModel("first_order", [Param("K", 1.0, 0.1, 10.0), Param("tau", 0.2, 0.011, 2.0, "s", log_scale=True)],
                        simulate=sim_first_order)


def _true_backlash(u, width=0.4):
    out, s = np.empty_like(u), u[0]
    for i, v in enumerate(u):
        s = min(max(s, v - width / 2), v + width / 2)
        out[i] = s
    return out


def test_diagnosis_names_a_concealed_backlash():
    data = _synthetic(_true_backlash)
    rep = diagnose(FIRST_ORDER, data, effects=["dead_time", "sensor_lag", "input_deadband", "backlash"], max_effects=1)
    assert rep.effect == "backlash", rep.table()
    assert rep.fitted_params["backlash"]["width"]["value"] == pytest.approx(0.4, rel=0.15)
    assert rep.rmse_after < 0.5 * rep.rmse_before
    d = json.loads(json.dumps(rep.to_dict()))
    assert d["effect"] == "backlash" and d["ranking"][0]["effect"] == "backlash"


def test_diagnosis_answers_none_without_missing_physics():
    data = _synthetic(None)
    rep = diagnose(FIRST_ORDER, data, effects=["dead_time", "input_deadband", "backlash", "line_dynamics"])
    assert rep.effect == "none", rep.table()
    assert rep.effects == [] and rep.rmse_after == rep.rmse_before
    assert "No candidate" in rep.explanation


def test_physics_in_no_catalogue_is_answered_unexplained_with_the_closest_entries():
    # the rig's output carries a 0.7 Hz oscillation that does not come from the input (a pump pulsation
    # on the sensor line, say): no input or output transform in the catalogue can produce it
    data = _synthetic(None)
    data.y = data.y + 0.3 * np.sin(2 * np.pi * 0.7 * data.t)
    rep = diagnose(FIRST_ORDER, data, effects=["dead_time", "sensor_lag", "input_deadband", "line_dynamics"])
    assert rep.verdict == "unexplained" and rep.effect == "unexplained", rep.table()
    assert rep.effects == [] and rep.named == []
    assert rep.closest and all(c["rejected_because"] for c in rep.closest)
    assert rep.windows, "the windows say where the base misses the record"
    assert "Unexplained" in rep.explanation
    d = json.loads(json.dumps(rep.to_dict()))
    assert d["verdict"] == "unexplained" and d["effects"] == []


def test_a_rig_specific_candidate_is_fitted_and_named():
    cubic = Effect("valve_cubic", "cubic valve characteristic", "input",
                   lambda x, t, v: x + v["c3"] * x ** 3, [Param("c3", 0.0, 0.0, 3.0, "1/u^2")],
                   "flow gain rises with opening")
    data = _synthetic(lambda u: u + 0.8 * u ** 3)
    rep = diagnose(FIRST_ORDER, data, effects=["dead_time", "backlash"], extra_effects=[cubic], max_effects=1)
    assert rep.effect == "valve_cubic", rep.table()
    assert rep.fitted_params["valve_cubic"]["c3"]["value"] == pytest.approx(0.8, rel=0.2)
    with pytest.raises(ConfigError, match="clashes"):
        catalogue(data.scale, extra=[Effect("backlash", "dup", "input", lambda x, t, v: x, [Param("w", 0, 0, 1)])])


def test_fit_and_predict_round_trip():
    data = _synthetic(None)
    res = fit(FIRST_ORDER, [], data)
    assert res.base_values["K"] == pytest.approx(2.0, rel=0.02)
    y = predict(FIRST_ORDER, [], res.base_values, [], data.t, data.u)
    np.testing.assert_allclose(y, res.y_sim)


def test_dataset_rejects_bad_input():
    t = np.arange(20.0)
    with pytest.raises(ConfigError, match="non-finite output at row 4"):
        Dataset(t, np.ones(20), np.r_[0, 0, 0, np.nan, np.zeros(16)], t < 10, t >= 10)
    with pytest.raises(ConfigError, match="uniformly"):
        Dataset(np.r_[t[:10], t[10:] * 1.5], np.ones(20), np.ones(20), t < 10, t >= 10)


def test_register_effect_adds_to_every_later_catalogue():
    from clutch_sim_ros.byom import register_effect, registered_ids
    from clutch_sim_ros.byom import effects as effects_module

    eff = Effect("rig_leak_test_only", "test leak", "output", lambda x, t, v: x * (1 - v["k"]),
                 [Param("k", 0.0, 0.0, 0.5, "-")])
    try:
        register_effect(eff)
        assert "rig_leak_test_only" in registered_ids()
        assert "rig_leak_test_only" in [e.id for e in catalogue(SignalScale(1.0, 10.0, -1.0, 1.0))]
        with pytest.raises(ConfigError, match="already registered"):
            register_effect(eff)
    finally:
        effects_module._REGISTRY.pop("rig_leak_test_only", None)
