"""Exact discretisations shared by the input/output-side effects (first-order lag, fractional delay).

Inputs are taken piecewise linear between the log's samples (the plant reference's convention), so a
first-order lag is discretised with the ramp-invariant (first-order-hold) formula, which is exact for such
inputs at any, also non-uniform, sample spacing.

Each array form has a `Stream` twin that computes the same values one sample at a time (the real-time
stepper): `reset(x0)` starts it in steady state at x0 and returns the output there, `step(x, dt)` takes the next
sample dt after the previous one and returns the output.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from numba import njit

__all__ = ["first_order_lag", "delay", "Stream", "IDENTITY", "LagStream", "DelayStream", "Chain"]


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


class Stream:
    """A causal transform sample by sample; the identity."""

    def reset(self, x0: float) -> float:
        return x0

    def step(self, x: float, dt: float) -> float:
        return x


IDENTITY = Stream()


class LagStream(Stream):
    """`first_order_lag` one sample at a time (the same first-order-hold recursion)."""

    def __init__(self, tau: float):
        self.tau = float(tau)
        self.y = self.u = 0.0

    def reset(self, x0: float) -> float:
        self.y = self.u = float(x0)
        return self.y

    def step(self, x: float, dt: float) -> float:
        if self.tau <= 0.0:
            self.y = self.u = x
            return x
        a = math.exp(-dt / self.tau)
        b = 1.0 - self.tau / dt * (1.0 - a) if dt > 0.0 else 0.0
        self.y = a * self.y + (1.0 - a) * self.u + b * (x - self.u)
        self.u = x
        return self.y


class DelayStream(Stream):
    """`delay` one sample at a time: x(t - d) by linear interpolation; before the first sample, the first value."""

    def __init__(self, d: float):
        self.d = max(float(d), 0.0)
        self.hist: deque[tuple[float, float]] = deque()
        self.t = 0.0

    def reset(self, x0: float) -> float:
        self.t = 0.0
        self.hist = deque([(0.0, float(x0))])
        return float(x0)

    def step(self, x: float, dt: float) -> float:
        if self.d <= 0.0:
            return x
        self.t += dt
        self.hist.append((self.t, float(x)))
        tq = self.t - self.d
        h = self.hist
        while len(h) >= 2 and h[1][0] <= tq:  # drop what no later query can need
            h.popleft()
        t0, x0 = h[0]
        if tq <= t0:
            return x0
        t1, x1 = h[1]
        return x0 + (x1 - x0) * (tq - t0) / (t1 - t0)


class Chain(Stream):
    """Streams in series."""

    def __init__(self, *parts: Stream):
        self.parts = parts

    def reset(self, x0: float) -> float:
        for p in self.parts:
            x0 = p.reset(x0)
        return x0

    def step(self, x: float, dt: float) -> float:
        for p in self.parts:
            x = p.step(x, dt)
        return x
