"""Compiled physics kernel: right-hand side, analytic Jacobian and an L-stable fixed-step integrator.

This is the only implementation of the plant equations (shared/plant-reference.md §3). Everything that
simulates — the CLI, the ROS plant node, the diagnosis, the reference solver — calls these functions.

State vector (NX = 10; the first six are the reference's states, with the clutch node integrated as oil
*volume* so the fixed-step scheme conserves oil through the stage knees):

    0 i_f   filtered coil current [A]           5 V_cl  clutch-node oil volume [m^3], p_r = P(V_cl)
    1 x     spool displacement [m]              6 p_v   valve-chamber pressure [Pa]   (line effect only)
    2 v     spool velocity [m/s]                7 q_l   line flow [m^3/s]             (line effect only)
    3 p_c   sensing chamber C pressure [Pa]     8 p_sup supply-node pressure [Pa]     (supply effect only)
    4 p_d   sensing chamber D pressure [Pa]     9 s_h   piston-motion direction [-]   (seal effect only)

Augmentation vector `aug` (NAUG entries, all zero = the nominal plant): the in-loop hooks that
missing-physics effect plug-ins (core/effects) set. Input/output-side effects (dead time, deadband,
coil lag, sensor lag) act on the arrays around the kernel and need no hook.

Integrator: Alexander's 2-stage SDIRK (order 2, L-stable, stiffly accurate), full Newton with the
analytic Jacobian every iteration (no stale LU), a step-halving fallback, and NaN/divergence checks that
return a status instead of writing NaN.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

# ---- parameter vector layout (must match params.PARAM_NAMES order) ----
RHO, BETA, DP_TR, TAU_F, K_A, K_B, M_V, K_E, F_0, C_V, X_MAX, K_STOP, D_STOP, A_C, A_D, V_C, V_D, \
    G_C, G_D, W, C_D, A_LEAK, A_P, V_DEAD, P_FILL, V0, K_S, F_R0, K_R, X_C, K_PACK, W_S, P_T, P_S_NOM = range(34)
NPARAM = 34

# ---- augmentation hooks ----
AUG_F_COULOMB = 0   # N        Coulomb spool friction, F = -F_c tanh(v / v_eps)
AUG_V_EPS = 1       # m/s      friction smoothing velocity (default 1e-3 when zero)
AUG_G_LEAK = 2      # m^3/(s Pa) laminar leakage clutch node -> tank
AUG_R_SUP = 3       # Pa s/m^3 supply-line resistance (supply node active when > 0)
AUG_TAU_SUP = 4     # s        supply-node time constant R_sup * C_sup
AUG_I_LINE = 5      # Pa s^2/m^3 line inertance valve -> clutch (line states active when > 0)
AUG_R_LINE = 6      # Pa s/m^3 line resistance
AUG_C_VALVE = 7     # m^3/Pa   valve-chamber compliance when the line is active
AUG_V_AIR = 8       # m^3      free entrained-air volume at atmospheric pressure (isothermal)
AUG_P_ATM = 9       # Pa       atmospheric pressure (absolute reference of the air term)
AUG_F_SEAL = 10     # N        piston seal friction (shifts stroke thresholds by F_seal / A_p)
AUG_Q_EPS = 11      # m^3/s    flow at which the seal-friction direction saturates
AUG_TAU_SEAL = 12   # s        direction-state time constant
NAUG = 13

NX = 10
WS = 64  # scratch-array edge: matrices use the [:NX, :NX] block, the step-halving stack up to WS entries
IX_I, IX_X, IX_V, IX_PC, IX_PD, IX_VOL, IX_PV, IX_QL, IX_PSUP, IX_S = range(NX)

# outputs per sample written by simulate kernels
OUT_P_CLUTCH, OUT_P_REDUCED, OUT_X, OUT_XP, OUT_Q, OUT_I, OUT_V, OUT_PC, OUT_PD, OUT_PSUP = range(10)
NOUT = 10

# status codes
OK = 0
ERR_NEWTON = 1      # Newton failed even after the maximum number of step halvings
ERR_NONFINITE = 2   # NaN / inf in the state
ERR_DIVERGED = 3    # state left the physical envelope (|x| >> x_max, |p| >> 1e8 Pa)

GAMMA = 1.0 - 1.0 / math.sqrt(2.0)


# ------------------------------------------------------------------------------------------------
# scalar physics (also used directly by the Radau reference and the linearisation)
# ------------------------------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _sigmoid(z):
    if z >= 0.0:
        e = math.exp(-z)
        return 1.0 / (1.0 + e)
    e = math.exp(z)
    return e / (1.0 + e)


@njit(cache=True, inline="always", error_model="numpy")
def _sig_sp(z):
    """(sigmoid(z), softplus(z)) with the exponentials skipped far from the knee (|z| > 40: exact to 1e-17)."""
    if z > 40.0:
        return 1.0, z
    if z < -40.0:
        return 0.0, 0.0
    e = math.exp(-abs(z))
    sg = 1.0 / (1.0 + e) if z >= 0.0 else e / (1.0 + e)
    return sg, max(z, 0.0) + math.log1p(e)


@njit(cache=True, inline="always", error_model="numpy")
def _softplus(z):
    # log(1 + e^z), stable for large |z|
    return _sig_sp(z)[1]


@njit(cache=True, error_model="numpy")
def orifice_flow(P, area, dp):
    """N8: q = Cd A sqrt(2/rho) dp / (dp^2 + dp_tr^2)^(1/4); returns (q, dq/ddp, dq/dA)."""
    k = P[C_D] * math.sqrt(2.0 / P[RHO])
    s = dp * dp + P[DP_TR] * P[DP_TR]
    r4 = 1.0 / math.sqrt(math.sqrt(s))
    q = k * area * dp * r4
    dq_ddp = k * area * (0.5 * dp * dp + P[DP_TR] * P[DP_TR]) * r4 / s
    dq_da = k * dp * r4
    return q, dq_ddp, dq_da


@njit(cache=True, error_model="numpy")
def stage_compliances(P):
    c1 = P[V_DEAD] / P[P_FILL]
    c2 = P[V0] / P[K_S]
    c3 = c2 + P[A_P] * P[A_P] / P[K_R]
    c4 = c2 + P[A_P] * P[A_P] / (P[K_R] + P[K_PACK])
    p_pre = P[F_R0] / P[A_P]
    p_con = (P[F_R0] + P[K_R] * P[X_C]) / P[A_P]
    return c1, c2, c3, c4, p_pre, p_con


@njit(cache=True, error_model="numpy")
def clutch_compliance(P, aug, p, s):
    """N12 C_cl(p) (+ entrained air, + seal-friction threshold shift); returns (C, dC/dp, dV/ds)."""
    c1, c2, c3, c4, p_pre, p_con = stage_compliances(P)
    ws = P[W_S]
    shift = s * aug[AUG_F_SEAL] / P[A_P]
    s1, _ = _sig_sp((p - P[P_FILL]) / ws)
    s2, _ = _sig_sp((p - p_pre - shift) / ws)
    s3, _ = _sig_sp((p - p_con - shift) / ws)
    c = c1 + (c2 - c1) * s1 + (c3 - c2) * s2 + (c4 - c3) * s3
    dc = ((c2 - c1) * s1 * (1.0 - s1) + (c3 - c2) * s2 * (1.0 - s2) + (c4 - c3) * s3 * (1.0 - s3)) / ws
    dv_ds = -(aug[AUG_F_SEAL] / P[A_P]) * ((c3 - c2) * s2 + (c4 - c3) * s3)
    va = aug[AUG_V_AIR]
    if va > 0.0:
        pa = aug[AUG_P_ATM] if aug[AUG_P_ATM] > 0.0 else 1.01325e5
        pab = max(p + pa, 0.05 * pa)
        c += va * pa / (pab * pab)
        dc += -2.0 * va * pa / (pab * pab * pab) if p + pa > 0.05 * pa else 0.0
    return c, dc, dv_ds


@njit(cache=True, error_model="numpy")
def clutch_volume(P, aug, p, s):
    """Closed form of the integral of C_cl dp from 0 (so V(0, 0) = 0), the oil stored in the clutch node."""
    c1, c2, c3, c4, p_pre, p_con = stage_compliances(P)
    ws = P[W_S]
    shift = s * aug[AUG_F_SEAL] / P[A_P]
    v = c1 * p
    v += (c2 - c1) * ws * (_softplus((p - P[P_FILL]) / ws) - _softplus(-P[P_FILL] / ws))
    v += (c3 - c2) * ws * (_softplus((p - p_pre - shift) / ws) - _softplus(-p_pre / ws))
    v += (c4 - c3) * ws * (_softplus((p - p_con - shift) / ws) - _softplus(-p_con / ws))
    va = aug[AUG_V_AIR]
    if va > 0.0:
        pa = aug[AUG_P_ATM] if aug[AUG_P_ATM] > 0.0 else 1.01325e5
        lo = 0.05 * pa
        pab = p + pa
        if pab >= lo:
            v += va * (1.0 - pa / pab)
        else:  # guard far below vacuum: continue linearly (never reached in practice)
            v += va * (1.0 - pa / lo) + va * pa / (lo * lo) * (pab - lo)
    return v


@njit(cache=True, error_model="numpy")
def clutch_volume_compliance(P, aug, p, s):
    """V(p) and C_cl(p) together (shares the exponentials; the Newton inversion's inner loop)."""
    c1, c2, c3, c4, p_pre, p_con = stage_compliances(P)
    ws = P[W_S]
    shift = s * aug[AUG_F_SEAL] / P[A_P]
    sg1, sp1 = _sig_sp((p - P[P_FILL]) / ws)
    sg2, sp2 = _sig_sp((p - p_pre - shift) / ws)
    sg3, sp3 = _sig_sp((p - p_con - shift) / ws)
    c = c1 + (c2 - c1) * sg1 + (c3 - c2) * sg2 + (c4 - c3) * sg3
    v = c1 * p
    v += (c2 - c1) * ws * (sp1 - _softplus(-P[P_FILL] / ws))
    v += (c3 - c2) * ws * (sp2 - _softplus(-p_pre / ws))
    v += (c4 - c3) * ws * (sp3 - _softplus(-p_con / ws))
    va = aug[AUG_V_AIR]
    if va > 0.0:
        v = clutch_volume(P, aug, p, s)
        c, _, _ = clutch_compliance(P, aug, p, s)
    return v, c


@njit(cache=True, error_model="numpy")
def clutch_pressure(P, aug, vol, s, p_guess):
    """Invert V(p) (strictly increasing) for p_r: Newton from the guess, bracketed bisection as fallback."""
    p = p_guess
    for _ in range(8):  # the guess is the previous iterate: one or two Newton steps usually suffice
        v, c = clutch_volume_compliance(P, aug, p, s)
        dp = -(v - vol) / c
        p += dp
        if abs(dp) <= 1e-7 * (1.0 + abs(p)):
            return p
    # robust path: bracket and bisect/Newton
    p = p_guess
    f = clutch_volume(P, aug, p, s) - vol
    lo = p
    hi = p
    step = 1.0e3
    if f > 0.0:
        for _ in range(80):
            lo = lo - step
            step *= 2.0
            if clutch_volume(P, aug, lo, s) - vol <= 0.0:
                break
    else:
        for _ in range(80):
            hi = hi + step
            step *= 2.0
            if clutch_volume(P, aug, hi, s) - vol >= 0.0:
                break
    for _ in range(200):
        c, _dc, _ = clutch_compliance(P, aug, p, s)
        f = clutch_volume(P, aug, p, s) - vol
        if f > 0.0:
            hi = p
        else:
            lo = p
        pn = p - f / c
        if not (lo < pn < hi):
            pn = 0.5 * (lo + hi)
        if abs(pn - p) <= 1e-7 * (1.0 + abs(p)) or hi - lo <= 1e-9 * (1.0 + abs(p)):
            return pn
        p = pn
    return p


@njit(cache=True, error_model="numpy")
def piston_position(P, aug, p, s):
    """N13 piston stroke from the clutch pressure (with the seal-friction shift when active)."""
    pe = p - s * aug[AUG_F_SEAL] / P[A_P]
    _, _, _, _, p_pre, p_con = stage_compliances(P)
    if pe < p_pre:
        return 0.0
    if pe < p_con:
        return (P[A_P] * pe - P[F_R0]) / P[K_R]
    return P[X_C] + (P[A_P] * pe - P[F_R0] - P[K_R] * P[X_C]) / (P[K_R] + P[K_PACK])


# ------------------------------------------------------------------------------------------------
# right-hand side and Jacobian
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def rhs_jac(P, aug, y, pr, u, ps, f, J, want_jac, side):
    """f = dy/dt at state y (clutch pressure pr = P(V_cl) already solved), J = df/dy when want_jac.

    `side` selects the one-sided derivative of the metering areas at x = 0 (+1 charging, -1
    discharging; 0 = by the sign of x) — only the linearisation asks for a side.
    Returns (Q_s - Q_t, C_cl(pr)) for outputs.
    """
    line = aug[AUG_I_LINE] > 0.0
    sup = aug[AUG_R_SUP] > 0.0
    seal = aug[AUG_F_SEAL] > 0.0
    i_f = y[IX_I]
    x = y[IX_X]
    v = y[IX_V]
    pc = y[IX_PC]
    pd = y[IX_PD]
    s = y[IX_S] if seal else 0.0
    pn = y[IX_PV] if line else pr          # pressure of the valve's controlled chamber
    pss = y[IX_PSUP] if sup else ps        # pressure at the valve supply port
    if want_jac:
        for a in range(NX):
            f[a] = 0.0
            for b in range(NX):
                J[a, b] = 0.0
    else:
        for a in range(NX):
            f[a] = 0.0

    # N1 current filter
    f[IX_I] = (u - i_f) / P[TAU_F]
    # N2 magnetic force
    g = P[K_B] + x
    fmag = P[K_A] * i_f * i_f / (2.0 * g * g)
    # N3 hard stops
    fhs = 0.0
    dfhs_dx = 0.0
    dfhs_dv = 0.0
    if x > P[X_MAX]:
        fhs = -P[K_STOP] * (x - P[X_MAX]) - P[D_STOP] * v
        dfhs_dx = -P[K_STOP]
        dfhs_dv = -P[D_STOP]
    elif x < -P[X_MAX]:
        fhs = -P[K_STOP] * (x + P[X_MAX]) - P[D_STOP] * v
        dfhs_dx = -P[K_STOP]
        dfhs_dv = -P[D_STOP]
    # spool friction hook
    ffr = 0.0
    dffr_dv = 0.0
    fc = aug[AUG_F_COULOMB]
    if fc > 0.0:
        ve = aug[AUG_V_EPS] if aug[AUG_V_EPS] > 0.0 else 1e-3
        th = math.tanh(v / ve)
        ffr = -fc * th
        dffr_dv = -fc * (1.0 - th * th) / ve
    # N4 spool motion
    mv = P[M_V]
    f[IX_X] = v
    f[IX_V] = (fmag - P[A_C] * pc + P[A_D] * pd - P[F_0] - P[K_E] * x - P[C_V] * v + fhs + ffr) / mv
    # N5/N6 sensing chambers
    qc = P[G_C] * (pn - pc)
    qd = P[G_D] * (pn - pd)
    vc = P[V_C] - P[A_C] * x
    vd = P[V_D] + P[A_D] * x
    f[IX_PC] = P[BETA] / vc * (qc + P[A_C] * v)
    f[IX_PD] = P[BETA] / vd * (qd - P[A_D] * v)
    # N7-N9 metering
    xp = max(x, 0.0)
    xm = max(-x, 0.0)
    a_s = P[W] * xp + P[A_LEAK]
    a_t = P[W] * xm + P[A_LEAK]
    qs, dqs_ddp, dqs_da = orifice_flow(P, a_s, pss - pn)
    qt, dqt_ddp, dqt_da = orifice_flow(P, a_t, pn - P[P_T])
    # N10 net flow out of the valve chamber towards the clutch
    q_valve = qs - qt
    q_net = qs - qt - qc - qd
    q_leak = aug[AUG_G_LEAK] * pr
    c_cl, dc_cl, dv_ds = clutch_compliance(P, aug, pr, s)
    if line:
        ql = y[IX_QL]
        cv = aug[AUG_C_VALVE]
        f[IX_PV] = (q_net - ql) / cv
        f[IX_QL] = (pn - pr - aug[AUG_R_LINE] * ql) / aug[AUG_I_LINE]
        q_cl = ql - q_leak
    else:
        q_cl = q_net - q_leak
    f[IX_VOL] = q_cl
    if sup:
        rs = aug[AUG_R_SUP]
        csup = aug[AUG_TAU_SUP] / rs
        f[IX_PSUP] = ((ps - pss) / rs - qs) / csup
    if seal:
        qe = aug[AUG_Q_EPS] if aug[AUG_Q_EPS] > 0.0 else 1e-6
        th_s = math.tanh(q_cl / qe)
        f[IX_S] = (th_s - s) / aug[AUG_TAU_SEAL]

    if want_jac:
        # derivative of pr wrt the volume state (and wrt s when the seal hook is on)
        dpr_dvol = 1.0 / c_cl
        dpr_ds = -dv_ds / c_cl
        inv_tau = 1.0 / P[TAU_F]
        J[IX_I, IX_I] = -inv_tau
        dfmag_di = P[K_A] * i_f / (g * g)
        dfmag_dx = -P[K_A] * i_f * i_f / (g * g * g)
        J[IX_X, IX_V] = 1.0
        J[IX_V, IX_I] = dfmag_di / mv
        J[IX_V, IX_X] = (dfmag_dx - P[K_E] + dfhs_dx) / mv
        J[IX_V, IX_V] = (-P[C_V] + dfhs_dv + dffr_dv) / mv
        J[IX_V, IX_PC] = -P[A_C] / mv
        J[IX_V, IX_PD] = P[A_D] / mv
        # sensing chambers
        bc = P[BETA] / vc
        bd = P[BETA] / vd
        J[IX_PC, IX_X] = P[BETA] * P[A_C] / (vc * vc) * (qc + P[A_C] * v)
        J[IX_PC, IX_V] = bc * P[A_C]
        J[IX_PC, IX_PC] = -bc * P[G_C]
        J[IX_PD, IX_X] = -P[BETA] * P[A_D] / (vd * vd) * (qd - P[A_D] * v)
        J[IX_PD, IX_V] = -bd * P[A_D]
        J[IX_PD, IX_PD] = -bd * P[G_D]
        # metering flow derivatives
        if side > 0:
            das_dx = P[W]
            dat_dx = 0.0
        elif side < 0:
            das_dx = 0.0
            dat_dx = -P[W]
        else:
            das_dx = P[W] if x > 0.0 else 0.0
            dat_dx = -P[W] if x < 0.0 else 0.0
        dqnet_dx = dqs_da * das_dx - dqt_da * dat_dx
        dqnet_dpn = -dqs_ddp - dqt_ddp - P[G_C] - P[G_D]
        dqnet_dpc = P[G_C]
        dqnet_dpd = P[G_D]
        dqnet_dpss = dqs_ddp
        # pn column: the valve-chamber pressure is either its own state or pr (via the volume)
        if line:
            jn = IX_PV
            J[IX_PC, IX_PV] = bc * P[G_C]
            J[IX_PD, IX_PV] = bd * P[G_D]
            cv = aug[AUG_C_VALVE]
            J[IX_PV, IX_X] = dqnet_dx / cv
            J[IX_PV, IX_PC] = dqnet_dpc / cv
            J[IX_PV, IX_PD] = dqnet_dpd / cv
            J[IX_PV, IX_PV] = dqnet_dpn / cv
            J[IX_PV, IX_QL] = -1.0 / cv
            il = aug[AUG_I_LINE]
            J[IX_QL, IX_PV] = 1.0 / il
            J[IX_QL, IX_QL] = -aug[AUG_R_LINE] / il
            J[IX_QL, IX_VOL] = -dpr_dvol / il
            J[IX_VOL, IX_QL] = 1.0
            J[IX_VOL, IX_VOL] = -aug[AUG_G_LEAK] * dpr_dvol
            if sup:
                J[IX_PV, IX_PSUP] = dqnet_dpss / cv
            if seal:
                J[IX_QL, IX_S] = -dpr_ds / il
                J[IX_VOL, IX_S] = -aug[AUG_G_LEAK] * dpr_ds
        else:
            jn = IX_VOL
            J[IX_PC, IX_VOL] = bc * P[G_C] * dpr_dvol
            J[IX_PD, IX_VOL] = bd * P[G_D] * dpr_dvol
            J[IX_VOL, IX_X] = dqnet_dx
            J[IX_VOL, IX_PC] = dqnet_dpc
            J[IX_VOL, IX_PD] = dqnet_dpd
            J[IX_VOL, IX_VOL] = (dqnet_dpn - aug[AUG_G_LEAK]) * dpr_dvol
            if sup:
                J[IX_VOL, IX_PSUP] = dqnet_dpss
            if seal:
                J[IX_PC, IX_S] = bc * P[G_C] * dpr_ds
                J[IX_PD, IX_S] = bd * P[G_D] * dpr_ds
                J[IX_VOL, IX_S] = (dqnet_dpn - aug[AUG_G_LEAK]) * dpr_ds
        if sup:
            rs = aug[AUG_R_SUP]
            csup = aug[AUG_TAU_SUP] / rs
            J[IX_PSUP, IX_PSUP] = (-1.0 / rs - dqs_ddp) / csup
            J[IX_PSUP, IX_X] = -(dqs_da * das_dx) / csup
            if line:
                J[IX_PSUP, IX_PV] = dqs_ddp / csup
            else:
                J[IX_PSUP, IX_VOL] = dqs_ddp * dpr_dvol / csup
                if seal:
                    J[IX_PSUP, IX_S] = dqs_ddp * dpr_ds / csup
        if seal:
            qe = aug[AUG_Q_EPS] if aug[AUG_Q_EPS] > 0.0 else 1e-6
            th_s = math.tanh(q_cl / qe)
            k = (1.0 - th_s * th_s) / qe / aug[AUG_TAU_SEAL]
            # row of s: d tanh(q_cl)/dy = k * dq_cl/dy, where dq_cl/dy is the VOL row of J
            for b in range(NX):
                J[IX_S, b] = k * J[IX_VOL, b]
            J[IX_S, IX_S] += -1.0 / aug[AUG_TAU_SEAL]
        _ = jn
    return q_valve, c_cl


# ------------------------------------------------------------------------------------------------
# linear algebra on the active sub-block
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _lu_factor(A, n, piv):
    """In-place LU with partial pivoting of A[:n, :n] (row swaps recorded in piv). False if singular."""
    for k in range(n):
        m = k
        amax = abs(A[k, k])
        for r in range(k + 1, n):
            if abs(A[r, k]) > amax:
                amax = abs(A[r, k])
                m = r
        if amax == 0.0 or not math.isfinite(amax):
            return False
        piv[k] = m
        if m != k:
            for c in range(n):
                tmp = A[k, c]
                A[k, c] = A[m, c]
                A[m, c] = tmp
        inv = 1.0 / A[k, k]
        for r in range(k + 1, n):
            fct = A[r, k] * inv
            A[r, k] = fct
            if fct != 0.0:
                for c in range(k + 1, n):
                    A[r, c] -= fct * A[k, c]
    return True


@njit(cache=True, error_model="numpy")
def _lu_solve(A, b, n, piv):
    # P A = L U with the swaps applied to whole rows: permute b first, then substitute
    for k in range(n):
        m = piv[k]
        if m != k:
            tmp = b[k]
            b[k] = b[m]
            b[m] = tmp
    for k in range(n):
        bk = b[k]
        for r in range(k + 1, n):
            b[r] -= A[r, k] * bk
    for k in range(n - 1, -1, -1):
        acc = b[k]
        for c in range(k + 1, n):
            acc -= A[k, c] * b[c]
        b[k] = acc / A[k, k]


@njit(cache=True, error_model="numpy")
def active_states(aug, act):
    """Fill `act` with the indices of the states in use; returns their number."""
    n = 0
    for k in range(6):
        act[n] = k
        n += 1
    if aug[AUG_I_LINE] > 0.0:
        act[n] = IX_PV
        n += 1
        act[n] = IX_QL
        n += 1
    if aug[AUG_R_SUP] > 0.0:
        act[n] = IX_PSUP
        n += 1
    if aug[AUG_F_SEAL] > 0.0:
        act[n] = IX_S
        n += 1
    return n


@njit(cache=True, error_model="numpy")
def _scale(P, y, c_cl, k):
    # absolute tolerance per state: 1 uA, 1 nm, 1 um/s, 1 Pa, 1 Pa-equivalent of volume, 1e-12 m^3/s
    if k == IX_I:
        return 1e-6 + 1e-6 * abs(y[k])
    if k == IX_X:
        return 1e-9
    if k == IX_V:
        return 1e-6 + 1e-6 * abs(y[k])
    if k == IX_VOL:
        return max(c_cl, 1e-15) * 1.0
    if k == IX_QL:
        return 1e-10
    if k == IX_S:
        return 1e-6
    return 1.0 + 1e-7 * abs(y[k])


# ------------------------------------------------------------------------------------------------
# one SDIRK step
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def _factor_iteration_matrix(P, aug, Y, pr, hg, u, ps, act, na, f, J, M, piv, cnt):
    """M = I - hg J(Y) on the active block, LU-factored in place."""
    rhs_jac(P, aug, Y, pr, u, ps, f, J, True, 0)
    cnt[1] += 1.0
    for a in range(na):
        ia = act[a]
        for b in range(na):
            M[a, b] = -hg * J[ia, act[b]]
        M[a, a] += 1.0
    return _lu_factor(M, na, piv)


@njit(cache=True, error_model="numpy")
def _stage_solve(P, aug, Y, base, hg, u, ps, pr_box, act, na, f, J, M, r, piv, scl, tol, maxit, fresh, cnt):
    """Solve Y = base + hg f(Y) by Newton. Y holds the initial guess, pr_box[0] the pressure guess.

    M holds the LU of I - hg J from the start of the step (simplified Newton, never reused across
    steps). If the iteration stalls (contraction > 0.5) or runs out, it restarts once with a Jacobian
    at the current iterate (`fresh`).
    """
    seal = aug[AUG_F_SEAL] > 0.0
    err_prev = 1e300
    for it in range(maxit):
        s = Y[IX_S] if seal else 0.0
        pr = clutch_pressure(P, aug, Y[IX_VOL], s, pr_box[0])
        if not math.isfinite(pr):
            return False
        pr_box[0] = pr
        if fresh and it > 0:
            if not _factor_iteration_matrix(P, aug, Y, pr, hg, u, ps, act, na, f, J, M, piv, cnt):
                return False
        rhs_jac(P, aug, Y, pr, u, ps, f, J, False, 0)
        cnt[0] += 1.0
        for a in range(na):
            ia = act[a]
            r[a] = -(Y[ia] - base[ia] - hg * f[ia])
        _lu_solve(M, r, na, piv)
        err = 0.0
        for a in range(na):
            ia = act[a]
            dv = r[a]
            if not math.isfinite(dv):
                return False
            Y[ia] += dv
            e = dv / scl[ia]
            err += e * e
        err = math.sqrt(err / na)
        if err < tol:
            s = Y[IX_S] if seal else 0.0
            pr_box[0] = clutch_pressure(P, aug, Y[IX_VOL], s, pr_box[0])
            return True
        if it >= 2 and err > 0.5 * err_prev and not fresh:
            return False
        err_prev = err
    return False


@njit(cache=True, error_model="numpy")
def sdirk_step(P, aug, y, h, u1, u2, ps1, ps2, pr_box, work, act, na, piv, tol, maxit):
    """One SDIRK2 step of size h: y is advanced in place on success. u1/ps1 at t+gamma h, u2/ps2 at t+h.

    `work` is a (6, WS, WS) scratch array: [0] f, [1] J, [2] M, [3] rows: Y1, Y2, base, K1, r, scl.
    Both stages share one iteration matrix (same diagonal gamma), factored once per step at y_n.
    """
    f = work[0, 0]
    J = work[1]
    M = work[2]
    Y1 = work[3, 0]
    Y2 = work[3, 1]
    base = work[3, 2]
    K1 = work[3, 3]
    r = work[3, 4]
    scl = work[3, 5]
    cnt = work[5, 1]
    hg = h * GAMMA
    seal = aug[AUG_F_SEAL] > 0.0
    c_cl, _, _ = clutch_compliance(P, aug, pr_box[0], y[IX_S] if seal else 0.0)
    for k in range(NX):
        scl[k] = _scale(P, y, c_cl, k)
        Y1[k] = y[k]
        base[k] = y[k]
    pr0 = pr_box[0]
    for attempt in range(2):
        fresh = attempt == 1
        for k in range(NX):
            Y1[k] = y[k]
        pr_box[0] = pr0
        if not _factor_iteration_matrix(P, aug, y, pr0, hg, u1, ps1, act, na, f, J, M, piv, cnt):
            return False
        if _stage_solve(P, aug, Y1, base, hg, u1, ps1, pr_box, act, na, f, J, M, r, piv, scl, tol, maxit, fresh, cnt):
            break
        if fresh:
            pr_box[0] = pr0
            return False
    # K1 from the converged stage: K1 = (Y1 - y) / hg  (exact for the stage equation, avoids an rhs call)
    pr1 = pr_box[0]
    for attempt in range(2):
        fresh = attempt == 1
        for k in range(NX):
            K1[k] = (Y1[k] - y[k]) / hg
            base[k] = y[k] + h * (1.0 - GAMMA) * K1[k]
            Y2[k] = y[k] + h * K1[k]  # explicit-Euler guess
        pr_box[0] = pr1
        if fresh:
            if not _factor_iteration_matrix(P, aug, Y1, pr1, hg, u2, ps2, act, na, f, J, M, piv, cnt):
                pr_box[0] = pr0
                return False
        if _stage_solve(P, aug, Y2, base, hg, u2, ps2, pr_box, act, na, f, J, M, r, piv, scl, tol, maxit, fresh, cnt):
            break
        if fresh:
            pr_box[0] = pr0
            return False
    for k in range(NX):
        y[k] = Y2[k]
    return True


@njit(cache=True, error_model="numpy")
def _state_ok(P, y):
    for k in range(NX):
        if not math.isfinite(y[k]):
            return ERR_NONFINITE
    if abs(y[IX_X]) > 20.0 * P[X_MAX] or abs(y[IX_PC]) > 1e9 or abs(y[IX_PD]) > 1e9 or abs(y[IX_PV]) > 1e9:
        return ERR_DIVERGED
    return OK


@njit(cache=True, error_model="numpy")
def advance(P, aug, y, pr_box, t0, dt, u0, u1, ps0, ps1, nsub, max_halvings, work, act, na, piv, tol, maxit):
    """Integrate over one sample interval [t0, t0 + dt] with linearly interpolated inputs.

    nsub equal sub-steps; a failing sub-step is retried as two halves, recursively up to max_halvings
    (an explicit stack, no recursion). Returns a status code; y and pr_box are updated in place.
    """
    # stack of (start fraction, length fraction, depth)
    stack_a = work[4, 0]
    stack_l = work[4, 1]
    stack_d = work[4, 2]
    ysave = work[4, 3]
    top = 0
    for k in range(nsub - 1, -1, -1):
        stack_a[top] = k / nsub
        stack_l[top] = 1.0 / nsub
        stack_d[top] = 0.0
        top += 1
    while top > 0:
        top -= 1
        a = stack_a[top]
        ln = stack_l[top]
        d = stack_d[top]
        h = ln * dt
        fa = a + GAMMA * ln
        fb = a + ln
        ua = u0 + (u1 - u0) * fa
        ub = u0 + (u1 - u0) * fb
        pa = ps0 + (ps1 - ps0) * fa
        pb = ps0 + (ps1 - ps0) * fb
        for k in range(NX):
            ysave[k] = y[k]
        ok = sdirk_step(P, aug, y, h, ua, ub, pa, pb, pr_box, work, act, na, piv, tol, maxit)
        work[5, 1, 3] += 1.0
        if ok:
            st = _state_ok(P, y)
            if st != OK:
                return st
        else:
            work[5, 1, 2] += 1.0
            for k in range(NX):
                y[k] = ysave[k]
            if d >= max_halvings or top + 2 > WS:
                return ERR_NEWTON
            # push second half first so the first half runs next
            stack_a[top] = a + 0.5 * ln
            stack_l[top] = 0.5 * ln
            stack_d[top] = d + 1.0
            top += 1
            stack_a[top] = a
            stack_l[top] = 0.5 * ln
            stack_d[top] = d + 1.0
            top += 1
    return OK


@njit(cache=True, error_model="numpy")
def rest_state(P, aug, y, ps):
    """The reference's start point: i_f = 0, spool on the discharging stop, v = 0, pressures 0."""
    for k in range(NX):
        y[k] = 0.0
    y[IX_X] = -P[X_MAX] - P[F_0] / P[K_STOP]
    y[IX_VOL] = clutch_volume(P, aug, 0.0, 0.0)
    if aug[AUG_R_SUP] > 0.0:
        y[IX_PSUP] = ps


@njit(cache=True, error_model="numpy")
def equilibrate(P, aug, y, pr_box, u, ps, work, act, piv):
    """Steady state for constant input (the reference integrates 30 s from the rest state).

    The L-stable scheme converges to f(y) = 0 with growing steps: 1 ms for 0.2 s, 20 ms to 2 s,
    then 0.5 s to 30 s (a fixed point of the implicit step is an equilibrium). Returns a status code.
    """
    na = active_states(aug, act)
    rest_state(P, aug, y, ps)
    pr_box[0] = 0.0
    t = 0.0
    sched_h = (1.0e-3, 2.0e-2, 5.0e-1)
    sched_t = (0.2, 2.0, 30.0)
    for j in range(3):
        h = sched_h[j]
        while t < sched_t[j] - 1e-12:
            st = advance(P, aug, y, pr_box, t, h, u, u, ps, ps, 1, 10, work, act, na, piv, 1e-3, 12)
            if st != OK:
                return st
            t += h
    return OK


@njit(cache=True, error_model="numpy")
def write_outputs(P, aug, y, pr, u, ps, out, k, work):
    f = work[5, 0]
    J = work[1]
    qv, _ = rhs_jac(P, aug, y, pr, u, ps, f, J, False, 0)
    seal = aug[AUG_F_SEAL] > 0.0
    s = y[IX_S] if seal else 0.0
    out[OUT_P_CLUTCH, k] = pr
    out[OUT_P_REDUCED, k] = y[IX_PV] if aug[AUG_I_LINE] > 0.0 else pr
    out[OUT_X, k] = y[IX_X]
    out[OUT_XP, k] = piston_position(P, aug, pr, s)
    out[OUT_Q, k] = qv
    out[OUT_I, k] = y[IX_I]
    out[OUT_V, k] = y[IX_V]
    out[OUT_PC, k] = y[IX_PC]
    out[OUT_PD, k] = y[IX_PD]
    out[OUT_PSUP, k] = y[IX_PSUP] if aug[AUG_R_SUP] > 0.0 else ps


@njit(cache=True, error_model="numpy")
def simulate_kernel(P, aug, t, u, ps, nsub, max_halvings, tol, maxit, out, y_final):
    """Offline simulation over a whole log: out[:, k] at every time stamp t[k].

    Starts in steady state for (u[0], ps[0]). Returns (status, sample index of a failure or -1).
    """
    n = t.shape[0]
    work = np.zeros((6, WS, WS))
    act = np.zeros(NX, dtype=np.int64)
    piv = np.zeros(NX, dtype=np.int64)
    pr_box = np.zeros(1)
    y = y_final
    st = equilibrate(P, aug, y, pr_box, u[0], ps[0], work, act, piv)
    if st != OK:
        return st, 0
    na = active_states(aug, act)
    write_outputs(P, aug, y, pr_box[0], u[0], ps[0], out, 0, work)
    for k in range(n - 1):
        dt = t[k + 1] - t[k]
        st = advance(P, aug, y, pr_box, t[k], dt, u[k], u[k + 1], ps[k], ps[k + 1], nsub, max_halvings,
                     work, act, na, piv, tol, maxit)
        if st != OK:
            return st, k
        write_outputs(P, aug, y, pr_box[0], u[k + 1], ps[k + 1], out, k + 1, work)
    return OK, -1


@njit(cache=True, parallel=True, error_model="numpy")
def simulate_batch_kernel(Pb, augb, t_all, u_all, ps_all, offsets, job_log, nsub, max_halvings, tol, maxit,
                          out_p, status):
    """Many (parameter set, log) jobs in parallel: job j uses Pb[j], augb[j] and log job_log[j], whose samples
    are t_all[offsets[l]:offsets[l+1]]; clutch pressure goes to out_p[j, :len]. status[j] = (code, index)."""
    nj = Pb.shape[0]
    for j in prange(nj):
        lg = job_log[j]
        a = offsets[lg]
        b = offsets[lg + 1]
        n = b - a
        out = np.zeros((NOUT, n))
        yf = np.zeros(NX)
        st, idx = simulate_kernel(Pb[j], augb[j], t_all[a:b], u_all[a:b], ps_all[a:b], nsub, max_halvings,
                                  tol, maxit, out, yf)
        status[j, 0] = st
        status[j, 1] = idx
        for k in range(n):
            out_p[j, 0, k] = out[OUT_P_CLUTCH, k]
            out_p[j, 1, k] = out[OUT_X, k]


@njit(cache=True, error_model="numpy")
def step_kernel(P, aug, y, pr_box, t0, dt, u0, u1, ps0, ps1, nsub, max_halvings, tol, maxit, work, act, piv, out):
    """Real-time step for the nodes: advance one interval in place, write the outputs into out[:, 0]."""
    na = active_states(aug, act)
    st = advance(P, aug, y, pr_box, t0, dt, u0, u1, ps0, ps1, nsub, max_halvings, work, act, na, piv, tol, maxit)
    if st == OK:
        write_outputs(P, aug, y, pr_box[0], u1, ps1, out, 0, work)
    return st


@njit(cache=True, error_model="numpy")
def rhs_pressure_form(P, aug, z, u, ps, f6, J6):
    """The reference's six equations with p_r itself as the sixth state (dp_r/dt = Q_in / C_cl(p_r)).

    Used by the Radau reference solver and the linearisation; nominal plant only (aug hooks off except
    spool friction/leakage, which do not add states). Returns nothing; fills f6 (6,) and J6 (6, 6).
    """
    y = np.zeros(NX)
    f = np.zeros(NX)
    J = np.zeros((NX, NX))
    for k in range(5):
        y[k] = z[k]
    pr = z[5]
    y[IX_VOL] = clutch_volume(P, aug, pr, 0.0)
    rhs_jac(P, aug, y, pr, u, ps, f, J, True, 0)
    c_cl, dc, _ = clutch_compliance(P, aug, pr, 0.0)
    for a in range(5):
        f6[a] = f[a]
        for b in range(5):
            J6[a, b] = J[a, b]
        # d f_a / d pr = J[a, VOL] * dV/dpr = J[a, VOL] * C
        J6[a, 5] = J[a, IX_VOL] * c_cl
    q = f[IX_VOL]
    f6[5] = q / c_cl
    for b in range(5):
        J6[5, b] = J[IX_VOL, b] / c_cl
    dq_dpr = J[IX_VOL, IX_VOL] * c_cl
    J6[5, 5] = dq_dpr / c_cl - q * dc / (c_cl * c_cl)
