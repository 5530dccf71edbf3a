"""The linearised model: tracks the nonlinear core for a small current step, and has seed 001's structure."""
from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from clutch_sim_ros.plants.valve_clutch import kernel as K
from clutch_sim_ros.plants.valve_clutch.linearize import PHASES, STATE_NAMES, linearize
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant

I0, PS = 0.63, 1.0e6


@pytest.fixture(scope="module")
def plant() -> Plant:
    return Plant(load_config())


@pytest.fixture(scope="module")
def lin(plant):
    return linearize(plant, I0, PS)


@pytest.mark.parametrize("di, phase", [(+0.005, "charging"), (-0.005, "discharging")])
def test_linear_model_tracks_nonlinear_step(plant, lin, di, phase):
    """+-5 mA around 630 mA: state-space step response vs Plant.simulate (deviations from the operating point)."""
    t = np.arange(0.0, 0.3005, 1e-3)
    cur = np.full(t.size, I0)
    cur[1:] += di
    res = plant.simulate(Inputs.make(t, cur, PS))
    dp_nl = res.p_clutch - res.p_clutch[0]
    y = lin.step_response(phase, t, np.array([di, 0.0]))
    dp_lin = y[:, 0]
    rng = np.ptp(dp_nl)
    assert rng > 5e3  # ~19 bar/A * 5 mA ~ 0.1 bar of response
    nrmse = np.sqrt(np.mean((dp_nl - dp_lin) ** 2)) / rng
    assert nrmse < 0.02, nrmse
    assert abs(dp_lin[-1] - dp_nl[-1]) < 0.02 * abs(dp_nl[-1])  # static gain
    # the operating point is the nonlinear steady state
    assert abs(lin.z0[5] - res.p_clutch[0]) < 1e-3
    assert abs(lin.z0[1] - res.x_spool[0]) < 1e-12


def _pattern(A: np.ndarray, z0: np.ndarray) -> np.ndarray:
    """Which entries matter: |A_ij| scaled by typical state magnitudes, relative to the row's largest."""
    scale = np.array([0.1, 1e-4, 1e-2, 1e5, 1e5, 1e5])  # A, m, m/s, Pa
    S = np.abs(A) * scale[None, :] / scale[:, None]
    return S > 1e-6 * S.max(axis=1, keepdims=True)


# seed 001 (Balau & Lazar 2010, eqs. 2-11): which states each derivative depends on
REQUIRED = {
    "i_f": {"i_f"},
    "x": {"v"},
    "v": {"i_f", "x", "v", "p_c", "p_d"},
    "p_c": {"v", "p_c", "p_r"},
    "p_d": {"v", "p_d", "p_r"},
    "p_r": {"x", "p_c", "p_d", "p_r"},
}
# allowed on top: the chamber volumes V_C - A_C x, V_D + A_D x make dp_c/dt, dp_d/dt depend weakly on x
ALLOWED_EXTRA = {"p_c": {"x"}, "p_d": {"x"}}


@pytest.mark.parametrize("phase", PHASES)
def test_structure_matches_seed_001(lin, phase):
    A, B = lin.A[phase], lin.B[phase]
    pat = _pattern(A, lin.z0)
    for r, row in enumerate(STATE_NAMES):
        deps = {STATE_NAMES[c] for c in range(6) if pat[r, c]}
        assert REQUIRED[row] <= deps, (row, deps)
        assert deps <= REQUIRED[row] | ALLOWED_EXTRA.get(row, set()), (row, deps)
    # inputs: the current command enters only the current filter, the supply only the clutch node
    assert np.count_nonzero(B[:, 0]) == 1 and B[0, 0] > 0
    assert np.count_nonzero(B[:, 1]) == 1 and B[5, 1] > 0
    # outputs p_clutch = p_r, x_spool = x, no feed-through
    np.testing.assert_array_equal(lin.C, [[0, 0, 0, 0, 0, 1], [0, 1, 0, 0, 0, 0]])
    assert not lin.D.any()
    assert np.all(lin.eigenvalues(phase).real < 0)


def test_charging_and_discharging_differ_in_metering(plant, lin):
    """Charging: the supply edge meters (dQ/dx from q_s) and p_s acts through the open edge; discharging:
    the tank edge meters and p_s acts only through the reference's edge leakage A_leak."""
    Ac, Ad = lin.A["charging"], lin.A["discharging"]
    diff = np.argwhere(~np.isclose(Ac, Ad, rtol=1e-12, atol=0))
    assert [tuple(d) for d in diff] == [(5, 1)]  # only dp_r/dt wrt x
    P = plant.P
    x0, pr0 = lin.z0[1], lin.z0[5]
    c_cl = K.clutch_compliance(P, plant.aug, pr0, 0.0)[0]
    _, _, dqs_da = K.orifice_flow(P, 1.0, PS - pr0)
    _, _, dqt_da = K.orifice_flow(P, 1.0, pr0)
    np.testing.assert_allclose(Ac[5, 1], P[K.W] * dqs_da / c_cl, rtol=1e-9)
    np.testing.assert_allclose(Ad[5, 1], P[K.W] * dqt_da / c_cl, rtol=1e-9)
    leak_only = K.orifice_flow(P, P[K.A_LEAK], PS - pr0)[1] / c_cl
    np.testing.assert_allclose(lin.B["discharging"][5, 1], leak_only, rtol=1e-12)
    # at 630 mA the spool sits just on the charging side: the open supply edge adds w x0 to the leakage
    assert x0 > 0
    np.testing.assert_allclose(lin.B["charging"][5, 1] / lin.B["discharging"][5, 1],
                               (P[K.W] * x0 + P[K.A_LEAK]) / P[K.A_LEAK], rtol=1e-12)


def test_modes_report_break_frequencies(lin):
    modes = lin.modes("charging")
    for m in modes:
        assert m["omega_rad_s"] > 0
        np.testing.assert_allclose(m["f_hz"], m["omega_rad_s"] / (2 * np.pi))
        assert m["tau_s"] > 0
    # fastest pole ~ the restrictor time constant V/(beta G) = 0.12 ms (plant reference §5 f)
    assert 0.1e-3 < min(m["tau_s"] for m in modes) < 0.15e-3


def test_cli_linearize_json_and_text():
    cmd = [sys.executable, "-m", "clutch_sim_ros", "linearize", "--current", "0.63", "--supply", "1e6"]
    proc = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["states"] == list(STATE_NAMES)
    assert np.array(data["A"]["charging"]).shape == (6, 6)
    assert np.array(data["B"]["discharging"]).shape == (6, 2)
    assert abs(data["operating_point"]["z0"]["p_r"] - 5.03e5) < 0.05e5
    text = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert text.returncode == 0
    for word in ("A =", "B =", "C =", "D =", "eigenvalues", "omega [rad/s]", "f [Hz]", "tau [ms]", "discharging"):
        assert word in text.stdout


@pytest.mark.parametrize("args", [["--current", "-1"], ["--current", "x"], ["--current", "0.63", "--supply", "-5"], []])
def test_cli_linearize_bad_arguments_exit_2_in_one_line(args):
    proc = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "linearize", *args], capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 2
    assert proc.stderr.strip() and "\n" not in proc.stderr.strip() and "Traceback" not in proc.stderr
