"""The rig's physics: the nominal plant equations plus one concealed effect in a richer form, integrated by
scipy's Radau (a separate model on purpose — not the fast kernel the diagnosis fits).

The right-hand side is compiled with numba from the rig's own nominal physics (truth/physics.py: its own
parameter vector, orifice law and clutch-node compliance; nothing of the fitted model's kernel); the clutch
node is integrated in pressure form (dp_r/dt = Q / C_cl) as in the plant reference. States: the six of the
reference, then the effect's extra states (truth/effects.py N_EXTRA). The Jacobian is a compiled forward difference.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit
from scipy.integrate import solve_ivp

from . import physics as ph
from ..errors import SimulationError
from .effects import AIR, COIL, LEAK, LINE, N_EXTRA, P_ATM, RESONANCE, SEAL, SENSOR, SPOOL, SUPPLY

__all__ = ["rig_simulate", "rig_rhs", "n_states"]



@njit(cache=True, error_model="numpy")
def _interp(tu, uu, t):
    n = tu.shape[0]
    if t <= tu[0]:
        return uu[0]
    if t >= tu[n - 1]:
        return uu[n - 1]
    k = np.searchsorted(tu, t) - 1
    if k < 0:
        k = 0
    a = (t - tu[k]) / (tu[k + 1] - tu[k])
    return uu[k] + (uu[k + 1] - uu[k]) * a


@njit(cache=True, error_model="numpy")
def rig_rhs(t, y, P, E, code, tu, uu, ps, f):
    """dy/dt of the rig (nominal plant + effect `code` with parameters E) into f."""
    for k in range(f.shape[0]):
        f[k] = 0.0
    u = _interp(tu, uu, t)
    i_f = y[0]
    x = y[1]
    v = y[2]
    pc = y[3]
    pd = y[4]
    pr = y[5]
    g = P[ph.K_B] + x
    # ---- coil: magnetic circuit + PI driver (states 6 = coil current, 7 = integrator voltage) ----
    i_drive = u
    if code == COIL:
        L0, R, kp, ki, vbat = E[0], E[1], E[2], E[3], E[4]
        ic = y[6]
        z = y[7]
        # L(x) consistent with F_mag = 1/2 i^2 dL/dx = k_a i^2 / (2 (k_b + x)^2)
        L = L0 + P[ph.K_A] * (1.0 / P[ph.K_B] - 1.0 / g)
        L = max(L, 0.3 * L0)
        dL_dx = P[ph.K_A] / (g * g)
        e = u - ic
        vcmd = kp * e + z
        vout = min(max(vcmd, -vbat), vbat)
        f[6] = (vout - R * ic - ic * dL_dx * v) / L
        # integrator with conditional anti-windup
        if (vcmd >= vbat and e > 0.0) or (vcmd <= -vbat and e < 0.0):
            f[7] = 0.0
        else:
            f[7] = ki * e
        i_drive = ic
    f[0] = (i_drive - i_f) / P[ph.TAU_F]
    fmag = P[ph.K_A] * i_f * i_f / (2.0 * g * g)
    fhs = 0.0
    if x > P[ph.X_MAX]:
        fhs = -P[ph.K_STOP] * (x - P[ph.X_MAX]) - P[ph.D_STOP] * v
    elif x < -P[ph.X_MAX]:
        fhs = -P[ph.K_STOP] * (x + P[ph.X_MAX]) - P[ph.D_STOP] * v
    ffr = 0.0
    if code == SPOOL:
        fc, fs, vs, cx, ve = E[0], E[1], E[2], E[3], E[4]
        ffr = -(fc + (fs - fc) * math.exp(-(v / vs) ** 2)) * math.tanh(v / ve) - cx * v
    f[1] = v
    f[2] = (fmag - P[ph.A_C] * pc + P[ph.A_D] * pd - P[ph.F_0] - P[ph.K_E] * x - P[ph.C_V] * v + fhs + ffr) / P[ph.M_V]
    pn = y[6] if code == LINE else pr        # the chamber the valve regulates
    pss = y[6] if code == SUPPLY else ps     # pressure at the valve's supply port
    qc = P[ph.G_C] * (pn - pc)
    qd = P[ph.G_D] * (pn - pd)
    f[3] = P[ph.BETA] / (P[ph.V_C] - P[ph.A_C] * x) * (qc + P[ph.A_C] * v)
    f[4] = P[ph.BETA] / (P[ph.V_D] + P[ph.A_D] * x) * (qd - P[ph.A_D] * v)
    a_s = P[ph.W] * max(x, 0.0) + P[ph.A_LEAK]
    a_t = P[ph.W] * max(-x, 0.0) + P[ph.A_LEAK]
    qs = ph.orifice_flow(P, a_s, pss - pn)
    qt = ph.orifice_flow(P, a_t, pn - P[ph.P_T])
    q_net = qs - qt - qc - qd
    q_cl = q_net
    if code == LINE:
        # two segments (I/2, R/2 each, laminar + turbulent loss) around a mid node of half the line compliance
        it, rt, cv, cl, r2, rw = E[0], E[1], E[2], E[3], E[4], E[5]
        q1 = y[7]
        pe = y[8]                 # elastic pressure of the mid node's hose wall
        q2 = y[9]
        qe = 1e-7
        pm = pe + rw * (q1 - q2)  # Kelvin-Voigt wall: elastic + viscous part
        f[6] = (q_net - q1) / (cv + 0.25 * cl)
        f[7] = (pn - pm - 0.5 * rt * q1 - 0.5 * r2 * q1 * math.sqrt(q1 * q1 + qe * qe)) / (0.5 * it)
        f[8] = (q1 - q2) / (0.5 * cl)
        f[9] = (pm - pr - 0.5 * rt * q2 - 0.5 * r2 * q2 * math.sqrt(q2 * q2 + qe * qe)) / (0.5 * it)
        q_cl = q2
    if code == LEAK:
        q_cl -= E[0] * (pr - P[ph.P_T]) + ph.orifice_flow(P, E[1], pr - P[ph.P_T])
    if code == SUPPLY:
        rdr, qmax, vg, frac, npol = E[0], E[1], E[2], E[3], E[4]
        q_reg = qmax * math.tanh((ps - pss) / (rdr * qmax))
        pabs = max(pss + P_ATM, 0.05 * P_ATM)
        p0 = frac * (ps + P_ATM)
        c_acc = vg * (p0 / pabs) ** (1.0 / npol) / (npol * pabs) * ph.sigmoid((pabs - p0) / (0.02 * p0))
        f[6] = (q_reg - qs) / (c_acc + 1e-13)
    # ---- clutch node ----
    if code == SEAL:
        fc, fs, vs, cvis, taus, ve = E[0], E[1], E[2], E[3], E[4], E[5]
        F = y[6]
        vp = q_cl / P[ph.A_P]
        ft = (fc + (fs - fc) * math.exp(-(vp / vs) ** 2)) * math.tanh(vp / ve) + cvis * vp
        f[6] = (ft - F) / taus
        c, dv_dforce = ph.compliance(P, pr, F)
        f[5] = (q_cl - dv_dforce * f[6]) / c
    elif code == AIR:
        va0, npol, sol, taud = E[0], E[1], E[2], E[3]
        vf = y[6]
        pabs = max(pr + P_ATM, 0.05 * P_ATM)
        ratio = (P_ATM / pabs) ** (1.0 / npol)
        v_eq = va0 / (1.0 + sol * max(pr, 0.0) / P_ATM)
        f[6] = (v_eq - vf) / taud
        c_oil = ph.compliance(P, pr, 0.0)[0]
        c_air = vf * ratio / (npol * pabs)
        f[5] = (q_cl + ratio * f[6]) / (c_oil + c_air)
    else:
        c = ph.compliance(P, pr, 0.0)[0]
        f[5] = q_cl / c
    if code == SENSOR or code == RESONANCE:
        wn, zeta = E[0], E[1]
        f[6] = y[7]
        f[7] = wn * wn * (pr - y[6]) - 2.0 * zeta * wn * y[7]


@njit(cache=True, error_model="numpy")
def rig_jac(t, y, P, E, code, tu, uu, ps, scale, J):
    """Forward-difference Jacobian of rig_rhs (compiled: n + 1 evaluations cost microseconds)."""
    n = y.shape[0]
    f0 = np.empty(n)
    f1 = np.empty(n)
    yy = y.copy()
    rig_rhs(t, y, P, E, code, tu, uu, ps, f0)
    for j in range(n):
        h = 1e-7 * max(abs(y[j]), scale[j])
        yy[j] = y[j] + h
        rig_rhs(t, yy, P, E, code, tu, uu, ps, f1)
        yy[j] = y[j]
        for i in range(n):
            J[i, j] = (f1[i] - f0[i]) / h


def n_states(code: int) -> int:
    return 6 + N_EXTRA[code]


def _scales(code: int) -> tuple[np.ndarray, np.ndarray]:
    """(finite-difference scale, absolute tolerance) per state."""
    sc = [1e-3, 1e-6, 1e-3, 1e3, 1e3, 1e3]
    at = [1e-6, 1e-9, 1e-6, 1.0, 1.0, 1.0]
    extra = {COIL: ([1e-3, 1.0], [1e-6, 1e-4]), SUPPLY: ([1e3], [1.0]), LINE: ([1e3, 1e-6, 1e3, 1e-6], [1.0, 1e-10, 1.0, 1e-10]),
             AIR: ([1e-9], [1e-12]), SENSOR: ([1e3, 1e5], [1.0, 100.0]), SEAL: ([1.0], [1e-4]),
             RESONANCE: ([1e3, 1e5], [1.0, 100.0])}
    if code in extra:
        sc += extra[code][0]
        at += extra[code][1]
    return np.array(sc), np.array(at)


def _rest_state(P: np.ndarray, code: int, E: np.ndarray, u0: float, ps: float) -> np.ndarray:
    y = np.zeros(n_states(code))
    y[0] = u0
    y[1] = -P[ph.X_MAX] - P[ph.F_0] / P[ph.K_STOP]
    if code == COIL:
        y[6] = u0
        y[7] = E[1] * u0
    elif code == SUPPLY:
        y[6] = ps
    elif code == AIR:
        y[6] = E[0]
    return y


def rig_simulate(P: np.ndarray, code: int, E: np.ndarray, t: np.ndarray, tu: np.ndarray, uu: np.ndarray,
                 ps: float, rtol: float = 1e-6, method: str = "Radau") -> dict[str, np.ndarray]:
    """Integrate the rig over the log's time stamps t; the command is (tu, uu) linearly interpolated.

    Starts from 30 s at the first command value (the reference's steady state), restarts at the
    command's break points. Returns {'p_clutch': true pressure, 'p_sensed': what the transducer sees}.
    """
    P = np.ascontiguousarray(P, dtype=np.float64)
    E = np.ascontiguousarray(E, dtype=np.float64)
    tu = np.ascontiguousarray(tu, dtype=np.float64)
    uu = np.ascontiguousarray(uu, dtype=np.float64)
    n = n_states(code)
    scale, atol = _scales(code)
    fbuf = np.zeros(n)
    Jbuf = np.zeros((n, n))

    def fun(tt, y, tu_, uu_):
        rig_rhs(tt, y, P, E, code, tu_, uu_, ps, fbuf)
        return fbuf.copy()

    def jac(tt, y, tu_, uu_):
        rig_jac(tt, y, P, E, code, tu_, uu_, ps, scale, Jbuf)
        return Jbuf.copy()

    u0 = float(uu[0])
    y = _rest_state(P, code, E, u0, ps)
    const_t = np.array([0.0, 1.0])
    const_u = np.array([u0, u0])
    sol = solve_ivp(fun, (0.0, 30.0), y, method="Radau", jac=jac, rtol=rtol, atol=atol, args=(const_t, const_u))
    if not sol.success:
        raise SimulationError(f"rig equilibrium failed: {sol.message}")
    y = sol.y[:, -1]
    # break points of the piecewise-linear command, mapped to the output grid
    d2 = np.abs(np.diff(uu, 2))
    tb = tu[1:-1][d2 > 1e-12]
    tb = tb[(tb > t[0]) & (tb < t[-1])]
    edges = np.unique(np.concatenate(([t[0]], tb, [t[-1]])))
    out = np.empty((n, t.size))
    out[:, 0] = y
    for a, b in zip(edges[:-1], edges[1:]):
        if b - a < 1e-9:
            continue
        idx = np.nonzero((t > a) & (t <= b))[0]
        te = t[idx]
        if te.size == 0 or te[-1] < b:  # b is not an output time: stop there too, to restart on the edge
            te = np.concatenate((te, [b]))
        sol = solve_ivp(fun, (a, b), y, method=method, jac=jac, rtol=rtol, atol=atol, t_eval=te,
                        args=(tu, uu), first_step=min(1e-5, b - a))
        if not sol.success or sol.y.shape[1] != te.size:
            raise SimulationError(f"rig solver failed between t = {a:.4f} and {b:.4f} s: {sol.message}")
        out[:, idx] = sol.y[:, :idx.size]
        y = sol.y[:, -1]
    p = out[5]
    sensed = out[6] if code in (SENSOR, RESONANCE) else p
    return {"p_clutch": p, "p_sensed": sensed, "x_spool": out[1], "states": out}
