"""Exact discretisations shared by the input/output-side effects (first-order lag, fractional delay).

Inputs are taken piecewise linear between the log's samples (the plant reference's convention), so a
first-order lag is discretised with the ramp-invariant (first-order-hold) formula, which is exact for such
inputs at any, also non-uniform, sample spacing.
"""
from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = ["first_order_lag", "delay"]


@njit(cache=True, error_model="numpy")
def _lag_kernel(t, u, tau, y):
    y[0] = u[0]  # the log starts in steady state
    for k in range(t.shape[0] - 1):
        h = t[k + 1] - t[k]
        a = math.exp(-h / tau)
        # exact for u linear over [t_k, t_k+1]: y' = (u - y) / tau
        b = 1.0 - tau / h * (1.0 - a) if h > 0.0 else 0.0
        y[k + 1] = a * y[k] + (1.0 - a) * u[k] + b * (u[k + 1] - u[k])


def first_order_lag(t: np.ndarray, u: np.ndarray, tau: float) -> np.ndarray:
    """y with tau dy/dt = u - y, y(t0) = u(t0); tau <= 0 returns the input itself (the off value)."""
    if tau <= 0.0:
        return u
    t = np.ascontiguousarray(t, dtype=np.float64)
    u = np.ascontiguousarray(u, dtype=np.float64)
    y = np.empty_like(u)
    _lag_kernel(t, u, float(tau), y)
    return y


def delay(t: np.ndarray, u: np.ndarray, d: float) -> np.ndarray:
    """u(t - d) for a piecewise-linear u (sub-sample delays by interpolation; before t0 the first value)."""
    if d <= 0.0:
        return u
    return np.interp(np.asarray(t, dtype=np.float64) - d, t, u, left=float(u[0]))
