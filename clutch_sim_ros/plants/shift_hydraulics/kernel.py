"""Seed 002's shift hydraulic system (Watechagit & Srinivasan, SAE 2001): compiled physics and the seven
plant-protocol functions (signatures: core/integrator.py SIGS).

State vector (NX = 56): four clutch blocks of 13 states (LR, 2ND, UD, OD), then the four shared
line-pressure states last, so the Jacobian is block diagonal with a bordered last block and the LU's zero
multipliers skip whole blocks:

    block k (offset 13 k):  0 phi    solenoid flux [Wb]            (switched PWM only)
                            1 x_s    plunger displacement [m]      (switched PWM only)
                            2 v_s    plunger velocity [m/s]        (switched PWM only)
                            3 p_cmd  command-chamber pressure [Pa]
                            4 x_v    control-valve spool [m] (+ opens line -> feed, - opens feed -> exhaust)
                            5 v_v    control-valve spool velocity [m/s]
                            6 p_f    feeding-chamber pressure [Pa]
                            7 p_c    clutch + accumulator node pressure [Pa]
                            8 x_c    clutch piston [m]          9 v_c  its velocity [m/s]
                           10 x_a    accumulator piston [m]    11 v_a  its velocity [m/s]
                           12 p_lag  command pressure of the fixed-lag model [Pa] (solenoid_model = 0 only)
    shared (offset 52):     0 p_line line pressure [Pa]   1 x_rv regulator spool [m]   2 v_rv   3 p_B [Pa]

Inputs u = [duty_LR, duty_2ND, duty_UD, duty_OD, n_pump]. With `pwm_switched` = 0 (default) the solenoid's
flux and plunger are replaced by their PWM-cycle average (the plunger rests on one stop or the other, the
stops' share of the cycle is the duty corrected by the coil's pull-in and drop-out delays, see
docs/plants/shift_hydraulics.md): the 12 solenoid states are then inactive and 40 states are integrated
(44 with solenoid_model = 0, whose fixed-lag command pressures add one state per clutch).
"""

from __future__ import annotations

import math

from numba import njit

from ...core.integrator import ERR_DIVERGED, ERR_NONFINITE, OK, SIGS

CLUTCHES = ("LR", "2ND", "UD", "OD")
NCL = 4

# ---- parameter vector layout: the shared parameters, then the per-clutch block for each clutch ----
SHARED_NAMES = (
    "rho",
    "mu",
    "beta",
    "delta_lam",
    "eps_lift",
    "K_stop",
    "D_stop",
    "eps_stop",
    "pwm_freq",
    "pwm_switched",
    "V_bat",
    "R_coil",
    "N_coil",
    "A_pole",
    "g_res",
    "x_sol_max",
    "m_sol",
    "B_sol",
    "K_sol",
    "F_sol0",
    "d_sol_in",
    "d_sol_ex",
    "Cd_sol",
    "V_cmd",
    "A_cmd",
    "A_fb",
    "m_pcv",
    "K_pcv",
    "F_pcv0",
    "w_pcv",
    "x_pcv_max",
    "V_feed",
    "theta_jet",
    "d_inc",
    "m_c",
    "K_c",
    "F_c0",
    "V_c0",
    "K_pack",
    "D_pack",
    "A_a",
    "m_a",
    "K_a",
    "F_a0",
    "x_a_max",
    "D_pump",
    "C_pump_leak",
    "n_pump_nominal",
    "V_line",
    "m_rv",
    "B_rv",
    "K_rv",
    "F_rv_ini",
    "dA_B",
    "dA_C",
    "dA_D",
    "w_ex1",
    "x_ex1",
    "w_ex2",
    "x_ex2",
    "C_ex1",
    "C_ex2",
    "x_rv_max",
    "V_B",
    "d_B",
    "C_rvB",
    "A_sw_OD",
    "A_sw_line",
    "A_sw_B",
    "dp_sw",
    "solenoid_model",
    "tau_cmd_lag",
)
CLUTCH_NAMES = ("A_c", "x_c_max", "B_c", "B_a", "Cd_inc", "Cd_inf", "Cd_exf", "B_pcv")
NSH = len(SHARED_NAMES)
NPC = len(CLUTCH_NAMES)
NPARAM = NSH + NCL * NPC

(
    RHO,
    MU,
    BETA,
    DELTA,
    EPS_LIFT,
    K_STOP,
    D_STOP,
    EPS_STOP,
    PWM_F,
    PWM_SW,
    V_BAT,
    R_COIL,
    N_COIL,
    A_POLE,
    G_RES,
    XS_MAX,
    M_SOL,
    B_SOL,
    K_SOL,
    F_SOL0,
    D_SIN,
    D_SEX,
    CD_SOL,
    V_CMD,
    A_CMD,
    A_FB,
    M_PCV,
    K_PCV,
    F_PCV0,
    W_PCV,
    XV_MAX,
    V_FEED,
    THETA,
    D_INC,
    M_C,
    K_C,
    F_C0,
    V_C0,
    K_PACK,
    D_PACK,
    A_A,
    M_A,
    K_A,
    F_A0,
    XA_MAX,
    D_PUMP,
    C_PLEAK,
    N_PUMP_NOM,
    V_LINE,
    M_RV,
    B_RV,
    K_RV,
    F_RV0,
    DA_B,
    DA_C,
    DA_D,
    W_EX1,
    X_EX1,
    W_EX2,
    X_EX2,
    C_EX1,
    C_EX2,
    XRV_MAX,
    V_B,
    D_B,
    C_RVB,
    A_SW_OD,
    A_SW_L,
    A_SW_B,
    DP_SW,
    SOL_MODEL,
    TAU_CMD,
) = range(NSH)
# per-clutch offsets inside a clutch block (absolute index: NSH + NPC * k + offset)
C_AC, C_XCM, C_BC, C_BA, C_CDINC, C_CDINF, C_CDEXF, C_BPCV = range(NPC)

# ---- states ----
NB = 13
NX = NCL * NB + 4
S_PHI, S_XS, S_VS, S_PCMD, S_XV, S_VV, S_PF, S_PC, S_XC, S_VC, S_XA, S_VA, S_PLAG = range(NB)
SH = NCL * NB
S_PL, S_XRV, S_VRV, S_PB = SH, SH + 1, SH + 2, SH + 3
OD = 3

# ---- hooks (order = ShiftHydraulics.hooks) ----
AUG_SOL_SHARE = 0
NAUG = 1

# ---- inputs and outputs ----
U_NPUMP = 4
NOUT = 4 + 1 + 4 + 4 + 4 + 4
O_PC, O_PL, O_PCMD, O_XC, O_XA, O_ISOL = 0, 4, 5, 9, 13, 17

# ---- derived constants ----
(
    D_KL,
    D_SQ2R,
    D_IMS,
    D_IMPCV,
    D_IMC,
    D_IMA,
    D_IMRV,
    D_BCMD,
    D_BFEED,
    D_BLINE,
    D_BB,
    D_KPHI,
    D_IMUA,
    D_AIN,
    D_DHIN,
    D_AB,
    D_DHB,
    D_COS2,
    D_SH_ON,
    D_SH_LO,
    D_SH_HI,
    D_DMIN,
    D_DMAX,
    D_PISIN,
    D_PISEX,
    D_XON,
    D_XOFF,
) = range(27)
ND = 27
NWS = 1


# ------------------------------------------------------------------------------------------------
# building blocks: two-regime orifice (seed eq. 48), smooth lift, smooth stops
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy")
def orifice(cd, area, dh, dp, D):
    """Seed eq. 48: laminar Q = 2 delta^2 Dh A dp / mu below the transition, turbulent Q = Cd A sqrt(2|dp|/rho)
    above; the transition is where the two laws meet (Re_tr = (Cd/delta)^2 = 9.3 for Cd 0.61, the seed's 10),
    so Q is continuous and the slope finite at dp = 0. Returns q, dq/ddp, dq/darea, dq/ddh."""
    kl = D[D_KL]
    lam = kl * dh
    turb = cd * D[D_SQ2R]
    # |dp| <= dp_tr  <=>  lam sqrt|dp| <= turb
    adp = abs(dp)
    if lam * lam * adp <= turb * turb:
        return lam * area * dp, lam * area, lam * dp, kl * area * dp
    s = math.sqrt(adp)
    q = turb * area * s
    if dp < 0.0:
        q = -q
    return q, 0.5 * turb * area / s, q / area, 0.0


@njit(cache=True, error_model="numpy")
def port(cd, w, h, dp, P, D):
    """A metering edge of width w opened by lift h (smoothed positive part, the leak gap eps/2 at h = 0):
    area w h_e, hydraulic diameter 2 h_e. Returns q, dq/ddp, dq/dh."""
    eps = P[EPS_LIFT]
    r = math.sqrt(h * h + eps * eps)
    he = 0.5 * (h + r)
    dhe = 0.5 * (1.0 + h / r)
    q, qp, qa, qd = orifice(cd, w * he, 2.0 * he, dp, D)
    return q, qp, (qa * w + 2.0 * qd) * dhe


@njit(cache=True, error_model="numpy")
def _soft(e, eps):
    r = math.sqrt(e * e + eps * eps)
    return 0.5 * (e + r), 0.5 * (1.0 + e / r), 0.5 * eps * eps / (r * r * r)


@njit(cache=True, error_model="numpy")
def stops(x, v, lo, hi, k, c, eps):
    """Smooth stop force at lo and hi (spring k, damper c weighted by the smooth contact): F, dF/dx, dF/dv."""
    p1, s1, c1 = _soft(x - hi, eps)
    p2, s2, c2 = _soft(lo - x, eps)
    F = -k * p1 - c * v * s1 + k * p2 - c * v * s2
    return F, -k * s1 - c * v * c1 - k * s2 + c * v * c2, -c * (s1 + s2)


# ------------------------------------------------------------------------------------------------
# derived constants
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", _nrt=False)
def _derive(P, D):
    mu0 = 4e-7 * math.pi
    D[D_KL] = 2.0 * P[DELTA] * P[DELTA] / P[MU]
    D[D_SQ2R] = math.sqrt(2.0 / P[RHO])
    D[D_IMS] = 1.0 / P[M_SOL]
    D[D_IMPCV] = 1.0 / P[M_PCV]
    D[D_IMC] = 1.0 / P[M_C]
    D[D_IMA] = 1.0 / P[M_A]
    D[D_IMRV] = 1.0 / P[M_RV]
    D[D_BCMD] = P[BETA] / P[V_CMD]
    D[D_BFEED] = P[BETA] / P[V_FEED]
    D[D_BLINE] = P[BETA] / P[V_LINE]
    D[D_BB] = P[BETA] / P[V_B]
    D[D_KPHI] = 1.0 / (mu0 * P[A_POLE] * P[N_COIL])  # i = phi * gap * KPHI  (eqs. 2, 4)
    D[D_IMUA] = 1.0 / (mu0 * P[A_POLE])  # F_mag = phi^2 / (2 mu0 A)  (eq. 5)
    D[D_AB] = 0.25 * math.pi * P[D_B] ** 2
    D[D_DHB] = P[D_B]
    D[D_AIN] = 0.25 * math.pi * P[D_INC] ** 2
    D[D_DHIN] = P[D_INC]
    D[D_COS2] = 2.0 * math.cos(P[THETA])
    D[D_PISIN] = math.pi * P[D_SIN]
    D[D_PISEX] = math.pi * P[D_SEX]
    _pwm_delays(P, D, mu0)


@njit(cache=True, error_model="numpy", _nrt=False)
def _pwm_delays(P, D, mu0):
    """Cycle-averaged PWM: the share of the carrier period the plunger spends pulled in is the duty shifted by
    (drop-out delay - pull-in delay) f_pwm. Delays from the coil's first-order flux response (eq. 1 with the
    gap frozen) and the plunger's travel under the mean net force (eq. 7); see the plant page."""
    R, N, A = P[R_COIL], P[N_COIL], P[A_POLE]
    g_open = P[G_RES] + P[XS_MAX]
    g_closed = P[G_RES]
    tau_open = N * N * mu0 * A / (R * g_open)
    tau_closed = N * N * mu0 * A / (R * g_closed)
    i_on = P[V_BAT] / R
    phi_open = mu0 * A * N * i_on / g_open  # steady flux at the open gap
    phi_closed = mu0 * A * N * i_on / g_closed  # steady flux when pulled in
    phi_pull = math.sqrt(2.0 * mu0 * A * P[F_SOL0])  # force = spring preload
    phi_drop = math.sqrt(2.0 * mu0 * A * (P[F_SOL0] + P[K_SOL] * P[XS_MAX]))
    D[D_XON] = P[XS_MAX]
    D[D_XOFF] = 0.0
    if phi_pull >= phi_open:  # the coil cannot pull the plunger in: the valve stays open
        D[D_SH_ON] = 0.0
        D[D_DMIN] = 2.0
        D[D_DMAX] = 3.0
        D[D_SH_LO] = 0.0
        D[D_SH_HI] = 0.0
        return
    t_pull = -tau_open * math.log(1.0 - phi_pull / phi_open)
    t_drop = tau_closed * math.log(max(phi_closed / phi_drop, 1.0))
    f_on = (
        0.5 * (phi_open * phi_open + phi_closed * phi_closed) * 0.5 / (mu0 * A) - P[F_SOL0] - 0.5 * P[K_SOL] * P[XS_MAX]
    )
    f_off = P[F_SOL0] + 0.5 * P[K_SOL] * P[XS_MAX]
    t_on = math.sqrt(2.0 * P[M_SOL] * P[XS_MAX] / max(f_on, 1e-3))
    t_off = math.sqrt(2.0 * P[M_SOL] * P[XS_MAX] / f_off)
    # where the plunger rests on its stops (the stops are springs): pulled in, and released by the preload
    D[D_XON] = (
        P[XS_MAX] + max(0.5 * phi_closed * phi_closed / (mu0 * A) - P[F_SOL0] - P[K_SOL] * P[XS_MAX], 0.0) / P[K_STOP]
    )
    D[D_XOFF] = -P[F_SOL0] / P[K_STOP]
    fr = P[PWM_F]
    shift = (t_drop + 0.5 * t_off - t_pull - 0.5 * t_on) * fr
    D[D_SH_ON] = shift
    D[D_DMIN] = t_pull * fr  # shorter pulses do not pull the plunger in
    D[D_DMAX] = 1.0 - t_drop * fr  # shorter gaps do not let it drop out
    D[D_SH_LO] = (D[D_DMIN] + shift) / D[D_DMIN] if D[D_DMIN] > 0.0 else 1.0
    D[D_SH_HI] = 0.0


@njit(cache=True, error_model="numpy")
def effective_duty(D, d):
    """Share of the PWM period the plunger is pulled in (continuous, piecewise linear in the duty)."""
    d = min(max(d, 0.0), 1.0)
    dmin = D[D_DMIN]
    dmax = D[D_DMAX]
    if dmin >= 1.0:
        return 0.0
    if d <= dmin:
        return d * D[D_SH_LO]
    hi = min(dmax + D[D_SH_ON], 1.0)
    if d >= dmax:
        return hi + (1.0 - hi) * (d - dmax) / max(1.0 - dmax, 1e-12)
    return min(max(d + D[D_SH_ON], 0.0), 1.0)


@njit(cache=True, error_model="numpy")
def coil_voltage(P, t, d):
    """Switched PWM: the driver applies V_bat during the first `d` of each carrier period (0 otherwise)."""
    ph = t * P[PWM_F]
    ph -= math.floor(ph)
    return P[V_BAT] if ph < d else 0.0


# ------------------------------------------------------------------------------------------------
# right-hand side and Jacobian
# ------------------------------------------------------------------------------------------------
@njit(cache=True, error_model="numpy", _nrt=False)
def _clutch(P, D, k, t, y, u, f, J, jac, s_sol):
    """One clutch: solenoid, command chamber, control valve, feeding chamber, clutch + accumulator.
    Returns its draw on the line (eq. 41: solenoid inlet + control-valve inlet) and the draw's derivatives
    by p_cmd, x_v, p_f, p_line and the plunger x_s.

    `s_sol` is the share of the solenoid model in the command pressure the control valve sees: 1 is the model
    (eqs. 1-9); 0 is seed 002's first attempt, the command pressure p_lag following (1 - duty) p_line through
    the fixed lag tau_cmd_lag (state S_PLAG, integrated only when solenoid_model = 0); in between (the catalogue
    effect solenoid_dynamics) the valve sees s p_cmd + (1 - s) p_lag, and the command chamber's coupling to the
    spool and the line is scaled by s, so the lag model is the effect at strength 0 exactly."""
    o = NB * k
    c = NSH + NPC * k
    pl = y[S_PL]
    pcmd = y[o + S_PCMD]
    xv = y[o + S_XV]
    vv = y[o + S_VV]
    pf = y[o + S_PF]
    pc = y[o + S_PC]
    xc = y[o + S_XC]
    vc = y[o + S_VC]
    xa = y[o + S_XA]
    va = y[o + S_VA]
    duty = u[k]
    cd = P[CD_SOL]
    xsm = P[XS_MAX]
    qih = 0.0
    # ---- solenoid valve: flows into / out of the command chamber (eqs. 3, 8, 9) ----
    if P[PWM_SW] > 0.5:
        phi = y[o + S_PHI]
        xs = y[o + S_XS]
        vs = y[o + S_VS]
        gap = P[G_RES] + xsm - xs
        cur = phi * gap * D[D_KPHI]  # eqs. 2, 4
        volt = coil_voltage(P, t, duty)
        nn = 1.0 / P[N_COIL]
        f[o + S_PHI] = (volt - P[R_COIL] * cur) * nn  # eq. 1
        fmag = 0.5 * phi * phi * D[D_IMUA]  # eq. 5
        fs, fsx, fsv = stops(xs, vs, 0.0, xsm, P[K_STOP], P[D_STOP], P[EPS_STOP])
        f[o + S_XS] = vs
        f[o + S_VS] = (fmag - P[K_SOL] * xs - P[F_SOL0] - P[B_SOL] * vs + fs) * D[D_IMS]  # eq. 7
        qi, qip, qih = port(cd, D[D_PISIN], xsm - xs, pl - pcmd, P, D)
        qe, qep, qeh = port(cd, D[D_PISEX], xs, pcmd, P, D)
        if jac:
            J[o + S_PHI, o + S_PHI] = -P[R_COIL] * gap * D[D_KPHI] * nn
            J[o + S_PHI, o + S_XS] = P[R_COIL] * phi * D[D_KPHI] * nn
            J[o + S_XS, o + S_VS] = 1.0
            J[o + S_VS, o + S_PHI] = phi * D[D_IMUA] * D[D_IMS]
            J[o + S_VS, o + S_XS] = (fsx - P[K_SOL]) * D[D_IMS]
            J[o + S_VS, o + S_VS] = (fsv - P[B_SOL]) * D[D_IMS]
            J[o + S_PCMD, o + S_XS] = D[D_BCMD] * (-qih - qeh)
    else:
        de = effective_duty(D, duty)
        x_on = D[D_XON]
        x_off = D[D_XOFF]
        q1, q1p, _ = port(cd, D[D_PISIN], xsm - x_off, pl - pcmd, P, D)  # open: ball lifted, exhaust shut
        q0, q0p, _ = port(cd, D[D_PISIN], xsm - x_on, pl - pcmd, P, D)
        qi = (1.0 - de) * q1 + de * q0
        qip = (1.0 - de) * q1p + de * q0p
        e1, e1p, _ = port(cd, D[D_PISEX], x_on, pcmd, P, D)  # pulled in: exhaust open
        e0, e0p, _ = port(cd, D[D_PISEX], x_off, pcmd, P, D)
        qe = de * e1 + (1.0 - de) * e0
        qep = de * e1p + (1.0 - de) * e0p
        for s in range(3):
            f[o + s] = 0.0
    # ---- command chamber (the solenoid's orifices, the spool's displacement), and the fixed-lag model ----
    bc = D[D_BCMD]
    f[o + S_PCMD] = bc * (qi - qe - s_sol * P[A_CMD] * vv)
    lag = 1.0 - s_sol
    if P[PWM_SW] > 0.5:  # seed 002's first attempt as it was: line pressure while the pulse is off, else zero
        open_share = 0.0 if coil_voltage(P, t, duty) > 0.0 else 1.0
    else:
        open_share = 1.0 - min(max(duty, 0.0), 1.0)
    if P[SOL_MODEL] > 0.5:
        f[o + S_PLAG] = 0.0
        plag = 0.0
    else:
        plag = y[o + S_PLAG]
        f[o + S_PLAG] = (open_share * pl - plag) / P[TAU_CMD]
        if jac:
            J[o + S_PLAG, o + S_PLAG] = -1.0 / P[TAU_CMD]
            J[o + S_PLAG, S_PL] = open_share / P[TAU_CMD]
            J[o + S_VV, o + S_PLAG] = lag * P[A_CMD] * D[D_IMPCV]
    p_seen = s_sol * pcmd + lag * plag
    # ---- pressure control valve: spool (command area vs feedback area, spring), metering edges ----
    w = P[W_PCV]
    qin, qinp, qinh = port(P[c + C_CDINF], w, xv, pl - pf, P, D)  # line -> feeding chamber (eq. 21)
    qex, qexp, qexh = port(P[c + C_CDEXF], w, -xv, pf, P, D)  # feeding chamber -> exhaust (eq. 23)
    fs, fsx, fsv = stops(xv, vv, -P[XV_MAX], P[XV_MAX], P[K_STOP], P[D_STOP], P[EPS_STOP])
    bp = P[c + C_BPCV]
    f[o + S_XV] = vv
    f[o + S_VV] = (p_seen * P[A_CMD] - pf * P[A_FB] - P[K_PCV] * xv - P[F_PCV0] - bp * vv + fs) * D[D_IMPCV]
    # ---- feeding chamber -> supply orifice -> clutch / accumulator node ----
    qc, qcp, _, _ = orifice(P[c + C_CDINC], D[D_AIN], D[D_DHIN], pf - pc, D)
    bf = D[D_BFEED]
    f[o + S_PF] = bf * (qin - qex - qc)
    ac = P[c + C_AC]
    aa = P[A_A]
    vol = P[V_C0] + ac * xc + aa * xa
    bn = P[BETA] / vol
    net = qc - ac * vc - aa * va
    f[o + S_PC] = bn * net
    fc, fcx, fcv = stops(xc, vc, 0.0, P[c + C_XCM], P[K_PACK], P[D_PACK], P[EPS_STOP])
    f[o + S_XC] = vc
    f[o + S_VC] = (pc * ac - P[K_C] * xc - P[F_C0] - P[c + C_BC] * vc + fc) * D[D_IMC]
    fa, fax, fav = stops(xa, va, 0.0, P[XA_MAX], P[K_PACK], P[D_PACK], P[EPS_STOP])
    f[o + S_XA] = va
    f[o + S_VA] = (pc * aa - P[K_A] * xa - P[F_A0] - P[c + C_BA] * va + fa) * D[D_IMA]
    if jac:
        J[o + S_PCMD, o + S_PCMD] = bc * (-qip - qep)
        J[o + S_PCMD, S_PL] = bc * qip
        J[o + S_PCMD, o + S_VV] = -bc * s_sol * P[A_CMD]
        J[o + S_XV, o + S_VV] = 1.0
        im = D[D_IMPCV]
        J[o + S_VV, o + S_PCMD] = s_sol * P[A_CMD] * im
        J[o + S_VV, o + S_PF] = -P[A_FB] * im
        J[o + S_VV, o + S_XV] = (fsx - P[K_PCV]) * im
        J[o + S_VV, o + S_VV] = (fsv - bp) * im
        J[o + S_PF, o + S_XV] = bf * (qinh + qexh)
        J[o + S_PF, o + S_PF] = bf * (-qinp - qexp - qcp)
        J[o + S_PF, o + S_PC] = bf * qcp
        J[o + S_PF, S_PL] = bf * qinp
        J[o + S_PC, o + S_PF] = bn * qcp
        J[o + S_PC, o + S_PC] = -bn * qcp
        J[o + S_PC, o + S_XC] = -bn * net / vol * ac
        J[o + S_PC, o + S_XA] = -bn * net / vol * aa
        J[o + S_PC, o + S_VC] = -bn * ac
        J[o + S_PC, o + S_VA] = -bn * aa
        J[o + S_XC, o + S_VC] = 1.0
        J[o + S_VC, o + S_PC] = ac * D[D_IMC]
        J[o + S_VC, o + S_XC] = (fcx - P[K_C]) * D[D_IMC]
        J[o + S_VC, o + S_VC] = (fcv - P[c + C_BC]) * D[D_IMC]
        J[o + S_XA, o + S_VA] = 1.0
        J[o + S_VA, o + S_PC] = aa * D[D_IMA]
        J[o + S_VA, o + S_XA] = (fax - P[K_A]) * D[D_IMA]
        J[o + S_VA, o + S_VA] = (fav - P[c + C_BA]) * D[D_IMA]
    # the solenoid's inlet draws on the line only as far as its flows are modelled
    return s_sol * qi + qin, -s_sol * qip, qinh, -qinp, s_sol * qip + qinp, -s_sol * qih


@njit(cache=True, error_model="numpy")
def _open_area(P, w, h):
    """The smoothed open area of a metering edge and its derivative by the lift (as in `port`)."""
    eps = P[EPS_LIFT]
    r = math.sqrt(h * h + eps * eps)
    return w * 0.5 * (h + r), w * 0.5 * (1.0 + h / r)


@njit(cache=True, error_model="numpy", _nrt=False)
def sol_share(P, aug):
    """The solenoid model's share in the command pressure (1 unless solenoid_model = 0; hook sol_share)."""
    return 1.0 if P[SOL_MODEL] > 0.5 else min(max(aug[AUG_SOL_SHARE], 0.0), 1.5)


@njit(cache=True, error_model="numpy", _nrt=False)
def _rhs(P, D, aug, t, y, u, f, J, jac):
    s_sol = sol_share(P, aug)
    if jac:
        for a in range(NX):
            for b in range(NX):
                J[a, b] = 0.0
    pl = y[S_PL]
    xr = y[S_XRV]
    vr = y[S_VRV]
    pb = y[S_PB]
    bl = D[D_BLINE]
    draw = 0.0  # the clutches' draws on the line (eq. 41)
    dpl = 0.0
    for k in range(NCL):
        q, dq_pcmd, dq_xv, dq_pf, dq_pl, dq_xs = _clutch(P, D, k, t, y, u, f, J, jac, s_sol)
        draw += q
        if jac:
            o = NB * k
            J[S_PL, o + S_PCMD] = -bl * dq_pcmd
            J[S_PL, o + S_XV] = -bl * dq_xv
            J[S_PL, o + S_PF] = -bl * dq_pf
            J[S_PL, o + S_XS] = -bl * dq_xs
            dpl += dq_pl
    # ---- regulator valve (eqs. 37-48): exhaust ports, flow forces, B chamber via the switch valve ----
    q1, q1p, q1h = port(P[C_EX1], P[W_EX1], xr - P[X_EX1], pl, P, D)
    q2, q2p, q2h = port(P[C_EX2], P[W_EX2], xr - P[X_EX2], pl, P, D)
    qpump = P[D_PUMP] * u[U_NPUMP] - P[C_PLEAK] * pl
    f[S_PL] = bl * (qpump - q1 - q2 - draw)  # eqs. 41, 43
    # steady flow forces on the metering lands (eqs. 37-38): F = 2 Cd A dp cos(theta), jet angle theta
    cs = D[D_COS2]
    a1, a1h = _open_area(P, P[W_EX1], xr - P[X_EX1])
    a2, a2h = _open_area(P, P[W_EX2], xr - P[X_EX2])
    fsf1 = cs * P[C_EX1] * a1 * pl
    fsf2 = cs * P[C_EX2] * a2 * pl
    fs, fsx, fsv = stops(xr, vr, 0.0, P[XRV_MAX], P[K_STOP], P[D_STOP], P[EPS_STOP])
    frc = fsf2 - fsf1 + pb * P[DA_B] + pl * (P[DA_C] + P[DA_D]) - P[F_RV0] - P[K_RV] * xr - P[B_RV] * vr + fs
    f[S_XRV] = vr
    f[S_VRV] = frc * D[D_IMRV]  # eq. 48 (spool)
    # switch valve: OD pressure against line pressure opens the B chamber to the OD circuit (eq. 42),
    # otherwise the chamber vents (smoothed over dp_sw so the rhs stays continuous); the B pressure on the
    # switch's holding land latches it open (snap action: it closes only well below its opening pressure)
    po = y[NB * OD + S_PC]
    z = (po * P[A_SW_OD] + pb * P[A_SW_B] - pl * P[A_SW_L]) / (P[A_SW_L] * P[DP_SW])
    sw = 0.5 * (1.0 + math.tanh(z))
    dsw = 0.5 * (1.0 - math.tanh(z) ** 2) / (P[A_SW_L] * P[DP_SW])
    qf, qfp, _, _ = orifice(P[C_RVB], D[D_AB], D[D_DHB], po - pb, D)
    qv, qvp, _, _ = orifice(P[C_RVB], D[D_AB], D[D_DHB], pb, D)
    qb = sw * qf - (1.0 - sw) * qv
    bb = D[D_BB]
    f[S_PB] = bb * qb  # eq. 44
    o = NB * OD
    vol = P[V_C0] + P[NSH + NPC * OD + C_AC] * y[o + S_XC] + P[A_A] * y[o + S_XA]
    bo = P[BETA] / vol
    f[o + S_PC] -= bo * sw * qf  # the B chamber draws on the OD circuit
    if jac:
        J[S_PL, S_PL] = bl * (-P[C_PLEAK] - q1p - q2p - dpl)
        J[S_PL, S_XRV] = bl * (-q1h - q2h)
        J[S_XRV, S_VRV] = 1.0
        im = D[D_IMRV]
        J[S_VRV, S_PL] = (cs * (P[C_EX2] * a2 - P[C_EX1] * a1) + P[DA_C] + P[DA_D]) * im
        J[S_VRV, S_XRV] = (cs * pl * (P[C_EX2] * a2h - P[C_EX1] * a1h) - P[K_RV] + fsx) * im
        J[S_VRV, S_VRV] = (fsv - P[B_RV]) * im
        J[S_VRV, S_PB] = P[DA_B] * im
        dq_po = dsw * P[A_SW_OD] * (qf + qv) + sw * qfp
        dq_pl = -dsw * P[A_SW_L] * (qf + qv)
        dq_pb = -sw * qfp - (1.0 - sw) * qvp + dsw * P[A_SW_B] * (qf + qv)
        J[S_PB, S_PB] = bb * dq_pb
        J[S_PB, o + S_PC] = bb * dq_po
        J[S_PB, S_PL] = bb * dq_pl
        dsq_po = dsw * P[A_SW_OD] * qf + sw * qfp
        J[o + S_PC, o + S_PC] -= bo * dsq_po
        J[o + S_PC, S_PL] -= bo * (-dsw * P[A_SW_L] * qf)
        J[o + S_PC, S_PB] -= bo * (dsw * P[A_SW_B] * qf - sw * qfp)
        ac = P[NSH + NPC * OD + C_AC]
        J[o + S_PC, o + S_XC] += bo * sw * qf / vol * ac
        J[o + S_PC, o + S_XA] += bo * sw * qf / vol * P[A_A]


# ------------------------------------------------------------------------------------------------
# the plant-protocol functions
# ------------------------------------------------------------------------------------------------
# 1 / absolute tolerance by position in a clutch block, then the shared states
_ISC_BLOCK = (1e8, 1e7, 1e4, 2e-3, 1e7, 1e4, 2e-3, 2e-3, 1e7, 1e5, 1e6, 1e4, 2e-3)
_ISC_SHARED = (2e-3, 1e7, 1e4, 2e-3)


@njit(SIGS["derive"], cache=True, error_model="numpy", _nrt=False)
def derive(P, aug, D):
    _derive(P, D)


@njit(SIGS["rhs"], cache=True, error_model="numpy", _nrt=False)
def rhs(P, D, aug, t, y, u, f, J, want_jac, ws):
    _rhs(P, D, aug, t, y, u, f, J, want_jac)


@njit(SIGS["outputs"], cache=True, error_model="numpy", _nrt=False)
def outputs(P, D, aug, t, y, u, out, k, ws):
    sw = P[PWM_SW] > 0.5
    s_sol = sol_share(P, aug)
    lagged = P[SOL_MODEL] < 0.5
    for c in range(NCL):
        o = NB * c
        out[O_PC + c, k] = y[o + S_PC]
        # the command pressure the control valve sees
        out[O_PCMD + c, k] = s_sol * y[o + S_PCMD] + ((1.0 - s_sol) * y[o + S_PLAG] if lagged else 0.0)
        out[O_XC + c, k] = y[o + S_XC]
        out[O_XA + c, k] = y[o + S_XA]
        if sw:
            out[O_ISOL + c, k] = y[o + S_PHI] * (P[G_RES] + P[XS_MAX] - y[o + S_XS]) * D[D_KPHI]
        else:  # the cycle-mean current of the averaged model
            out[O_ISOL + c, k] = min(max(u[c], 0.0), 1.0) * P[V_BAT] / P[R_COIL]
    out[O_PL, k] = y[S_PL]


@njit(SIGS["scales"], cache=True, error_model="numpy", _nrt=False)
def scales(P, D, aug, y, isc, ws):
    for c in range(NCL):
        for s in range(NB):
            isc[NB * c + s] = _ISC_BLOCK[s]
    for s in range(4):
        isc[SH + s] = _ISC_SHARED[s]


@njit(SIGS["active"], cache=True, error_model="numpy", _nrt=False)
def active(P, aug, act):
    n = 0
    first = 0 if P[PWM_SW] > 0.5 else S_PCMD
    last = NB if P[SOL_MODEL] < 0.5 else S_PLAG  # the lag model's state only without the solenoid model
    for c in range(NCL):
        for s in range(first, last):
            act[n] = NB * c + s
            n += 1
    for s in range(4):
        act[n] = SH + s
        n += 1
    return n


@njit(SIGS["rest"], cache=True, error_model="numpy", _nrt=False)
def rest(P, D, aug, u, y, ws):
    # everything drained and at rest, the regulator at its crack point holding the spring's set point
    for s in range(NX):
        y[s] = 0.0
    y[S_XRV] = P[X_EX1]
    y[S_PL] = (P[F_RV0] + P[K_RV] * P[X_EX1]) / (P[DA_C] + P[DA_D])
    for c in range(NCL):
        y[NB * c + S_XV] = -P[XV_MAX]


@njit(SIGS["check"], cache=True, error_model="numpy", _nrt=False)
def check(P, D, aug, y):
    for s in range(NX):
        if not math.isfinite(y[s]):
            return ERR_NONFINITE
    for c in range(NCL):
        o = NB * c
        for s in (S_PCMD, S_PF, S_PC):
            if abs(y[o + s]) > 1e8:
                return ERR_DIVERGED
        if abs(y[o + S_XV]) > 100.0 * P[XV_MAX] or abs(y[o + S_XC]) > 0.1 or abs(y[o + S_XA]) > 0.1:
            return ERR_DIVERGED
    if abs(y[S_PL]) > 1e8 or abs(y[S_PB]) > 1e8 or abs(y[S_XRV]) > 100.0 * P[XRV_MAX]:
        return ERR_DIVERGED
    return OK
