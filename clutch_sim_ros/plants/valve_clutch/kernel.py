"""The wet clutch's compiled physics (shared/plant-reference.md §3): right-hand side, analytic Jacobian,
outputs and the protocol functions the one integrator (core/integrator.py) calls.

This is the only implementation of the valve + clutch equations. Everything that simulates the wet clutch —
the CLI, the ROS plant node, the diagnosis, the reference solver — runs these functions.

State vector (NX = 10; the first six are the reference's states, with the clutch node integrated as oil
*volume* so the fixed-step scheme conserves oil through the stage knees):

    0 i_f   filtered coil current [A]           5 V_cl  clutch-node oil volume [m^3], p_r = P(V_cl)
    1 x     spool displacement [m]              6 p_v   valve-chamber pressure [Pa]   (line effect only)
    2 v     spool velocity [m/s]                7 q_l   line flow [m^3/s]             (line effect only)
    3 p_c   sensing chamber C pressure [Pa]     8 p_sup supply-node pressure [Pa]     (supply effect only)
    4 p_d   sensing chamber D pressure [Pa]     9 s_h   piston-motion direction [-]   (seal effect only)

Inputs u = [current command [A], supply pressure [Pa]]. Hook vector `aug` (NAUG entries, all zero = the
nominal plant): the in-loop hooks that missing-physics effects set by name (plants/valve_clutch HOOKS).

Speed notes (docs/core.md): every division by a parameter is precomputed once per parameter set into the
derived-constant vector D; the clutch-pressure inversion V(p) = V_cl starts from the linear predictor
p_k + (V - V_k)/C_k of its previous solution (cached in the plant scratch `ws`), so it usually needs one V(p)
evaluation, and none when the volume has not changed since the last inversion.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ...core.integrator import ERR_DIVERGED, ERR_NONFINITE, OK, SIGS

# ---- parameter vector layout (must match params.PARAM_NAMES order) ----
(
    RHO,
    BETA,
    DP_TR,
    TAU_F,
    K_A,
    K_B,
    M_V,
    K_E,
    F_0,
    C_V,
    X_MAX,
    K_STOP,
    D_STOP,
    A_C,
    A_D,
    V_C,
    V_D,
    G_C,
    G_D,
    W,
    C_D,
    A_LEAK,
    A_P,
    V_DEAD,
    P_FILL,
    V0,
    K_S,
    F_R0,
    K_R,
    X_C,
    K_PACK,
    W_S,
    P_T,
    P_S_NOM,
) = range(34)
NPARAM = 34

# ---- augmentation hooks ----
AUG_F_COULOMB = 0  # N        Coulomb spool friction, F = -F_c tanh(v / v_eps)
AUG_V_EPS = 1  # m/s      friction smoothing velocity (default 1e-3 when zero)
AUG_G_LEAK = 2  # m^3/(s Pa) laminar leakage clutch node -> tank
AUG_R_SUP = 3  # Pa s/m^3 supply-line resistance (supply node active when > 0)
AUG_TAU_SUP = 4  # s        supply-node time constant R_sup * C_sup
AUG_I_LINE = 5  # Pa s^2/m^3 line inertance valve -> clutch (line states active when > 0)
AUG_R_LINE = 6  # Pa s/m^3 line resistance
AUG_C_VALVE = 7  # m^3/Pa   valve-chamber compliance when the line is active
AUG_V_AIR = 8  # m^3      free entrained-air volume at atmospheric pressure (isothermal)
AUG_P_ATM = 9  # Pa       atmospheric pressure (absolute reference of the air term)
AUG_F_SEAL = 10  # N        piston seal friction (shifts stroke thresholds by F_seal / A_p)
AUG_Q_EPS = 11  # m^3/s    flow at which the seal-friction direction saturates
AUG_TAU_SEAL = 12  # s        direction-state time constant
NAUG = 13

NX = 10
IX_I, IX_X, IX_V, IX_PC, IX_PD, IX_VOL, IX_PV, IX_QL, IX_PSUP, IX_S = range(NX)

# outputs per sample written by simulate kernels
OUT_P_CLUTCH, OUT_P_REDUCED, OUT_X, OUT_XP, OUT_Q, OUT_I, OUT_V, OUT_PC, OUT_PD, OUT_PSUP = range(10)
NOUT = 10

# ---- derived constants (computed once per parameter set by _derive) ----
(
    D_KOR,
    D_DPTR2,
    D_INV_TAU,
    D_HKA,
    D_INV_MV,
    D_C1,
    D_C2,
    D_C3,
    D_C4,
    D_PPRE,
    D_PCON,
    D_INV_WS,
    D_VOFF,
    D_DC21,
    D_DC32,
    D_DC43,
    D_DC21W,
    D_DC32W,
    D_DC43W,
    D_SEAL_SH,
    D_PATM,
    D_INV_KR,
    D_INV_KRKP,
    D_INV_CV,
    D_INV_IL,
    D_INV_RS,
    D_INV_CSUP,
    D_INV_QE,
    D_INV_TSEAL,
    D_INV_VEPS,
) = range(30)
ND = 30

# ---- plant scratch `ws` (integrator-owned, zeroed on a parameter change) ----
WS_IC = 0  # [0:4] inversion cache [V_k, p_k, C_k, valid]
WS_CCL = 4  # C_cl at the last Jacobian evaluation (the volume state's error scale)
WS_PR = 5  # the last solved clutch pressure (the inversion's fallback guess)
NWS = 6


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
def _sig_only(z):
    if z > 40.0:
        return 1.0
    if z < -40.0:
        return 0.0
    e = math.exp(-abs(z))
    return 1.0 / (1.0 + e) if z >= 0.0 else e / (1.0 + e)


@njit(cache=True, inline="always", error_model="numpy")
def _softplus(z):
    # log(1 + e^z), stable for large |z|
    return _sig_sp(z)[1]


@njit(cache=True, error_model="numpy", _nrt=False)
def _derive(P, aug, D):
    """Fill the derived-constant vector D (reciprocals and stage constants) for parameters P and hooks aug."""
    D[D_KOR] = P[C_D] * math.sqrt(2.0 / P[RHO])
    D[D_DPTR2] = P[DP_TR] * P[DP_TR]
    D[D_INV_TAU] = 1.0 / P[TAU_F]
    D[D_HKA] = 0.5 * P[K_A]
    D[D_INV_MV] = 1.0 / P[M_V]
    c1 = P[V_DEAD] / P[P_FILL]
    c2 = P[V0] / P[K_S]
    c3 = c2 + P[A_P] * P[A_P] / P[K_R]
    c4 = c2 + P[A_P] * P[A_P] / (P[K_R] + P[K_PACK])
    p_pre = P[F_R0] / P[A_P]
    p_con = (P[F_R0] + P[K_R] * P[X_C]) / P[A_P]
    ws = P[W_S]
    D[D_C1] = c1
    D[D_C2] = c2
    D[D_C3] = c3
    D[D_C4] = c4
    D[D_PPRE] = p_pre
    D[D_PCON] = p_con
    D[D_INV_WS] = 1.0 / ws
    D[D_DC21] = c2 - c1
    D[D_DC32] = c3 - c2
    D[D_DC43] = c4 - c3
    D[D_DC21W] = (c2 - c1) * ws
    D[D_DC32W] = (c3 - c2) * ws
    D[D_DC43W] = (c4 - c3) * ws
    D[D_VOFF] = (
        (c2 - c1) * ws * _softplus(-P[P_FILL] / ws)
        + (c3 - c2) * ws * _softplus(-p_pre / ws)
        + (c4 - c3) * ws * _softplus(-p_con / ws)
    )
    D[D_SEAL_SH] = aug[AUG_F_SEAL] / P[A_P]
    D[D_PATM] = aug[AUG_P_ATM] if aug[AUG_P_ATM] > 0.0 else 1.01325e5
    D[D_INV_KR] = 1.0 / P[K_R]
    D[D_INV_KRKP] = 1.0 / (P[K_R] + P[K_PACK])
    D[D_INV_CV] = 1.0 / aug[AUG_C_VALVE] if aug[AUG_I_LINE] > 0.0 else 0.0
    D[D_INV_IL] = 1.0 / aug[AUG_I_LINE] if aug[AUG_I_LINE] > 0.0 else 0.0
    D[D_INV_RS] = 1.0 / aug[AUG_R_SUP] if aug[AUG_R_SUP] > 0.0 else 0.0
    D[D_INV_CSUP] = aug[AUG_R_SUP] / aug[AUG_TAU_SUP] if aug[AUG_R_SUP] > 0.0 else 0.0
    D[D_INV_QE] = 1.0 / (aug[AUG_Q_EPS] if aug[AUG_Q_EPS] > 0.0 else 1e-6)
    D[D_INV_TSEAL] = 1.0 / aug[AUG_TAU_SEAL] if aug[AUG_F_SEAL] > 0.0 else 0.0
    D[D_INV_VEPS] = 1.0 / (aug[AUG_V_EPS] if aug[AUG_V_EPS] > 0.0 else 1e-3)


@njit(cache=True, error_model="numpy")
def _new_derived(P, aug):
    D = np.empty(ND)
    _derive(P, aug, D)
    return D


@njit(cache=True, inline="always", error_model="numpy")
def _orifice(D, area, dp):
    """N8 with precomputed constants: (q, dq/ddp, dq/dA)."""
    s = dp * dp + D[D_DPTR2]
    kr = D[D_KOR] / math.sqrt(math.sqrt(s))
    q = kr * area * dp
    dq_ddp = kr * area * (0.5 * dp * dp + D[D_DPTR2]) / s
    dq_da = kr * dp
    return q, dq_ddp, dq_da


@njit(cache=True, error_model="numpy")
def orifice_flow(P, area, dp):
    """N8: q = Cd A sqrt(2/rho) dp / (dp^2 + dp_tr^2)^(1/4); returns (q, dq/ddp, dq/dA)."""
    k = P[C_D] * math.sqrt(2.0 / P[RHO])
    s = dp * dp + P[DP_TR] * P[DP_TR]
    kr = k / math.sqrt(math.sqrt(s))
    return kr * area * dp, kr * area * (0.5 * dp * dp + P[DP_TR] * P[DP_TR]) / s, kr * dp


@njit(cache=True, error_model="numpy")
def stage_compliances(P):
    c1 = P[V_DEAD] / P[P_FILL]
    c2 = P[V0] / P[K_S]
    c3 = c2 + P[A_P] * P[A_P] / P[K_R]
    c4 = c2 + P[A_P] * P[A_P] / (P[K_R] + P[K_PACK])
    p_pre = P[F_R0] / P[A_P]
    p_con = (P[F_R0] + P[K_R] * P[X_C]) / P[A_P]
    return c1, c2, c3, c4, p_pre, p_con


@njit(cache=True, inline="always", error_model="numpy")
def _compliance(D, P, aug, p, s):
    """N12 C_cl(p) (+ entrained air, + seal-friction threshold shift); returns (C, dC/dp, dV/ds)."""
    iw = D[D_INV_WS]
    shift = s * D[D_SEAL_SH]
    s1 = _sig_only((p - P[P_FILL]) * iw)
    s2 = _sig_only((p - D[D_PPRE] - shift) * iw)
    s3 = _sig_only((p - D[D_PCON] - shift) * iw)
    c = D[D_C1] + D[D_DC21] * s1 + D[D_DC32] * s2 + D[D_DC43] * s3
    dc = (D[D_DC21] * s1 * (1.0 - s1) + D[D_DC32] * s2 * (1.0 - s2) + D[D_DC43] * s3 * (1.0 - s3)) * iw
    dv_ds = -D[D_SEAL_SH] * (D[D_DC32] * s2 + D[D_DC43] * s3)
    va = aug[AUG_V_AIR]
    if va > 0.0:
        pa = D[D_PATM]
        pab = max(p + pa, 0.05 * pa)
        c += va * pa / (pab * pab)
        dc += -2.0 * va * pa / (pab * pab * pab) if p + pa > 0.05 * pa else 0.0
    return c, dc, dv_ds


@njit(cache=True, inline="always", error_model="numpy")
def _air_volume(D, va, p):
    pa = D[D_PATM]
    lo = 0.05 * pa
    pab = p + pa
    if pab >= lo:
        return va * (1.0 - pa / pab)
    # guard far below vacuum: continue linearly (never reached in practice)
    return va * (1.0 - pa / lo) + va * pa / (lo * lo) * (pab - lo)


@njit(cache=True, inline="always", error_model="numpy")
def _volume_compliance(D, P, aug, p, s):
    """V(p) (closed form of the integral of C_cl dp from 0) and C_cl(p), sharing the exponentials."""
    iw = D[D_INV_WS]
    shift = s * D[D_SEAL_SH]
    sg1, sp1 = _sig_sp((p - P[P_FILL]) * iw)
    sg2, sp2 = _sig_sp((p - D[D_PPRE] - shift) * iw)
    sg3, sp3 = _sig_sp((p - D[D_PCON] - shift) * iw)
    c = D[D_C1] + D[D_DC21] * sg1 + D[D_DC32] * sg2 + D[D_DC43] * sg3
    v = D[D_C1] * p + D[D_DC21W] * sp1 + D[D_DC32W] * sp2 + D[D_DC43W] * sp3 - D[D_VOFF]
    va = aug[AUG_V_AIR]
    if va > 0.0:
        v += _air_volume(D, va, p)
        pa = D[D_PATM]
        pab = max(p + pa, 0.05 * pa)
        c += va * pa / (pab * pab)
    return v, c


@njit(cache=True, error_model="numpy")
def clutch_compliance(P, aug, p, s):
    """N12 C_cl(p) (+ entrained air, + seal-friction threshold shift); returns (C, dC/dp, dV/ds)."""
    return _compliance(_new_derived(P, aug), P, aug, p, s)


@njit(cache=True, error_model="numpy")
def clutch_volume(P, aug, p, s):
    """Closed form of the integral of C_cl dp from 0 (so V(0, 0) = 0), the oil stored in the clutch node."""
    return _volume_compliance(_new_derived(P, aug), P, aug, p, s)[0]


@njit(cache=True, error_model="numpy")
def clutch_volume_compliance(P, aug, p, s):
    """V(p) and C_cl(p) together (shares the exponentials; the Newton inversion's inner loop)."""
    return _volume_compliance(_new_derived(P, aug), P, aug, p, s)


@njit(cache=True, error_model="numpy", _nrt=False)
def _invert_bracket(D, P, aug, vol, s, p_guess):
    """Robust inversion of V(p) = vol: bracket from the guess, then safeguarded Newton/bisection."""
    p = p_guess
    f = _volume_compliance(D, P, aug, p, s)[0] - vol
    lo = p
    hi = p
    step = 1.0e3
    if f > 0.0:
        for _ in range(80):
            lo = lo - step
            step *= 2.0
            if _volume_compliance(D, P, aug, lo, s)[0] - vol <= 0.0:
                break
    else:
        for _ in range(80):
            hi = hi + step
            step *= 2.0
            if _volume_compliance(D, P, aug, hi, s)[0] - vol >= 0.0:
                break
    for _ in range(200):
        v, c = _volume_compliance(D, P, aug, p, s)
        f = v - vol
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


@njit(cache=True, error_model="numpy", _nrt=False)
def _invert(D, P, aug, vol, s, p_guess, ic):
    """p_r = P(vol): Newton from the linear predictor of the cached previous solution ic = [V_k, p_k, C_k, ok].

    V(p) is strictly increasing; with the predictor one V(p) evaluation usually suffices. The cache only
    seeds the iteration (the result does not depend on it beyond the 1e-7 relative tolerance).
    """
    if ic[3] > 0.0:
        if vol == ic[0]:  # unchanged volume (the Jacobian call at the start of a step): the cached solution
            return ic[1]
        p = ic[1] + (vol - ic[0]) / ic[2]
        if not math.isfinite(p):
            p = p_guess
    else:
        p = p_guess
    for _ in range(8):
        v, c = _volume_compliance(D, P, aug, p, s)
        dp = -(v - vol) / c
        p += dp
        if abs(dp) <= 1e-7 * (1.0 + abs(p)):
            ic[0] = vol
            ic[1] = p
            ic[2] = c
            ic[3] = 1.0
            return p
    p = _invert_bracket(D, P, aug, vol, s, p_guess)
    ic[3] = 0.0
    return p


@njit(cache=True, error_model="numpy")
def clutch_pressure(P, aug, vol, s, p_guess):
    """Invert V(p) (strictly increasing) for p_r: Newton from the guess, bracketed bisection as fallback."""
    D = _new_derived(P, aug)
    ic = np.zeros(4)
    return _invert(D, P, aug, vol, s, p_guess, ic)


@njit(cache=True, inline="always", error_model="numpy")
def _piston(D, P, aug, p, s):
    pe = p - s * D[D_SEAL_SH]
    if pe < D[D_PPRE]:
        return 0.0
    if pe < D[D_PCON]:
        return (P[A_P] * pe - P[F_R0]) * D[D_INV_KR]
    return P[X_C] + (P[A_P] * pe - P[F_R0] - P[K_R] * P[X_C]) * D[D_INV_KRKP]


@njit(cache=True, error_model="numpy")
def piston_position(P, aug, p, s):
    """N13 piston stroke from the clutch pressure (with the seal-friction shift when active)."""
    return _piston(_new_derived(P, aug), P, aug, p, s)


# ------------------------------------------------------------------------------------------------
# right-hand side and Jacobian
# ------------------------------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _metering(D, P, x, pn, pss):
    """N7-N9: supply and tank edge flows, (qs, dqs/ddp, dqs/dA, qt, dqt/ddp, dqt/dA)."""
    a_s = P[W] * max(x, 0.0) + P[A_LEAK]
    a_t = P[W] * max(-x, 0.0) + P[A_LEAK]
    qs, dqs_ddp, dqs_da = _orifice(D, a_s, pss - pn)
    qt, dqt_ddp, dqt_da = _orifice(D, a_t, pn - P[P_T])
    return qs, dqs_ddp, dqs_da, qt, dqt_ddp, dqt_da


@njit(cache=True, error_model="numpy", _nrt=False)
def _rhs(D, P, aug, y, pr, u, ps, f, J, want_jac, side):
    """f = dy/dt (and J = df/dy when want_jac) with precomputed constants D. Returns (Q_s - Q_t, C_cl or 0).

    C_cl(pr) is only evaluated for the Jacobian (the residual does not need it).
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
    pn = y[IX_PV] if line else pr  # pressure of the valve's controlled chamber
    pss = y[IX_PSUP] if sup else ps  # pressure at the valve supply port
    for a in range(NX):
        f[a] = 0.0

    # N1 current filter
    inv_tau = D[D_INV_TAU]
    f[IX_I] = (u - i_f) * inv_tau
    # N2 magnetic force
    g = P[K_B] + x
    ig2 = 1.0 / (g * g)
    fmag = D[D_HKA] * i_f * i_f * ig2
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
        th = math.tanh(v * D[D_INV_VEPS])
        ffr = -fc * th
        dffr_dv = -fc * (1.0 - th * th) * D[D_INV_VEPS]
    # N4 spool motion
    imv = D[D_INV_MV]
    f[IX_X] = v
    f[IX_V] = (fmag - P[A_C] * pc + P[A_D] * pd - P[F_0] - P[K_E] * x - P[C_V] * v + fhs + ffr) * imv
    # N5/N6 sensing chambers
    qc = P[G_C] * (pn - pc)
    qd = P[G_D] * (pn - pd)
    vc = P[V_C] - P[A_C] * x
    vd = P[V_D] + P[A_D] * x
    bc = P[BETA] / vc
    bd = P[BETA] / vd
    f[IX_PC] = bc * (qc + P[A_C] * v)
    f[IX_PD] = bd * (qd - P[A_D] * v)
    # N7-N9 metering
    qs, dqs_ddp, dqs_da, qt, dqt_ddp, dqt_da = _metering(D, P, x, pn, pss)
    # N10 net flow out of the valve chamber towards the clutch
    q_valve = qs - qt
    q_net = qs - qt - qc - qd
    q_leak = aug[AUG_G_LEAK] * pr
    if line:
        ql = y[IX_QL]
        f[IX_PV] = (q_net - ql) * D[D_INV_CV]
        f[IX_QL] = (pn - pr - aug[AUG_R_LINE] * ql) * D[D_INV_IL]
        q_cl = ql - q_leak
    else:
        q_cl = q_net - q_leak
    f[IX_VOL] = q_cl
    if sup:
        f[IX_PSUP] = ((ps - pss) * D[D_INV_RS] - qs) * D[D_INV_CSUP]
    th_s = 0.0
    if seal:
        th_s = math.tanh(q_cl * D[D_INV_QE])
        f[IX_S] = (th_s - s) * D[D_INV_TSEAL]
    if not want_jac:
        return q_valve, 0.0

    for a in range(NX):
        for b in range(NX):
            J[a, b] = 0.0
    c_cl, dc_cl, dv_ds = _compliance(D, P, aug, pr, s)
    # derivative of pr wrt the volume state (and wrt s when the seal hook is on)
    dpr_dvol = 1.0 / c_cl
    dpr_ds = -dv_ds * dpr_dvol
    J[IX_I, IX_I] = -inv_tau
    dfmag_di = 2.0 * D[D_HKA] * i_f * ig2
    dfmag_dx = -2.0 * fmag / g
    J[IX_X, IX_V] = 1.0
    J[IX_V, IX_I] = dfmag_di * imv
    J[IX_V, IX_X] = (dfmag_dx - P[K_E] + dfhs_dx) * imv
    J[IX_V, IX_V] = (-P[C_V] + dfhs_dv + dffr_dv) * imv
    J[IX_V, IX_PC] = -P[A_C] * imv
    J[IX_V, IX_PD] = P[A_D] * imv
    # sensing chambers
    J[IX_PC, IX_X] = bc * P[A_C] / vc * (qc + P[A_C] * v)
    J[IX_PC, IX_V] = bc * P[A_C]
    J[IX_PC, IX_PC] = -bc * P[G_C]
    J[IX_PD, IX_X] = -bd * P[A_D] / vd * (qd - P[A_D] * v)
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
        J[IX_PC, IX_PV] = bc * P[G_C]
        J[IX_PD, IX_PV] = bd * P[G_D]
        icv = D[D_INV_CV]
        J[IX_PV, IX_X] = dqnet_dx * icv
        J[IX_PV, IX_PC] = dqnet_dpc * icv
        J[IX_PV, IX_PD] = dqnet_dpd * icv
        J[IX_PV, IX_PV] = dqnet_dpn * icv
        J[IX_PV, IX_QL] = -icv
        iil = D[D_INV_IL]
        J[IX_QL, IX_PV] = iil
        J[IX_QL, IX_QL] = -aug[AUG_R_LINE] * iil
        J[IX_QL, IX_VOL] = -dpr_dvol * iil
        J[IX_VOL, IX_QL] = 1.0
        J[IX_VOL, IX_VOL] = -aug[AUG_G_LEAK] * dpr_dvol
        if sup:
            J[IX_PV, IX_PSUP] = dqnet_dpss * icv
        if seal:
            J[IX_QL, IX_S] = -dpr_ds * iil
            J[IX_VOL, IX_S] = -aug[AUG_G_LEAK] * dpr_ds
    else:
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
        ics = D[D_INV_CSUP]
        J[IX_PSUP, IX_PSUP] = (-D[D_INV_RS] - dqs_ddp) * ics
        J[IX_PSUP, IX_X] = -(dqs_da * das_dx) * ics
        if line:
            J[IX_PSUP, IX_PV] = dqs_ddp * ics
        else:
            J[IX_PSUP, IX_VOL] = dqs_ddp * dpr_dvol * ics
            if seal:
                J[IX_PSUP, IX_S] = dqs_ddp * dpr_ds * ics
    if seal:
        k = (1.0 - th_s * th_s) * D[D_INV_QE] * D[D_INV_TSEAL]
        # row of s: d tanh(q_cl)/dy = k * dq_cl/dy, where dq_cl/dy is the VOL row of J
        for b in range(NX):
            J[IX_S, b] = k * J[IX_VOL, b]
        J[IX_S, IX_S] += -D[D_INV_TSEAL]
    return q_valve, c_cl


@njit(cache=True, error_model="numpy")
def rhs_jac(P, aug, y, pr, u, ps, f, J, want_jac, side):
    """f = dy/dt at state y (clutch pressure pr = P(V_cl) already solved), J = df/dy when want_jac.

    `side` selects the one-sided derivative of the metering areas at x = 0 (+1 charging, -1
    discharging; 0 = by the sign of x) — only the linearisation asks for a side.
    Returns (Q_s - Q_t, C_cl(pr)) for outputs.
    """
    D = _new_derived(P, aug)
    qv, c_cl = _rhs(D, P, aug, y, pr, u, ps, f, J, want_jac, side)
    if not want_jac:
        c_cl = _compliance(D, P, aug, pr, y[IX_S] if aug[AUG_F_SEAL] > 0.0 else 0.0)[0]
    return qv, c_cl


@njit(cache=True, error_model="numpy", _nrt=False)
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


@njit(cache=True, inline="always", error_model="numpy")
def _inv_scale(y, c_cl, k):
    # 1 / absolute tolerance per state: 1 uA, 1 nm, 1 um/s, 1 Pa, 1 Pa-equivalent of volume, 1e-12 m^3/s
    if k == IX_I:
        return 1.0 / (1e-6 + 1e-6 * abs(y[k]))
    if k == IX_X:
        return 1e9
    if k == IX_V:
        return 1.0 / (1e-6 + 1e-6 * abs(y[k]))
    if k == IX_VOL:
        return 1.0 / max(c_cl, 1e-15)
    if k == IX_QL:
        return 1e10
    if k == IX_S:
        return 1e6
    return 1.0 / (1.0 + 1e-7 * abs(y[k]))


@njit(cache=True, error_model="numpy", _nrt=False)
def _state_ok(P, y):
    for k in range(NX):
        if not math.isfinite(y[k]):
            return ERR_NONFINITE
    if abs(y[IX_X]) > 20.0 * P[X_MAX] or abs(y[IX_PC]) > 1e9 or abs(y[IX_PD]) > 1e9 or abs(y[IX_PV]) > 1e9:
        return ERR_DIVERGED
    return OK


@njit(cache=True, error_model="numpy", _nrt=False)
def _write_outputs(D, P, aug, y, pr, ps, out, k):
    line = aug[AUG_I_LINE] > 0.0
    sup = aug[AUG_R_SUP] > 0.0
    seal = aug[AUG_F_SEAL] > 0.0
    s = y[IX_S] if seal else 0.0
    pn = y[IX_PV] if line else pr
    pss = y[IX_PSUP] if sup else ps
    qs, _, _, qt, _, _ = _metering(D, P, y[IX_X], pn, pss)
    out[OUT_P_CLUTCH, k] = pr
    out[OUT_P_REDUCED, k] = pn
    out[OUT_X, k] = y[IX_X]
    out[OUT_XP, k] = _piston(D, P, aug, pr, s)
    out[OUT_Q, k] = qs - qt
    out[OUT_I, k] = y[IX_I]
    out[OUT_V, k] = y[IX_V]
    out[OUT_PC, k] = y[IX_PC]
    out[OUT_PD, k] = y[IX_PD]
    out[OUT_PSUP, k] = pss


@njit(cache=True, error_model="numpy")
def rhs_pressure_form(P, aug, z, u, ps, f6, J6):
    """The reference's six equations with p_r itself as the sixth state (dp_r/dt = Q_in / C_cl(p_r)).

    Used by the Radau reference solver and the linearisation; nominal plant only (aug hooks off except
    spool friction/leakage, which do not add states). Returns nothing; fills f6 (6,) and J6 (6, 6).
    """
    rhs_pressure_form_side(P, aug, z, u, ps, f6, J6, 0)


@njit(cache=True, error_model="numpy")
def rhs_pressure_form_side(P, aug, z, u, ps, f6, J6, side):
    """rhs_pressure_form with the one-sided metering-area derivative `side` (+1 charging, -1 discharging,
    0 by the sign of x) — the linearisation's charging/discharging Jacobians."""
    D = _new_derived(P, aug)
    y = np.zeros(NX)
    f = np.zeros(NX)
    J = np.zeros((NX, NX))
    for k in range(5):
        y[k] = z[k]
    pr = z[5]
    y[IX_VOL] = _volume_compliance(D, P, aug, pr, 0.0)[0]
    _, c_cl = _rhs(D, P, aug, y, pr, u, ps, f, J, True, side)
    _, dc, _ = _compliance(D, P, aug, pr, 0.0)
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


# ------------------------------------------------------------------------------------------------
# the plant-protocol functions (signatures: core/integrator.py SIGS)
# ------------------------------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _pressure(D, P, aug, y, ws):
    """p_r = P(V_cl) with the cached predictor; remembers the solution as the next fallback guess."""
    s = y[IX_S] if aug[AUG_F_SEAL] > 0.0 else 0.0
    pr = _invert(D, P, aug, y[IX_VOL], s, ws[WS_PR], ws[WS_IC : WS_IC + 4])
    ws[WS_PR] = pr
    return pr


@njit(SIGS["derive"], cache=True, error_model="numpy", _nrt=False)
def derive(P, aug, D):
    _derive(P, aug, D)


@njit(SIGS["rhs"], cache=True, error_model="numpy", _nrt=False)
def rhs(P, D, aug, t, y, u, f, J, want_jac, ws):
    pr = _pressure(D, P, aug, y, ws)
    _, c_cl = _rhs(D, P, aug, y, pr, u[0], u[1], f, J, want_jac, 0)
    if want_jac:
        ws[WS_CCL] = c_cl


@njit(SIGS["outputs"], cache=True, error_model="numpy", _nrt=False)
def outputs(P, D, aug, t, y, u, out, k, ws):
    _write_outputs(D, P, aug, y, _pressure(D, P, aug, y, ws), u[1], out, k)


@njit(SIGS["scales"], cache=True, error_model="numpy", _nrt=False)
def scales(P, D, aug, y, isc, ws):
    c_cl = ws[WS_CCL]
    for k in range(NX):
        isc[k] = _inv_scale(y, c_cl, k)


@njit(SIGS["active"], cache=True, error_model="numpy", _nrt=False)
def active(P, aug, act):
    return active_states(aug, act)


@njit(SIGS["rest"], cache=True, error_model="numpy", _nrt=False)
def rest(P, D, aug, u, y, ws):
    # the reference's start point: i_f = 0, spool on the discharging stop, v = 0, pressures 0
    for k in range(NX):
        y[k] = 0.0
    y[IX_X] = -P[X_MAX] - P[F_0] / P[K_STOP]
    y[IX_VOL] = _volume_compliance(D, P, aug, 0.0, 0.0)[0]
    if aug[AUG_R_SUP] > 0.0:
        y[IX_PSUP] = u[1]
    ws[WS_IC + 3] = 0.0
    ws[WS_PR] = 0.0


@njit(SIGS["check"], cache=True, error_model="numpy", _nrt=False)
def check(P, D, aug, y):
    return _state_ok(P, y)
