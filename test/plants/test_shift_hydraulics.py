"""The shift_hydraulics plant (seed 002): line-pressure regulation, the solenoids' static duty curves, the
shift overlap, switched vs averaged PWM, the analytic Jacobian, and the fast path against tight Radau."""
from __future__ import annotations

import math

import numpy as np
import pytest

from clutch_sim_ros.core import integrator as I
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.core.reference import generic_reference
from clutch_sim_ros.plants.shift_hydraulics import kernel as K
from clutch_sim_ros.plants.shift_hydraulics.schedule import APPLICATION, gear_duties, shift_programme

RPM = math.pi / 30.0


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(load_config(plant="shift_hydraulics"))


def _u(plant: Plant, duties: dict[str, float], n_pump: float | None = None) -> dict[str, float]:
    u = {f"duty_{c}": d for c, d in duties.items()}
    if n_pump is not None:
        u["n_pump"] = n_pump
    return u


def _state(plant: Plant, name: str, y: np.ndarray) -> float:
    return float(y[[s.name for s in plant.model.states].index(name)])


def test_line_pressure_regulated_against_flow_demand(plant):
    """The regulator holds the line within the band its spring and exhaust-port geometry allow: from the crack
    point p0 = (F_ini + K x_ex1) / A up to p0 plus the spring force of the opening that passes the largest
    pump flow, (K + flow-force rate) h_max / A (eqs. 37, 48). 3rd gear (OD applied) adds the B chamber: 150 -> 90 psi."""
    P = plant.config.params
    rho = P["rho"]
    for gear, area in ((1, P["dA_C"] + P["dA_D"]), (3, P["dA_C"] + P["dA_D"] + P["dA_B"])):
        p0 = (P["F_rv_ini"] + P["K_rv"] * P["x_ex1"]) / area
        q_max = P["D_pump"] * 3000 * RPM
        h_max = q_max / (P["C_ex1"] * P["w_ex1"] * math.sqrt(2.0 * p0 / rho))
        k_flow = 2.0 * math.cos(P["theta_jet"]) * P["C_ex1"] * P["w_ex1"] * p0   # eq. 37 flow-force rate
        band = (P["K_rv"] + k_flow) * h_max / area   # port 1's flow force closes: it adds to the spring
        seen = []
        for n in (1200 * RPM, 2000 * RPM, 3000 * RPM):
            for demand in (1.0, 0.5):   # released solenoids exhausting, or half duty (continuous flow)
                # (OD stays released in 1st: a part-applied OD would switch the line to its 3rd-gear level)
                duties = {c: (0.0 if c in APPLICATION[gear] else 1.0 if c == "OD" else demand)
                          for c in K.CLUTCHES}
                y = plant.steady_state(_u(plant, duties, n))
                seen.append(_state(plant, "p_line", y))
        seen = np.array(seen)
        assert np.all(seen > p0 - 0.01 * p0), (gear, seen, p0)
        assert np.all(seen < p0 + band + 0.01 * p0), (gear, seen, p0, band)
        assert np.ptp(seen) > 0.0   # demand and pump speed do move it (the test can fail)


@pytest.mark.parametrize("clutch", K.CLUTCHES)
def test_static_duty_to_command_pressure(plant, clutch):
    """Normally open: duty 0 gives the line pressure, duty 1 exhausts; monotonic in between."""
    duties = np.linspace(0.0, 1.0, 11)
    pcmd, pcl, pline = [], [], []
    for d in duties:
        rest = {c: 1.0 for c in K.CLUTCHES}
        rest[clutch] = d
        y = plant.steady_state(_u(plant, rest))
        pcmd.append(_state(plant, f"p_cmd_{clutch}", y))
        pcl.append(_state(plant, f"p_clutch_{clutch}", y))
        pline.append(_state(plant, "p_line", y))
    pcmd, pcl, pline = map(np.array, (pcmd, pcl, pline))
    assert np.all(np.diff(pcmd) <= 1e-6 * pline[0]), pcmd
    assert np.all(np.diff(pcl) <= 1e-6 * pline[0]), pcl
    assert abs(pcmd[0] - pline[0]) < 0.01 * pline[0]
    assert abs(pcl[0] - pline[0]) < 0.01 * pline[0]
    assert pcmd[-1] < 0.01 * pline[-1] and pcl[-1] < 0.01 * pline[-1]
    assert 0.2 * pline[5] < pcl[5] < 0.8 * pline[5]   # a proportional range, not a switch


def _fill_and_release_times(plant, res, on, off, t_shift):
    P = plant.config.params
    t = res.t
    after = t >= t_shift
    filled = after & (res[f"x_clutch_{on}"] >= 0.95 * P[f"x_c_max_{on}"])
    released = after & (res[f"x_clutch_{off}"] < 0.95 * P[f"x_c_max_{off}"])
    return t[np.argmax(filled)], t[np.argmax(released)]


def test_shift_overlap_oncoming_fills_before_offgoing_releases(plant):
    t, u = plant.model.profiles["upshift_123"]()
    res = plant.simulate(Inputs.of(t, **u))
    for t_shift, (off, on) in ((2.5, ("LR", "2ND")), (6.0, ("2ND", "OD"))):
        t_fill, t_rel = _fill_and_release_times(plant, res, on, off, t_shift)
        assert t_shift < t_fill < t_rel < t_shift + 1.5, (off, on, t_fill, t_rel)
    # the programme ends in 3rd gear: UD and OD at line pressure, LR and 2ND exhausted
    end = {c: res[f"p_{c}"][-1] for c in K.CLUTCHES}
    assert end["UD"] > 0.97 * res.p_line[-1] and end["OD"] > 0.97 * res.p_line[-1]
    assert end["LR"] < 1e3 and end["2ND"] < 1e3


def test_scheduler_rejects_non_clutch_to_clutch_shift():
    from clutch_sim_ros.errors import ConfigError

    with pytest.raises(ConfigError, match="clutch-to-clutch"):
        shift_programme(np.linspace(0, 2, 201), 1, [(0.5, 4)])   # two clutches off, two on
    assert gear_duties(4) == {"LR": 1.0, "2ND": 0.0, "UD": 1.0, "OD": 0.0}


@pytest.mark.parametrize(
    "pwm_freq",
    [
        100.0,
        pytest.param(
            50.0,
            marks=pytest.mark.xfail(
                reason="the averaged model's limit (docs/plants/shift_hydraulics.md): at 50 Hz the switched command "
                "chamber swings 0.6-0.94 MPa within each period, so the cycle average of the orifice flows misses "
                "(clutch 0.73 vs 0.90 MPa at duty 0.35); the pulled-in share itself agrees (37.5 vs 37.7 %)",
                strict=True,
            ),
        ),
    ],
)
def test_switched_pwm_matches_averaged_plateaus(plant, pwm_freq):
    """Switched coil voltage (carrier resolved with sub-steps) vs the cycle-averaged model: the carrier-averaged
    clutch pressure of each duty plateau agrees within the averaged model's delay error — half a millisecond
    of pull-in/drop-out estimate, i.e. 0.5 ms x f_pwm of duty, times the static curve's local slope — where the
    averaging holds: the command chamber's ripple small against the line pressure (checked on the switched run).
    At 100 Hz it is; at the default 50 Hz it is not (xfail, strict: a better average would show here)."""
    plant = Plant(plant.config.with_params(pwm_freq=pwm_freq))
    P = plant.config.params
    t = np.arange(0, 3001) / 1000.0
    duty = np.where(t < 0.1, 1.0, np.where(t < 1.0, 0.35, np.where(t < 2.0, 0.55, 0.25)))
    u = {**_u(plant, {c: 1.0 for c in K.CLUTCHES}), "duty_2ND": duty}
    avg = plant.simulate(Inputs.of(t, **u))
    cfg = plant.config.with_params(pwm_switched=1.0)
    import dataclasses

    cfg = dataclasses.replace(cfg, solver=dataclasses.replace(cfg.solver, substeps=20))
    sw = Plant(cfg).simulate(Inputs.of(t, **u))
    period = int(round(1000.0 / P["pwm_freq"]))
    for a, d in ((1000, 0.35), (2000, 0.55), (3000, 0.25)):
        win = slice(a - 10 * period, a)          # the last 10 carrier periods of the plateau
        p_sw = float(np.mean(sw.p_2ND[win]))
        p_av = float(np.mean(avg.p_2ND[win]))
        lo = plant.steady_state({**_u(plant, {c: 1.0 for c in K.CLUTCHES}), "duty_2ND": d - 0.05})
        hi = plant.steady_state({**_u(plant, {c: 1.0 for c in K.CLUTCHES}), "duty_2ND": d + 0.05})
        slope = abs(_state(plant, "p_clutch_2ND", lo) - _state(plant, "p_clutch_2ND", hi)) / 0.1
        tol = slope * 0.5e-3 * P["pwm_freq"] + 0.01 * float(np.max(avg.p_line))
        assert abs(p_sw - p_av) < tol, (d, p_sw, p_av, tol)
        ripple = float(np.ptp(sw.p_cmd_2ND[win]))
        assert ripple > 0.0   # the switched model does switch
        assert ripple < 0.3 * float(np.max(avg.p_line)), (d, ripple)  # ... and the chamber averages it


# perturbations off the rest state by state kind (so flows, velocities and stop contacts are all exercised)
_SPREAD = np.array([{"phi": 2e-5, "x_sol": 1e-4, "v_sol": 0.1, "p_cmd": 1e5, "x_pcv": 3e-4, "v_pcv": 0.05,
                     "p_feed": 1e5, "p_clutch": 1e5, "x_clutch": 3e-4, "v_clutch": 0.01, "x_acc": 1e-3,
                     "v_acc": 0.01, "p_cmd_lag": 1e5, "p_line": 5e4, "x_rv": 2e-4, "v_rv": 0.01, "p_B": 5e4}[s.name.rsplit("_", 1)[0]
                    if s.name.rsplit("_", 1)[-1] in K.CLUTCHES else s.name] for s in __import__(
    "clutch_sim_ros.plants.shift_hydraulics", fromlist=["ShiftHydraulics"]).ShiftHydraulics.states])


@pytest.mark.parametrize("switched, share", [(0.0, None), (1.0, None), (0.0, 0.6)])
def test_analytic_jacobian_matches_finite_differences(plant, switched, share):
    """Both PWM modes, and the lag model with the solenoid model mixed in (effect solenoid_dynamics)."""
    cfg = plant.config.with_params(pwm_switched=switched)
    if share is not None:
        cfg = cfg.with_params(solenoid_model=0.0).with_effects({"solenoid_dynamics": {"sol_share": share}})
    pl = Plant(cfg)
    k = pl.kernel
    t, u = pl.model.profiles["upshift_123"]()
    U = pl.input_matrix(Inputs.of(t, **u))
    res_states = [(U[0], pl.steady_state(U[0]))]   # 1st gear at rest
    for kk in (2600, 2700, 6150):   # the inputs of the 1-2 fill, 1-2 ramp, 2-3 overlap, about the same state
        res_states.append((U[kk], res_states[0][1]))
    D = np.zeros(k.nd)
    ws = np.zeros(max(k.nws, 1))
    act = np.zeros(k.nx, dtype=np.int64)
    na = I.derive_eval(pl.fns, pl.P, pl.aug, D, ws, act)
    act = act[:na]
    isc = np.zeros(64)
    rng = np.random.default_rng(7)
    for uu, y0 in res_states:
        # perturb off the equilibrium so velocities and flows are non-zero
        y = y0 + rng.normal(size=y0.size) * _SPREAD
        f = np.zeros(64)
        J = np.zeros((64, 64))
        I.rhs_eval(pl.fns, pl.P, pl.aug, 0.013, y, uu, f, J, D, ws)
        I.rhs_eval(pl.fns, pl.P, pl.aug, 0.013, y, uu, f, J, D, ws)
        Ja = J[np.ix_(act, act)].copy()
        fd = np.zeros_like(Ja)
        for b, j in enumerate(act):
            h = 1e-4 * pl.model.states[j].atol
            yp = y.copy()
            ym = y.copy()
            yp[j] += h
            ym[j] -= h
            fp = np.zeros(64)
            fm = np.zeros(64)
            I.rhs_eval(pl.fns, pl.P, pl.aug, 0.013, yp, uu, fp, J, D, ws)
            I.rhs_eval(pl.fns, pl.P, pl.aug, 0.013, ym, uu, fm, J, D, ws)
            fd[:, b] = (fp[act] - fm[act]) / (2 * h)
        scale = np.abs(fd).max(axis=1, keepdims=True) + 1e-12
        err = np.abs(Ja - fd) / scale
        worst = np.unravel_index(np.argmax(err), err.shape)
        names = [pl.model.states[i].name for i in act]
        assert err.max() < 1e-3, (names[worst[0]], names[worst[1]], Ja[worst], fd[worst])


def test_fast_path_matches_tight_radau_on_upshift(plant):
    """NRMSE <= 0.5 % of each clutch's range over the 1-2 fill and overlap of upshift_123 (the fast path: one
    SDIRK2 step per 1 ms sample; the reference: scipy Radau on the same rhs and Jacobian). The window is short
    because each Radau rhs call costs milliseconds from Python; bench/shift_speed.py runs the whole profile."""
    t, u = plant.model.profiles["upshift_123"]()
    win = (t >= 2.45) & (t <= 2.9)
    inp = Inputs.of(t[win] - t[win][0], **{k: v[win] for k, v in u.items()})
    fast = plant.simulate(inp)
    ref = generic_reference(plant, inp, rtol=1e-6)
    for c in ("LR", "2ND", "UD"):
        rng = np.ptp(ref[f"p_{c}"]) or 1.0
        if c == "UD":
            rng = float(np.max(ref["p_line"]))
        nrmse = np.sqrt(np.mean((fast[f"p_{c}"] - ref[f"p_{c}"]) ** 2)) / rng
        assert nrmse <= 5e-3, (c, nrmse)


def test_jacobian_reuse_changes_the_pressures_within_the_newton_tolerance():
    """solver.jacobian_reuse (on in config/shift_hydraulics.yaml) only changes how Newton converges: the
    difference to a fresh Jacobian at every step stays within what Newton's stopping test allows (the update's
    RMS below newton_tol of the pressure scale, 500 Pa): RMS below that, the largest within 10 ppm of the
    range (measured 2026-12-17: 0.02-0.08 Pa RMS, 0.6-5.3 Pa at most)."""
    from dataclasses import replace

    from clutch_sim_ros.core.params import load_config
    from clutch_sim_ros.core.plant import Inputs, Plant

    cfg = load_config(plant="shift_hydraulics")
    assert cfg.solver.jacobian_reuse
    t, values = cfg.plant.profiles["upshift_123"](None, 1000.0)
    inputs = Inputs.of(t, **values)
    fresh = Plant(replace(cfg, solver=replace(cfg.solver, jacobian_reuse=False))).simulate(inputs)
    kept = Plant(cfg).simulate(inputs)
    newton_p = cfg.solver.newton_tol * 500.0  # Pa: the kernel's pressure scale (1 / _ISC_BLOCK's 2e-3)
    for name in ("p_LR", "p_2ND", "p_UD", "p_OD", "p_line"):
        d = kept[name] - fresh[name]
        assert np.sqrt(np.mean(d**2)) < newton_p, name
        assert np.max(np.abs(d)) < 1e-5 * np.ptp(kept["p_2ND"]), name
    assert np.ptp(kept["p_2ND"]) > 5e5  # the shift happened


def test_jacobian_reuse_must_be_a_boolean(tmp_path):
    import pytest

    from clutch_sim_ros.core.params import load_config
    from clutch_sim_ros.errors import ConfigError

    bad = tmp_path / "bad.yaml"
    bad.write_text("plant: shift_hydraulics\nsolver:\n  jacobian_reuse: 1\n")
    with pytest.raises(ConfigError, match="solver.jacobian_reuse must be true or false"):
        load_config(str(bad))
