"""Kernel building blocks: V(p) inversion round trip and analytic Jacobians against finite differences."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clutch_sim_ros.plants.valve_clutch import kernel as K
from clutch_sim_ros.core.params import load_config

P = load_config().params.to_array()


def _aug(air: float = 0.0, seal: float = 0.0) -> np.ndarray:
    aug = np.zeros(K.NAUG)
    aug[K.AUG_V_AIR] = air
    aug[K.AUG_F_SEAL] = seal
    aug[K.AUG_TAU_SEAL] = 5e-3 if seal > 0 else 0.0
    return aug


@settings(max_examples=200, deadline=None)
@given(p=st.floats(-2e4, 3e6), guess=st.floats(-1e4, 2e6), air=st.sampled_from([0.0, 2e-7]),
       s=st.floats(-1.0, 1.0), seal=st.sampled_from([0.0, 10.0]))
def test_pressure_inversion_round_trip(p, guess, air, s, seal):
    aug = _aug(air, seal)
    vol = K.clutch_volume(P, aug, p, s)
    p_back = K.clutch_pressure(P, aug, vol, s, guess)
    assert abs(p_back - p) <= 1e-6 * (1.0 + abs(p)) + 1e-3
    c, dc, _ = K.clutch_compliance(P, aug, p, s)
    assert c > 0
    h = 1e-3 * (1.0 + abs(p)) * 1e-3
    fd = (K.clutch_volume(P, aug, p + h, s) - K.clutch_volume(P, aug, p - h, s)) / (2 * h)
    assert abs(fd - c) <= 1e-5 * c + 1e-18


@pytest.mark.parametrize("u, z", [
    (0.63, [0.62, 2e-5, 1e-3, 4.9e5, 5.0e5, 5.02e5]),     # charging side, near the operating point
    (0.0, [0.1, -3e-4, -2e-3, 3e3, 2.5e3, 2.2e3]),        # discharging, stage 1
    (0.9, [0.9, 1.05e-3, 0.01, 1.5e5, 1.6e5, 1.45e5]),    # on the charging stop, stroke stage
])
def test_pressure_form_jacobian_matches_finite_differences(u, z):
    z = np.array(z)
    f0, J = np.zeros(6), np.zeros((6, 6))
    K.rhs_pressure_form(P, np.zeros(K.NAUG), z, u, 1e6, f0, J)
    scale = np.array([1e-3, 1e-7, 1e-4, 1.0, 1.0, 1.0])
    row_tol = 1e-6 * np.abs(J * scale[None, :]).max(axis=1)  # per row, in units of f per perturbation
    for k in range(6):
        zp, zm = z.copy(), z.copy()
        zp[k] += scale[k]
        zm[k] -= scale[k]
        fp, fm, Jd = np.zeros(6), np.zeros(6), np.zeros((6, 6))
        K.rhs_pressure_form(P, np.zeros(K.NAUG), zp, u, 1e6, fp, Jd)
        K.rhs_pressure_form(P, np.zeros(K.NAUG), zm, u, 1e6, fm, Jd)
        fd = (fp - fm) / (2 * scale[k])
        err = np.abs(J[:, k] - fd) * scale[k]
        assert np.all(err <= 2e-4 * np.abs(J[:, k]) * scale[k] + row_tol), (k, J[:, k], fd)


def test_full_jacobian_with_hooks_matches_finite_differences():
    """The volume-state Jacobian the integrator factorises, with every in-loop hook switched on."""
    aug = np.zeros(K.NAUG)
    aug[[K.AUG_F_COULOMB, K.AUG_G_LEAK, K.AUG_R_SUP, K.AUG_TAU_SUP, K.AUG_I_LINE, K.AUG_R_LINE, K.AUG_C_VALVE,
         K.AUG_V_AIR, K.AUG_F_SEAL, K.AUG_TAU_SEAL]] = [0.05, 1e-13, 1e10, 2e-3, 5e8, 3e9, 1e-13, 2e-7, 10.0, 5e-3]
    y = np.array([0.6, 2e-5, 1e-3, 4.9e5, 5.0e5, 0.0, 5.05e5, 1e-6, 9.9e5, 0.3])
    pr0 = 5.0e5
    y[K.IX_VOL] = K.clutch_volume(P, aug, pr0, y[K.IX_S])
    f, J = np.zeros(K.NX), np.zeros((K.NX, K.NX))

    def rhs(yy):
        pr = K.clutch_pressure(P, aug, yy[K.IX_VOL], yy[K.IX_S], pr0)
        ff, JJ = np.zeros(K.NX), np.zeros((K.NX, K.NX))
        K.rhs_jac(P, aug, yy, pr, 0.63, 1e6, ff, JJ, False, 0)
        return ff

    K.rhs_jac(P, aug, y, K.clutch_pressure(P, aug, y[K.IX_VOL], y[K.IX_S], pr0), 0.63, 1e6, f, J, True, 0)
    c = K.clutch_compliance(P, aug, pr0, y[K.IX_S])[0]
    scale = np.array([1e-4, 1e-8, 1e-6, 1.0, 1.0, c * 1.0, 1.0, 1e-9, 1.0, 1e-4])
    row_tol = 1e-5 * np.abs(J * scale[None, :]).max(axis=1)
    for k in range(K.NX):
        yp, ym = y.copy(), y.copy()
        yp[k] += scale[k]
        ym[k] -= scale[k]
        fd = (rhs(yp) - rhs(ym)) / (2 * scale[k])
        err = np.abs(J[:, k] - fd) * scale[k]
        assert np.all(err <= 1e-3 * np.abs(J[:, k]) * scale[k] + row_tol), (k, J[:, k], fd)
