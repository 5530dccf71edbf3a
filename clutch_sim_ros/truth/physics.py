"""The rig's own nominal physics: parameter vector, orifice law and clutch-node compliance.

Written here on purpose, not imported from the model the diagnosis fits (core/): the same plant in the
plant reference's terms, but with the rig's own regularisations, so an effect-free rig is close to, not
exactly, the base model:

* orifice (N8): q = C_d A sqrt(2/rho) sign(dp) sqrt(|dp| (1 - exp(-|dp| / dp_tr))): laminar (linear) below
  the transition pressure, the turbulent square root above; the model blends dp / (dp^2 + dp_tr^2)^(1/4).
* clutch node: the oil volume V(p) = V_dead smin(p / p_fill, 1) + V0 p / k_s + A_p x_p(p), with the piston
  travel from its force balance, A_p p = F_r0 + F_seal + k_r x_p (+ k_pack (x_p - x_c) after plate
  contact), each clip smoothed by a softplus over 2 % of the stroke; C(p) = dV/dp. The oil compresses at
  every pressure (the model switches the oil term on after the fill) and the knees are 0.75-1 kPa wide
  (the model blends its four stage compliances over 500 Pa).

The parameter values are read by name from the config (`ModelConfig.params.<name>`), into the rig's own
vector with its own indices.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["RIG_PARAMS", "INDEX", "rig_parameters", "orifice_flow", "compliance", "sigmoid"]

RIG_PARAMS = ("rho", "beta", "dp_tr", "tau_f", "k_a", "k_b", "M_v", "K_e", "F_0", "c_v", "x_max", "K_stop", "D_stop",
              "A_C", "A_D", "V_C", "V_D", "G_C", "G_D", "w", "C_d", "A_leak", "A_p", "V_dead", "p_fill", "V0", "k_s",
              "F_r0", "k_r", "x_c", "k_pack", "p_t")
(RHO, BETA, DP_TR, TAU_F, K_A, K_B, M_V, K_E, F_0, C_V, X_MAX, K_STOP, D_STOP, A_C, A_D, V_C, V_D, G_C, G_D, W, C_D,
 A_LEAK, A_P, V_DEAD, P_FILL, V0, K_S, F_R0, K_R, X_C, K_PACK, P_T) = range(len(RIG_PARAMS))
INDEX = {n: k for k, n in enumerate(RIG_PARAMS)}

FILL_KNEE = 0.15      # fill-stage knee width, share of p_fill
STROKE_KNEE = 0.02    # piston-travel clip smoothing, share of the stroke x_c


def rig_parameters(params) -> np.ndarray:
    """The rig's parameter vector from a parameter object with named attributes (SI)."""
    return np.array([float(getattr(params, n)) for n in RIG_PARAMS], dtype=np.float64)


@njit(cache=True, inline="always")
def sigmoid(z):
    if z >= 0.0:
        return 1.0 / (1.0 + math.exp(-z))
    e = math.exp(z)
    return e / (1.0 + e)


@njit(cache=True, error_model="numpy")
def orifice_flow(P, area, dp):
    """Orifice flow [m^3/s] through `area` under `dp` (laminar below dp_tr, turbulent above)."""
    a = abs(dp)
    root = math.sqrt(a * -math.expm1(-a / P[DP_TR]))
    return P[C_D] * area * math.sqrt(2.0 / P[RHO]) * math.copysign(root, dp)


@njit(cache=True, error_model="numpy")
def compliance(P, p, f_seal):
    """(C = dV/dp [m^3/Pa], dV/dF_seal [m^3/N]) of the clutch node at pressure p with seal friction f_seal [N]."""
    c_fill = P[V_DEAD] / P[P_FILL] * sigmoid((P[P_FILL] - p) / (FILL_KNEE * P[P_FILL]))
    eps = STROKE_KNEE * P[X_C]
    k_pack = P[K_R] + P[K_PACK]
    force = P[A_P] * p - P[F_R0] - f_seal
    s_start = sigmoid(force / P[K_R] / eps)                      # piston leaves its rest stop
    s_contact = sigmoid((force / P[K_R] - P[X_C]) / eps)         # ... reaches the plates
    s_pack = sigmoid((force - P[K_R] * P[X_C]) / k_pack / eps)   # ... compresses the pack
    dx_dforce = (s_start - s_contact) / P[K_R] + s_pack / k_pack
    return c_fill + P[V0] / P[K_S] + P[A_P] * P[A_P] * dx_dforce, -P[A_P] * dx_dforce
