"""The AMT clutch actuator (seed 004) as the second plant: static law, friction hysteresis, Jacobian, the fast path
against the Radau reference, effects, YAML loading."""
from __future__ import annotations

import numpy as np
import pytest

from clutch_sim_ros.core import integrator as I
from clutch_sim_ros.core.effects import get_effect
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.core.reference import generic_reference
from clutch_sim_ros.errors import ConfigError
from clutch_sim_ros.plants.amt_actuator import AmtActuator, static_slope, static_threshold
from clutch_sim_ros.plants.amt_actuator import kernel as K

SUPPLY = 5.0e6


def _plant(**changes) -> Plant:
    cfg = load_config(plant="amt_actuator")
    return Plant(cfg.with_params(**changes) if changes else cfg)


def _frictionless() -> Plant:
    return _plant(F_s_pl=0.0, F_c_pl=0.0)


def _simulate(plant: Plant, profile: str, **kw):
    t, u = plant.model.profiles[profile](**kw)
    return t, u, plant.simulate(Inputs.of(t, **u))


def test_static_law_is_linear_above_the_threshold():
    """Steady states of the dynamic model (seed eqs. 3-5): p = 0 below i0, p = K (i - i0) above."""
    plant = _plant()
    currents = np.round(np.arange(0.2, 1.61, 0.05), 3)
    p = np.array([plant.steady_state({"current_cmd": i, "p_supply": SUPPLY})[K.IX_P] for i in currents])
    params = plant.config.params
    i0_pred = static_threshold(params)
    below = currents < i0_pred - 0.02
    assert np.all(np.abs(p[below]) < 1e3), p[below]           # vented: tank pressure below i0
    above = currents > i0_pred + 0.02
    slope, icpt = np.polyfit(currents[above], p[above], 1)
    fit = slope * currents[above] + icpt
    r2 = 1.0 - np.sum((p[above] - fit) ** 2) / np.sum((p[above] - p[above].mean()) ** 2)
    i0_fit = -icpt / slope
    print(f"static law: K = {slope / 1e5:.3f} bar/A, i0 = {i0_fit * 1e3:.1f} mA, R^2 = {r2:.6f} "
          f"(predicted K = {static_slope(params) / 1e5:.3f} bar/A without dL/dx, i0 = {i0_pred * 1e3:.1f} mA)")
    assert r2 > 0.999
    assert abs(i0_fit - 0.6) < 0.03                            # seed 004 §3: no pressure below ~600 mA
    # the slope is c / (A_0 + A_slider) plus the small reluctance term dL/dx i / (A_0 + A_slider)
    assert static_slope(params) < slope < 1.15 * static_slope(params)


def _up_down(t, i, p, levels):
    """Pressure on the way up and on the way down at each current level (the triangle's two crossings)."""
    k_top = int(np.argmax(i))
    up = np.interp(levels, i[:k_top], p[:k_top])
    down = np.interp(levels, i[k_top:][::-1], p[k_top:][::-1])
    return up, down


def test_friction_hysteresis_and_stick_slip():
    """A slow ramp up and down: friction opposes the plunger's motion (towards the supply edge while the pressure
    rises, towards the release edge while it falls), so the pressure lags the command on both branches: at equal
    current the way down lies above the way up. Quasi-static force balance: p_down - p_up = (F_fr,up - F_fr,down
    + k (x_up - x_down)) / A, A = A_0 + A_slider; the friction part lies between 0 and 2 F_s / A. Without friction
    the loop closes up to the overlap droop k (x_up - x_down) / A. In the engage hold the plunger sticks."""
    levels = np.linspace(0.75, 1.0, 26)    # below the piston's snap-back from the end stop (~1.1 A)
    plant = _plant()
    P = plant.config.params
    area = P["A_0"] + P["A_sl"]
    t, u, res = _simulate(plant, "ramp")
    i = u["current_cmd"]
    p_up, p_down = _up_down(t, i, res.p_cyl, levels)
    f_up, f_down = _up_down(t, i, res.F_friction, levels)
    t0, u0, free = _simulate(_frictionless(), "ramp")
    p0_up, p0_down = _up_down(t0, u0["current_cmd"], free.p_cyl, levels)
    gap = float(np.mean(p_down - p_up))
    gap0 = float(np.mean(p0_down - p0_up))
    friction_part = float(np.mean(f_up - f_down)) / area
    print(f"hysteresis p_down - p_up: {gap / 1e5:.3f} bar with friction ({friction_part / 1e5:.3f} bar from the "
          f"friction force), {gap0 / 1e5:.3f} bar without; 2 F_c/A = {2 * P['F_c_pl'] / area / 1e5:.2f}, "
          f"2 F_s/A = {2 * P['F_s_pl'] / area / 1e5:.2f} bar")
    assert 0.25 * 2 * P["F_c_pl"] / area < friction_part < 2 * P["F_s_pl"] / area
    assert gap - gap0 > 0.25 * 2 * P["F_c_pl"] / area
    assert gap < 2 * P["F_s_pl"] / area
    assert abs(gap0) < 0.25 * 2 * P["F_c_pl"] / area
    # stick: in the engage hold the plunger stands still while its presliding (bristle) friction builds up
    # towards the breakaway force; the accurate solution (Radau, and the fast path with its local-error test)
    # creeps at < 4 um/s with the friction at 0.05-0.08 N, below the Coulomb level. (The fixed 1 ms step without
    # the test let the friction run up to 0.19 N and froze the pressure: an artefact this test once asserted.)
    te, ue, eng = _simulate(plant, "engage")
    hold = (te > 1.12) & (te < 1.2)
    assert np.all(np.abs(eng.v_plunger[hold]) < 2e-5)     # 20 um/s: far below the 2 mm/s Stribeck velocity
    f_hold = np.abs(eng.F_friction[hold])
    assert f_hold[-1] > f_hold[0] and np.all(f_hold < P["F_s_pl"])
    # slip: the ramp down breaks it loose (the plunger moves again)
    assert np.max(np.abs(eng.v_plunger[(te > 1.2) & (te < 1.45)])) > 1e-4


def test_jacobian_matches_finite_differences():
    plant = _plant(dither_amp=0.05)
    aug = np.array([0.05, 1e-3, 1e-11])
    n = K.NX
    D = np.zeros(K.ND)
    ws = np.zeros(K.NWS)
    states = [
        np.array([0.9, 3e-6, 2e-4, 3e-7, 9.5e5, 1.0e6, 3.1e-3, 1e-3]),      # fill, plunger slightly open
        np.array([1.4, -8e-6, -1e-3, -6e-7, 3.8e6, 3.9e6, 7.5e-3, -2e-2]),  # releasing, past the peak
        np.array([1.45, 1e-6, 1e-5, 9e-7, 3.9e6, 3.9e6, 1.2005e-2, 0.0]),    # on the end stop, stuck
        np.array([0.0, -4.0e-4, 0.0, 0.0, 0.0, 0.0, -5e-6, 0.0]),            # at rest
    ]
    u = np.array([1.0, SUPPLY])
    f0 = np.zeros(I.MIN_STACK)
    J = np.zeros((I.MIN_STACK, I.MIN_STACK))
    fp = np.zeros_like(f0)
    fm = np.zeros_like(f0)
    Jd = np.zeros_like(J)
    steps = np.array([1e-8, 1e-10, 1e-7, 1e-11, 1.0, 1.0, 1e-10, 1e-7])
    for y in states:
        I.rhs_eval(plant.fns, plant.P, aug, 0.0123, y, u, f0, J, D, ws)
        for c in range(n):
            yp, ym = y.copy(), y.copy()
            yp[c] += steps[c]
            ym[c] -= steps[c]
            I.rhs_eval(plant.fns, plant.P, aug, 0.0123, yp, u, fp, Jd, D, ws)
            I.rhs_eval(plant.fns, plant.P, aug, 0.0123, ym, u, fm, Jd, D, ws)
            fd = (fp[:n] - fm[:n]) / (2 * steps[c])
            scale = np.abs(fd) + np.abs(J[:n, c]) + 1e-6 * (np.abs(f0[:n]) / abs(y[c] if y[c] else 1.0) + 1.0)
            assert np.all(np.abs(fd - J[:n, c]) <= 1e-4 * scale + 1e-9), (c, fd, J[:n, c])


def test_fast_path_matches_the_radau_reference_on_engage():
    """NRMSE (seed eq. 12) of the fast path against scipy Radau on the same equations <= 0.2 % (frictionless
    plunger: the stick-slip of the nominal plunger is path-sensitive, see docs/plants/amt_actuator.md)."""
    plant = _frictionless()
    t, u = plant.model.profiles["engage"]()
    inp = Inputs.of(t, **u)
    res = plant.simulate(inp)
    ref = generic_reference(plant, inp, rtol=1e-6)   # within 5e-7 NRMSE of rtol 1e-8 (bench/amt_speed.py)
    for name in ("p_cyl", "x_piston"):
        e = float(np.sqrt(np.mean(((ref[name] - res[name]) / np.ptp(ref[name])) ** 2)))
        print(f"{name}: NRMSE {100 * e:.4f} %")
        assert e <= 2e-3


def test_local_error_test_holds_the_stick_slip_engagement_to_the_reference():
    """With the plunger's stick-slip (the nominal plant) the fixed 1 ms step drifts from the reference in
    presliding; the plant's local-error test (solver.local_error_tol, on by default for this plant) refines the
    steps while the transient lasts and brings p_cyl within 0.2 % NRMSE of Radau (bench/amt_speed.py times it)."""
    import dataclasses

    cfg = load_config(plant="amt_actuator")
    assert cfg.solver.local_error_tol > 0  # the plant's own solver default
    t, u = AmtActuator.profiles["engage"]()
    inp = Inputs.of(t, **u)
    ref = generic_reference(Plant(cfg), inp, rtol=1e-6)
    fixed = Plant(dataclasses.replace(cfg, solver=dataclasses.replace(cfg.solver, local_error_tol=0.0)))
    errs = {}
    for name, plant in (("adaptive", Plant(cfg)), ("fixed", fixed)):
        y = plant.simulate(inp)["p_cyl"]
        errs[name] = float(np.sqrt(np.mean(((ref["p_cyl"] - y) / np.ptp(ref["p_cyl"])) ** 2)))
    print(errs)
    assert errs["adaptive"] <= 2e-3 < errs["fixed"]
    assert errs["fixed"] > 3 * errs["adaptive"]
    # the real-time stepper takes the same refined steps as the offline simulation
    plant = Plant(cfg)
    off = plant.simulate(inp)["p_cyl"]
    U = plant.input_matrix(inp)
    stp = plant.stepper(U[0])
    got = [stp.value("p_cyl")]
    for k in range(1, t.size):
        stp.step(U[k], float(t[k] - t[k - 1]))
        got.append(stp.value("p_cyl"))
    assert np.max(np.abs(np.array(got) - off)) <= 1e-6 * np.ptp(off)


def test_effects_apply_unchanged_and_move_the_trace_the_expected_way():
    model = AmtActuator()
    for eid in ("leakage", "dead_time", "sensor_lag", "coil_dynamics", "current_deadband", "spool_friction"):
        assert get_effect(eid).not_applicable(model) == "", eid
    cfg = load_config(plant="amt_actuator")
    t, u = model.profiles["engage"]()
    inp = Inputs.of(t, **u)
    base = Plant(cfg).simulate(inp)
    leak = Plant(cfg.with_effects({"leakage": {"G_leak": 2e-11}})).simulate(inp)
    hold = (t > 0.9) & (t < 1.2)
    # the valve must feed the leak: the regulated hold pressure sags, never rises
    assert np.mean(leak.p_cyl[hold]) < np.mean(base.p_cyl[hold])
    late = Plant(cfg.with_effects({"dead_time": {"delay_s": 0.02}})).simulate(inp)
    # the fill starts 20 ms later: the pressure rise at 0.1 s comes late
    k_base = int(np.argmax(base.p_cyl > 2e5))
    k_late = int(np.argmax(late.p_cyl > 2e5))
    assert 18 <= k_late - k_base <= 22


def test_yaml_with_plant_amt_actuator_loads(tmp_path):
    good = tmp_path / "amt.yaml"
    good.write_text("plant: amt_actuator\nsolver:\n  substeps: 1\n")
    cfg = load_config(str(good))
    assert cfg.plant_id == "amt_actuator"
    assert cfg.params["c_mag"] == AmtActuator.spec("c_mag").nominal
    assert "c_mag" in cfg.uncertain
    bad = tmp_path / "bad.yaml"
    bad.write_text("plant: amt_actuator\nparameters:\n  c_mag: 9.0\n")
    with pytest.raises(ConfigError, match="missing key 'parameters."):
        load_config(str(bad))
    full = {p.name: p.nominal for p in AmtActuator.params}
    full["k_a"] = 1.0
    bad.write_text("plant: amt_actuator\nparameters:\n" + "".join(f"  {k}: {v!r}\n" for k, v in full.items()))
    with pytest.raises(ConfigError, match="unknown key 'parameters.k_a'"):
        load_config(str(bad))


def test_phases_label_the_engagement():
    plant = _plant()
    t, u, res = _simulate(plant, "engage")
    lab = plant.model.label_phases(t, u, res.outputs, plant.config.params)
    names = [AmtActuator.phases[k] for k in lab]
    assert names[50] == "rest" and names[-1] == "rest"
    assert "fill" in names[100:200] and "engagement" in names[250:650] and "hold" in names[900:1200]
    assert "release" in names[1200:1700]
