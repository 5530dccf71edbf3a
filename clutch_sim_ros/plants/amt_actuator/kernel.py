"""The AMT clutch actuator's compiled physics (seed 004 §2.1.1 and §2.2): pressure control valve + clutch cylinder.

State vector (NX = 8):

    0 i_f    coil current [A] (current-controlled driver, lag tau_i)
    1 x      plunger position [m] (+: towards the supply edge, "left" in the seed)
    2 v      plunger velocity [m/s]
    3 z      plunger friction bristle deflection [m] (LuGre; inactive when F_s_pl = 0)
    4 p_sen  sensing-chamber pressure [Pa]
    5 p      cylinder pressure [Pa] (valve output port + feed line + cylinder, seed eq. 10)
    6 s      piston position [m]
    7 v_p    piston velocity [m/s]

Inputs u = [coil current command [A], supply pressure [Pa]]; hooks aug = [F_coulomb, v_eps, G_leak].

Equations (docs/plants/amt_actuator.md gives them with the seed's numbering):

    di/dt   = (i_cmd - i) / tau_i,   i_e = i + A_d sin(2 pi f_d t)                          (dither)
    F_mag   = 1/2 i_e^2 dL/dx + c i_e                                                    seed eq. 2
    m v'    = F_mag + p_s A_s - p_r A_r - p A_0 - p_sen A_sl - k x - F_spring0 - F_fr + F_stop  seed eq. 2
    F_fr    = sigma0 z + sigma1 z' + b v,  z' = v - sigma0 |v| z / g(v),
              g(v) = F_c + (F_s - F_c) exp(-(v / v_s)^2)     (LuGre: in steady sliding F_fr = sign(v) g(v) + b v,
                                                              the seed's Coulomb + Stribeck + proportional terms)
    q_in    = Cd A_in(x) sqrt(2/rho) dp / (dp^2 + dp_tr^2)^(1/4)   dp = p_s - p          seed eq. 6
    q_out   = the same with A_out(x), dp = p - p_r;  A_in = w eps sp((x - x_ov) / eps), A_out = w eps sp((-x - x_ov) / eps)
    p_sen'  = beta_sen / (V_sen - A_sl x) (G_sen (p - p_sen) + A_sl v)
    p'      = K / (V_0 + A_p s) (q_in - q_out - G_leak (p - p_r) - G_sen (p - p_sen) - A_p v_p)   seed eq. 10
    m_p v_p' = p A_p - F_fp(v_p) - F(s) + F_stop,p                                        seed eq. 9
    F(s)    = F_ret0 + k_ret s + F_scale * table(s - s_free)  (C1 cubic Hermite through the table)

All switches are smooth (softplus/sigmoid edges and stops, tanh friction direction, regularised |v|), so the
implicit integrator sees no discontinuity; the analytic Jacobian is checked against finite differences
(test/plants/test_amt_actuator.py).
"""

from __future__ import annotations

import math

from numba import njit

from ...core.integrator import ERR_DIVERGED, ERR_NONFINITE, OK, SIGS
from .params import DISK_SPRING_NODES, PARAMS

_IX = {p.name: k for k, p in enumerate(PARAMS)}
NPARAM = len(PARAMS)
RHO, K_OIL, BETA_SEN, C_D, DP_TR = _IX["rho"], _IX["K_oil"], _IX["beta_sen"], _IX["C_d"], _IX["dp_tr"]
TAU_I, C_MAG, DL_DX, DITHER_AMP, DITHER_FREQ = (
    _IX["tau_i"],
    _IX["c_mag"],
    _IX["dL_dx"],
    _IX["dither_amp"],
    _IX["dither_freq"],
)
M_PL, K_PL, F_SPRING0, A_S, A_R, A_0, A_SL = (
    _IX["m_pl"],
    _IX["k_pl"],
    _IX["F_spring0"],
    _IX["A_s"],
    _IX["A_r"],
    _IX["A_0"],
    _IX["A_sl"],
)
X_OV = _IX["x_ov"]
V_SEN, G_SEN, W_PL, X_EPS, X_PL_MAX, K_STOP_PL, D_STOP_PL = (
    _IX["V_sen"],
    _IX["G_sen"],
    _IX["w_pl"],
    _IX["x_eps"],
    _IX["x_pl_max"],
    _IX["K_stop_pl"],
    _IX["D_stop_pl"],
)
F_C_PL, F_S_PL, V_S_PL, B_PL, SIGMA0, SIGMA1, V_REG = (
    _IX["F_c_pl"],
    _IX["F_s_pl"],
    _IX["v_s_pl"],
    _IX["b_pl"],
    _IX["sigma0_pl"],
    _IX["sigma1_pl"],
    _IX["v_reg"],
)
A_P, M_P, F_C_P, F_S_P, V_S_P, B_P, V_EPS_P = (
    _IX["A_p"],
    _IX["m_p"],
    _IX["F_c_p"],
    _IX["F_s_p"],
    _IX["v_s_p"],
    _IX["b_p"],
    _IX["v_eps_p"],
)
S_MAX, K_STOP_P, D_STOP_P, S_EPS, V_0 = _IX["s_max"], _IX["K_stop_p"], _IX["D_stop_p"], _IX["s_eps"], _IX["V_0"]
F_RET0, K_RET, S_FREE, F_DS1, F_DS_SCALE = (
    _IX["F_ret0"],
    _IX["k_ret"],
    _IX["s_free"],
    _IX["F_ds_01"],
    _IX["F_ds_scale"],
)
P_TANK, P_S_NOM = _IX["p_tank"], _IX["p_s_nominal"]

# ---- hooks (order = AmtActuator.hooks) ----
AUG_F_COULOMB, AUG_V_EPS, AUG_G_LEAK = range(3)
NAUG = 3

NX = 8
IX_I, IX_X, IX_V, IX_Z, IX_PS, IX_P, IX_S, IX_VP = range(NX)

# outputs (order = AmtActuator.outputs)
OUT_P, OUT_S, OUT_Q, OUT_X, OUT_V, OUT_PS, OUT_I, OUT_FFR, OUT_VP, OUT_FCNT, OUT_PSUP = range(11)
NOUT = 11

# ---- derived constants ----
NT = DISK_SPRING_NODES + 1  # table nodes including F(0) = 0 at contact
(
    D_KOR,
    D_DPTR2,
    D_INV_TAU,
    D_INV_MPL,
    D_INV_MP,
    D_W2PI,
    D_INV_VS2,
    D_INV_VSP2,
    D_INV_VEPS,
    D_INV_VEPSP,
    D_INV_XEPS,
    D_INV_SEPS,
    D_DU,
    D_INV_DU,
    D_VREG2,
) = range(15)
D_F = 15  # [D_F, D_F + NT): table values (scaled), then NT slopes [N/m]
D_M = D_F + NT
ND = D_M + NT
NWS = 1


# ------------------------------------------------------------------------------------------------
# smooth switches
# ------------------------------------------------------------------------------------------------
@njit(cache=True, inline="always", error_model="numpy")
def _sp_sig(z):
    """(softplus(z), sigmoid(z)), overflow-safe; exact to 1e-17 beyond |z| > 40."""
    if z > 40.0:
        return z, 1.0
    if z < -40.0:
        return 0.0, 0.0
    e = math.exp(-abs(z))
    sg = 1.0 / (1.0 + e) if z >= 0.0 else e / (1.0 + e)
    return max(z, 0.0) + math.log1p(e), sg


@njit(cache=True, inline="always", error_model="numpy")
def _stops(pos, vel, lo, hi, k, d, inv_w):
    """Smooth two-sided stop: (force, dF/dpos, dF/dvel); softplus penetration of width 1/inv_w, damping on contact."""
    w = 1.0 / inv_w
    sp_lo, sg_lo = _sp_sig((lo - pos) * inv_w)
    sp_hi, sg_hi = _sp_sig((pos - hi) * inv_w)
    force = k * w * (sp_lo - sp_hi) - d * vel * (sg_lo + sg_hi)
    dsg = (sg_hi * (1.0 - sg_hi) - sg_lo * (1.0 - sg_lo)) * inv_w
    return force, -k * (sg_lo + sg_hi) - d * vel * dsg, -d * (sg_lo + sg_hi)


@njit(cache=True, inline="always", error_model="numpy")
def _orifice(D, area, dp):
    """Two-regime orifice (seed eq. 6, laminar below dp_tr): (q, dq/ddp, dq/dA)."""
    s = dp * dp + D[D_DPTR2]
    kr = D[D_KOR] / math.sqrt(math.sqrt(s))
    return kr * area * dp, kr * area * (0.5 * dp * dp + D[D_DPTR2]) / s, kr * dp


@njit(cache=True, inline="always", error_model="numpy")
def _metering(D, P, x):
    """Supply and release edge areas and their x-derivatives: (A_in, dA_in/dx, A_out, dA_out/dx)."""
    ie = D[D_INV_XEPS]
    we = P[W_PL] * P[X_EPS]
    sp_in, sg_in = _sp_sig((x - P[X_OV]) * ie)
    sp_out, sg_out = _sp_sig((-x - P[X_OV]) * ie)
    return we * sp_in, P[W_PL] * sg_in, we * sp_out, -P[W_PL] * sg_out


@njit(cache=True, inline="always", error_model="numpy")
def _counterforce(D, P, s):
    """Clutch counterforce F(s) (seed eq. 9) and dF/ds: preload spring + C1 Hermite through the disk-spring table."""
    f = P[F_RET0] + P[K_RET] * s
    df = P[K_RET]
    u = s - P[S_FREE]
    if u <= 0.0:
        return f, df
    du = D[D_DU]
    j = int(u * D[D_INV_DU])
    if j >= NT - 1:  # beyond the table: linear with the end slope (the end stop takes over)
        fe = D[D_F + NT - 1]
        me = D[D_M + NT - 1]
        return f + fe + me * (u - (NT - 1) * du), df + me
    tau = u * D[D_INV_DU] - j
    t2 = tau * tau
    t3 = t2 * tau
    f0 = D[D_F + j]
    f1 = D[D_F + j + 1]
    m0 = D[D_M + j] * du
    m1 = D[D_M + j + 1] * du
    val = (2 * t3 - 3 * t2 + 1) * f0 + (t3 - 2 * t2 + tau) * m0 + (-2 * t3 + 3 * t2) * f1 + (t3 - t2) * m1
    dval = (
        (6 * t2 - 6 * tau) * f0 + (3 * t2 - 4 * tau + 1) * m0 + (-6 * t2 + 6 * tau) * f1 + (3 * t2 - 2 * tau) * m1
    ) * D[D_INV_DU]
    return f + val, df + dval


@njit(cache=True, inline="always", error_model="numpy")
def _lugre(P, D, v, z, friction):
    """Plunger friction F = sigma0 z + sigma1 z' + b v, z' = v - sigma0 |v| z / g(v) (LuGre; Stribeck curve g).

    Returns (F, z', dF/dv, dF/dz, dz'/dv, dz'/dz); without friction only the viscous part (z' = 0)."""
    if not friction:
        return P[B_PL] * v, 0.0, P[B_PL], 0.0, 0.0, 0.0
    ev = math.exp(-v * v * D[D_INV_VS2])
    g = P[F_C_PL] + (P[F_S_PL] - P[F_C_PL]) * ev
    dg = -2.0 * v * D[D_INV_VS2] * (P[F_S_PL] - P[F_C_PL]) * ev
    a = math.sqrt(v * v + D[D_VREG2])  # regularised |v|
    zd = v - P[SIGMA0] * a * z / g
    dz_dv = 1.0 - P[SIGMA0] * z * (v / a * g - a * dg) / (g * g)
    dz_dz = -P[SIGMA0] * a / g
    return (
        P[SIGMA0] * z + P[SIGMA1] * zd + P[B_PL] * v,
        zd,
        P[SIGMA1] * dz_dv + P[B_PL],
        P[SIGMA0] + P[SIGMA1] * dz_dz,
        dz_dv,
        dz_dz,
    )


@njit(cache=True, error_model="numpy", _nrt=False)
def _derive(P, aug, D):
    D[D_KOR] = P[C_D] * math.sqrt(2.0 / P[RHO])
    D[D_DPTR2] = P[DP_TR] * P[DP_TR]
    D[D_INV_TAU] = 1.0 / P[TAU_I]
    D[D_INV_MPL] = 1.0 / P[M_PL]
    D[D_INV_MP] = 1.0 / P[M_P]
    D[D_W2PI] = 2.0 * math.pi * P[DITHER_FREQ]
    D[D_INV_VS2] = 1.0 / (P[V_S_PL] * P[V_S_PL])
    D[D_INV_VSP2] = 1.0 / (P[V_S_P] * P[V_S_P])
    D[D_INV_VEPS] = 1.0 / (aug[AUG_V_EPS] if aug[AUG_V_EPS] > 0.0 else 1e-3)
    D[D_INV_VEPSP] = 1.0 / P[V_EPS_P]
    D[D_INV_XEPS] = 1.0 / P[X_EPS]
    D[D_INV_SEPS] = 1.0 / P[S_EPS]
    du = (P[S_MAX] - P[S_FREE]) / (NT - 1)
    D[D_DU] = du
    D[D_INV_DU] = 1.0 / du
    D[D_VREG2] = P[V_REG] * P[V_REG]
    D[D_F] = 0.0
    for k in range(1, NT):
        D[D_F + k] = P[F_DS_SCALE] * P[F_DS1 + k - 1]
    # slopes: 0 at contact (C1 onset), central differences inside, one-sided at the end
    D[D_M] = 0.0
    for k in range(1, NT - 1):
        D[D_M + k] = (D[D_F + k + 1] - D[D_F + k - 1]) / (2.0 * du)
    D[D_M + NT - 1] = (D[D_F + NT - 1] - D[D_F + NT - 2]) / du


# ------------------------------------------------------------------------------------------------
# right-hand side and Jacobian
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", _nrt=False)
def _rhs(P, D, aug, t, y, i_cmd, p_s, f, J, want_jac):
    """f = dy/dt and, when want_jac, J = df/dy. Returns (q_in - q_out, plunger friction force)."""
    i = y[IX_I]
    x = y[IX_X]
    v = y[IX_V]
    z = y[IX_Z]
    ps = y[IX_PS]
    p = y[IX_P]
    s = y[IX_S]
    vp = y[IX_VP]
    pt = P[P_TANK]
    friction = P[F_S_PL] > 0.0

    # coil current and magnetic force (seed eq. 2), dither on the current
    f[IX_I] = (i_cmd - i) * D[D_INV_TAU]
    ie = i + P[DITHER_AMP] * math.sin(D[D_W2PI] * t)
    fmag = 0.5 * P[DL_DX] * ie * ie + P[C_MAG] * ie
    dfmag_di = P[DL_DX] * ie + P[C_MAG]

    # plunger friction: LuGre bristle (stick band |F| < F_s in presliding), Coulomb + Stribeck + viscous
    ffr, zd, dffr_dv, dffr_dz, dz_dv, dz_dz = _lugre(P, D, v, z, friction)
    f[IX_Z] = zd
    # hook: extra Coulomb friction (catalogue spool_friction), F = F_c tanh(v / v_eps)
    fch = aug[AUG_F_COULOMB]
    dfh_dv = 0.0
    if fch > 0.0:
        th = math.tanh(v * D[D_INV_VEPS])
        ffr += fch * th
        dfh_dv = fch * (1.0 - th * th) * D[D_INV_VEPS]
    fst, dfst_dx, dfst_dv = _stops(x, v, -P[X_PL_MAX], P[X_PL_MAX], P[K_STOP_PL], P[D_STOP_PL], D[D_INV_XEPS])
    imp = D[D_INV_MPL]
    f[IX_X] = v
    f[IX_V] = (
        fmag + p_s * P[A_S] - pt * P[A_R] - p * P[A_0] - ps * P[A_SL] - P[K_PL] * x - P[F_SPRING0] - ffr + fst
    ) * imp

    # sensing chamber
    vsen = P[V_SEN] - P[A_SL] * x
    bs = P[BETA_SEN] / vsen
    qsen = P[G_SEN] * (p - ps)
    f[IX_PS] = bs * (qsen + P[A_SL] * v)

    # valve flow (seed eq. 6) and cylinder pressure build-up (seed eq. 10)
    a_in, da_in, a_out, da_out = _metering(D, P, x)
    q_in, qin_dp, qin_da = _orifice(D, a_in, p_s - p)
    q_out, qout_dp, qout_da = _orifice(D, a_out, p - pt)
    g_leak = aug[AUG_G_LEAK]
    vol = P[V_0] + P[A_P] * s
    kv = P[K_OIL] / vol
    q_net = q_in - q_out - g_leak * (p - pt) - qsen - P[A_P] * vp
    f[IX_P] = kv * q_net

    # piston (seed eq. 9): pressure force, seal friction (Stribeck, tanh stick band), counterforce F(s), stops
    evp = math.exp(-vp * vp * D[D_INV_VSP2])
    gp = P[F_C_P] + (P[F_S_P] - P[F_C_P]) * evp
    dgp = -2.0 * vp * D[D_INV_VSP2] * (P[F_S_P] - P[F_C_P]) * evp
    thp = math.tanh(vp * D[D_INV_VEPSP])
    ffp = gp * thp + P[B_P] * vp
    fcnt, dfcnt = _counterforce(D, P, s)
    fsp, dfsp_ds, dfsp_dv = _stops(s, vp, 0.0, P[S_MAX], P[K_STOP_P], P[D_STOP_P], D[D_INV_SEPS])
    imm = D[D_INV_MP]
    f[IX_S] = vp
    f[IX_VP] = (p * P[A_P] - ffp - fcnt + fsp) * imm
    if not want_jac:
        return q_in - q_out, ffr

    for r in range(NX):
        for c in range(NX):
            J[r, c] = 0.0
    J[IX_I, IX_I] = -D[D_INV_TAU]
    J[IX_X, IX_V] = 1.0
    J[IX_V, IX_I] = dfmag_di * imp
    J[IX_V, IX_X] = (-P[K_PL] + dfst_dx) * imp
    J[IX_V, IX_V] = (-dffr_dv - dfh_dv + dfst_dv) * imp
    J[IX_V, IX_PS] = -P[A_SL] * imp
    J[IX_V, IX_P] = -P[A_0] * imp
    if friction:
        J[IX_V, IX_Z] = -dffr_dz * imp
        J[IX_Z, IX_V] = dz_dv
        J[IX_Z, IX_Z] = dz_dz
    J[IX_PS, IX_X] = bs * P[A_SL] / vsen * (qsen + P[A_SL] * v)
    J[IX_PS, IX_V] = bs * P[A_SL]
    J[IX_PS, IX_PS] = -bs * P[G_SEN]
    J[IX_PS, IX_P] = bs * P[G_SEN]
    J[IX_P, IX_X] = kv * (qin_da * da_in - qout_da * da_out)
    J[IX_P, IX_PS] = kv * P[G_SEN]
    J[IX_P, IX_P] = kv * (-qin_dp - qout_dp - g_leak - P[G_SEN])
    J[IX_P, IX_S] = -f[IX_P] * P[A_P] / vol
    J[IX_P, IX_VP] = -kv * P[A_P]
    J[IX_S, IX_VP] = 1.0
    J[IX_VP, IX_P] = P[A_P] * imm
    J[IX_VP, IX_S] = (-dfcnt + dfsp_ds) * imm
    J[IX_VP, IX_VP] = (-(dgp * thp + gp * (1.0 - thp * thp) * D[D_INV_VEPSP]) - P[B_P] + dfsp_dv) * imm
    return q_in - q_out, ffr


# ------------------------------------------------------------------------------------------------
# the plant-protocol functions (signatures: core/integrator.py SIGS)
# ------------------------------------------------------------------------------------------------
@njit(SIGS["derive"], cache=True, error_model="numpy", _nrt=False)
def derive(P, aug, D):
    _derive(P, aug, D)


@njit(SIGS["rhs"], cache=True, error_model="numpy", _nrt=False)
def rhs(P, D, aug, t, y, u, f, J, want_jac, ws):
    _rhs(P, D, aug, t, y, u[0], u[1], f, J, want_jac)


@njit(SIGS["outputs"], cache=True, error_model="numpy", _nrt=False)
def outputs(P, D, aug, t, y, u, out, k, ws):
    fcnt = _counterforce(D, P, y[IX_S])[0]
    a_in, _, a_out, _ = _metering(D, P, y[IX_X])
    q_in = _orifice(D, a_in, u[1] - y[IX_P])[0]
    q_out = _orifice(D, a_out, y[IX_P] - P[P_TANK])[0]
    ffr = _lugre(P, D, y[IX_V], y[IX_Z], P[F_S_PL] > 0.0)[0]
    out[OUT_P, k] = y[IX_P]
    out[OUT_S, k] = y[IX_S]
    out[OUT_Q, k] = q_in - q_out
    out[OUT_X, k] = y[IX_X]
    out[OUT_V, k] = y[IX_V]
    out[OUT_PS, k] = y[IX_PS]
    out[OUT_I, k] = y[IX_I]
    out[OUT_FFR, k] = ffr
    out[OUT_VP, k] = y[IX_VP]
    out[OUT_FCNT, k] = fcnt
    out[OUT_PSUP, k] = u[1]


@njit(SIGS["scales"], cache=True, error_model="numpy", _nrt=False)
def scales(P, D, aug, y, isc, ws):
    # 1 / absolute tolerance: 1 uA, 1 nm, 1 um/s, 0.1 nm bristle, 1 Pa, 1 nm, 1 um/s (plus a relative part)
    isc[IX_I] = 1.0 / (1e-6 + 1e-6 * abs(y[IX_I]))
    isc[IX_X] = 1e9
    isc[IX_V] = 1.0 / (1e-6 + 1e-6 * abs(y[IX_V]))
    isc[IX_Z] = 1e10
    isc[IX_PS] = 1.0 / (1.0 + 1e-7 * abs(y[IX_PS]))
    isc[IX_P] = 1.0 / (1.0 + 1e-7 * abs(y[IX_P]))
    isc[IX_S] = 1e9
    isc[IX_VP] = 1.0 / (1e-6 + 1e-6 * abs(y[IX_VP]))


@njit(SIGS["active"], cache=True, error_model="numpy", _nrt=False)
def active(P, aug, act):
    n = 0
    for k in range(NX):
        if k == IX_Z and not P[F_S_PL] > 0.0:
            continue
        act[n] = k
        n += 1
    return n


@njit(SIGS["rest"], cache=True, error_model="numpy", _nrt=False)
def rest(P, D, aug, u, y, ws):
    # coil off, plunger on the release-side stop (the preload vents the cylinder), tank pressure, piston home
    for k in range(NX):
        y[k] = 0.0
    y[IX_X] = -P[X_PL_MAX]
    y[IX_PS] = P[P_TANK]
    y[IX_P] = P[P_TANK]


@njit(SIGS["check"], cache=True, error_model="numpy", _nrt=False)
def check(P, D, aug, y):
    for k in range(NX):
        if not math.isfinite(y[k]):
            return ERR_NONFINITE
    if abs(y[IX_X]) > 20.0 * P[X_PL_MAX] or abs(y[IX_P]) > 1e9 or abs(y[IX_PS]) > 1e9:
        return ERR_DIVERGED
    if y[IX_S] < -0.5 * P[S_MAX] or y[IX_S] > 1.5 * P[S_MAX]:
        return ERR_DIVERGED
    return OK
