"""Error metric and noise floor.

NRMSE is the plant reference's §7 (seed 004 eq. 12): the RMS of the error normalised by the *measured*
range of the log, over all samples; over several logs the mean of the per-log values. The noise floor is
estimated from the measurement alone, so a "beyond the noise" decision never needs a model.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

__all__ = ["nrmse", "mean_nrmse", "noise_floor", "residual_stats", "corr_length"]

_MAD_TO_SIGMA = 1.0 / 0.6744897501960817


def nrmse(measured: np.ndarray, simulated: np.ndarray) -> float:
    """sqrt(mean(((y_meas - y_sim) / (max(y_meas) - min(y_meas)))^2)); inf when the range is zero."""
    y = np.asarray(measured, dtype=np.float64)
    s = np.asarray(simulated, dtype=np.float64)
    if y.shape != s.shape:
        raise ValueError(f"measured ({y.shape}) and simulated ({s.shape}) differ in shape")
    span = float(np.max(y) - np.min(y))
    if span <= 0.0:
        return float("inf")
    return float(np.sqrt(np.mean(((y - s) / span) ** 2)))


def mean_nrmse(measured: Sequence[np.ndarray], simulated: Sequence[np.ndarray]) -> float:
    """Mean of the per-log NRMSE (plant reference §7, several logs)."""
    vals = [nrmse(m, s) for m, s in zip(measured, simulated)]
    return float(np.mean(vals)) if vals else float("nan")


def noise_floor(y: np.ndarray) -> float:
    """Sensor-noise standard deviation [same unit as y] from the data alone.

    The second difference of a smooth signal is ~0 except at a few knees, while for white noise it has
    variance 6 sigma^2; the median absolute deviation ignores the knees (steps, stage switches). 12-bit
    quantization adds its uniform q^2/12 like any other white noise, so it is included.
    """
    y = np.asarray(y, dtype=np.float64)
    if y.size < 5:
        return 0.0
    d2 = np.diff(y, 2)
    mad = float(np.median(np.abs(d2 - np.median(d2))))
    sigma = mad * _MAD_TO_SIGMA / np.sqrt(6.0)
    if sigma == 0.0:  # heavily quantized flat signal: fall back to the RMS of d2 over its non-zero part
        nz = d2[d2 != 0.0]
        sigma = float(np.sqrt(np.mean(nz**2) / 6.0)) * np.sqrt(nz.size / d2.size) if nz.size else 0.0
    return float(sigma)


def residual_stats(measured: np.ndarray, simulated: np.ndarray) -> dict[str, float]:
    """Residual (measured - simulated) summary in Pa, with the NRMSE and the noise floor."""
    r = np.asarray(measured, dtype=np.float64) - np.asarray(simulated, dtype=np.float64)
    return {
        "nrmse": nrmse(measured, simulated),
        "rms_Pa": float(np.sqrt(np.mean(r**2))),
        "mean_Pa": float(np.mean(r)),
        "max_abs_Pa": float(np.max(np.abs(r))),
        "p95_abs_Pa": float(np.percentile(np.abs(r), 95)),
        "noise_floor_Pa": noise_floor(measured),
    }


def corr_length(r: np.ndarray) -> float:
    """Samples to the first zero of the residual autocorrelation (>= 1): how many samples are one."""
    r = np.asarray(r, dtype=np.float64)
    r = r - np.mean(r)
    n = r.size
    if n < 8 or not np.any(r):
        return 1.0
    f = np.fft.rfft(r, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac /= ac[0]
    neg = np.nonzero(ac < 0.0)[0]
    return float(max(1, min(neg[0] if neg.size else n // 10, n // 10)))


#: the fewest independent samples a fit's evidence is counted on, however long the residual's correlation
MIN_EFFECTIVE_SAMPLES = 10.0


def effective_samples(n_samples: int, corr: float) -> float:
    """Independent samples in n_samples residual samples correlated over corr samples (corr_length)."""
    return max(MIN_EFFECTIVE_SAMPLES, n_samples / corr)


def bic_of(cost: float, n_logs: int, n_params: int, n_eff: float) -> float:
    """Bayesian information criterion of a fit with n_params parameters whose cost is the sum of the per-log
    NRMSE^2 over n_logs logs, counted on n_eff independent samples (lower is better)."""
    return n_eff * math.log(max(cost, 1e-300) / n_logs) + n_params * math.log(n_eff)


def likelihood_ratio(cost_without: float, cost_with: float, n_eff: float) -> float:
    """Profile-likelihood ratio statistic of a nested fit: the cost without the extra freedom (an effect at its
    off value) against the cost with it, on n_eff independent samples (chi-square distributed under the null)."""
    return n_eff * math.log(max(cost_without, 1e-300) / max(cost_with, 1e-300))
