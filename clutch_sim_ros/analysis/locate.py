"""Where the residual stands out of the noise floor, and what it looks like there.

The residual r = measured - simulated is smoothed over a short window (the sensor noise averages out, model
error does not); a window is a run where its moving RMS exceeds K_NOISE times the noise floor and a small
fraction of the log's range. The shape is read from a regression of r on the simulated pressure rate and
a constant (plant reference output only, no effect model needed):

    lag        r ~ -tau dp/dt with tau > 0: the rig responds later than the model
    lead       the rig responds earlier than the model
    offset+ / offset-   r roughly constant: the rig sits above / below the model
    overshoot / undershoot   the rig's transient peak is higher / lower than the model's
    hysteresis the rig sits on opposite sides of the model after raising and after lowering the command
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Sequence

import numpy as np

from ..core.params import PlantParams
from .dataset import LogData
from .metrics import noise_floor
from .phases import command_direction, label_phases, names_of

__all__ = ["Window", "locate_windows", "residual_runs", "residual_shape", "moving_rms", "describe_residual"]

K_NOISE = 3.0  # residual moving RMS must exceed this many noise sigmas ...
MIN_FRACTION = 0.01  # ... and 1 % of the log's range
SMOOTH_S = 0.015  # moving-RMS window [s]
MIN_LEN_S = 0.010  # shortest window reported [s]
MERGE_GAP_S = 0.030  # windows closer than this are merged [s]


@dataclass(frozen=True)
class Window:
    log: str
    t_start: float
    t_end: float
    phase: str
    rms: float  # residual RMS in the window [Pa]
    mean: float  # mean residual (measured - simulated) [Pa]
    shape: str
    lag_s: float  # least-squares time shift: + = rig later than model [s]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["rms_bar"] = self.rms / 1e5
        return d


def moving_rms(r: np.ndarray, n: int) -> np.ndarray:
    if n <= 1:
        return np.abs(r)
    k = np.ones(n) / n
    pad = np.pad(r * r, (n // 2, n - 1 - n // 2), mode="edge")
    return np.sqrt(np.convolve(pad, k, mode="valid"))


def residual_shape(
    t: np.ndarray, r: np.ndarray, p_sim: np.ndarray, p_meas: np.ndarray, phase: str
) -> tuple[str, float]:
    dp = np.gradient(p_sim, t)
    A = np.column_stack([-dp, np.ones_like(dp)])
    coef, *_ = np.linalg.lstsq(A, r, rcond=None)
    tau, off = float(coef[0]), float(coef[1])
    ss = float(r @ r) or 1.0
    lag_expl = 1.0 - float(np.sum((r - A[:, 0] * tau) ** 2)) / ss
    off_expl = 1.0 - float(np.sum((r - off) ** 2)) / ss
    moving = float(np.sqrt(np.mean(dp**2))) * (t[-1] - t[0] + 1e-3)
    if lag_expl > 0.5 and lag_expl >= off_expl and moving > 3.0 * np.sqrt(np.mean(r * r)):
        return ("lag" if tau > 0 else "lead"), tau
    if phase in ("engagement", "stroke") and np.ptp(p_sim) > 0:
        k_sim = int(np.argmax(p_sim))
        k_meas = int(np.argmax(p_meas))
        if 0 < k_sim < p_sim.size - 1 or 0 < k_meas < p_meas.size - 1:
            d_peak = float(p_meas[k_meas] - p_sim[k_sim])
            if abs(d_peak) > 2.0 * np.sqrt(np.mean(r * r)) or off_expl < 0.5:
                return ("overshoot" if d_peak > 0 else "undershoot"), tau
    if off_expl > 0.6:  # (hysteresis is decided across windows, see _mark_hysteresis)
        return ("offset+" if off > 0 else "offset-"), tau
    return ("oscillation" if np.mean(np.diff(np.sign(r)) != 0) > 0.05 else "mismatch"), tau


def residual_runs(r: np.ndarray, threshold: float, smooth_n: int, gap_n: int) -> list[list[int]]:
    """Sample ranges [a, b) where the residual's moving RMS (over `smooth_n` samples) exceeds `threshold`,
    runs closer than `gap_n` samples merged: where a model misses its log (any model, any log)."""
    above = moving_rms(np.asarray(r, dtype=np.float64), smooth_n) > threshold
    edges = np.flatnonzero(np.diff(np.concatenate(([0], above.astype(np.int8), [0]))))
    merged: list[list[int]] = []
    for a, b in zip(edges[::2].tolist(), edges[1::2].tolist()):
        if merged and a - merged[-1][1] <= gap_n:
            merged[-1][1] = b
        else:
            merged.append([a, b])
    return merged


def locate_windows(
    log: LogData, p_sim: np.ndarray, params: PlantParams, sigma: float | None = None, max_windows: int = 12
) -> list[Window]:
    """Residual windows of one log, largest residual RMS first (at most max_windows)."""
    t, pm = log.t, log.p_meas
    r = pm - p_sim
    dt = float(np.median(np.diff(t)))
    sigma = noise_floor(pm) if sigma is None else sigma
    thr = max(K_NOISE * sigma, MIN_FRACTION * log.span)
    merged = residual_runs(r, thr, max(1, int(round(SMOOTH_S / dt))), int(round(MERGE_GAP_S / dt)))
    labels = label_phases(t, log.current, p_sim, params, log.output, log.input_values)
    out = []
    for a, b in merged:
        if (b - a) * dt < MIN_LEN_S:
            continue
        seg = labels[a:b]
        names = names_of(params)
        phase = names[int(np.bincount(seg, minlength=len(names)).argmax())]
        rw = r[a:b]
        shape, tau = residual_shape(t[a:b], rw, p_sim[a:b], pm[a:b], phase)
        out.append(
            Window(
                log.name,
                float(t[a]),
                float(t[b - 1]),
                phase,
                float(np.sqrt(np.mean(rw * rw))),
                float(np.mean(rw)),
                shape,
                tau,
            )
        )
    out = [w for w in out if w.t_end > w.t_start]
    _mark_hysteresis(out, log, p_sim)
    out.sort(key=lambda w: -w.rms)
    return out[:max_windows]


def _mark_hysteresis(windows: list[Window], log: LogData, p_sim: np.ndarray) -> None:
    """Offsets of opposite sign after raising vs after lowering the command are one hysteresis, not two offsets."""
    last = command_direction(log.current)
    t = log.t
    ups = [
        i
        for i, w in enumerate(windows)
        if w.shape.startswith("offset") and np.mean(last[(t >= w.t_start) & (t <= w.t_end)]) > 0.5
    ]
    downs = [
        i
        for i, w in enumerate(windows)
        if w.shape.startswith("offset") and np.mean(last[(t >= w.t_start) & (t <= w.t_end)]) < -0.5
    ]
    if ups and downs:
        su = np.sign(np.mean([windows[i].mean for i in ups]))
        sd = np.sign(np.mean([windows[i].mean for i in downs]))
        if su != sd and su != 0 and sd != 0:
            for i in ups + downs:
                w = windows[i]
                windows[i] = Window(w.log, w.t_start, w.t_end, w.phase, w.rms, w.mean, "hysteresis", w.lag_s)


EDGE_SHARE = 0.7  # "only at edges": this share of the residual power where the model moves fastest
EDGE_QUANTILE = 0.9  # ... i.e. in the samples above this quantile of |dp_sim/dt|
STAGE_SHARE = 0.7  # "only in one stage": this share of the excess residual power in one phase
OSC_SHARE = 0.25  # an oscillation: this share of the residual power within +-20 % of one frequency >= 5 Hz
FIT_SHARE = 0.2  # an offset / gain error / lag: explains this share of the residual power


def describe_residual(
    logs: Sequence[LogData],
    sims: Sequence[np.ndarray],
    params: PlantParams,
    sigma: Sequence[float],
    windows: Sequence[Window],
) -> dict:
    """What the residual (measured - simulated) looks like, over all logs, from the data alone:
    offset [Pa], gain error (share of the simulated pressure), lag [s] (r ~ -tau dp/dt), the dominant
    oscillation and its frequency, hysteresis (from the windows), whether it sits only at the edges (where
    the model moves fastest) or only in one stage (phase), each with the share of the residual power it
    explains, and a list of the features that stand out."""
    r_all, p_all, dp_all, lab_all, fast_all, excess = [], [], [], [], [], []
    osc = []
    for lg, ps, sg in zip(logs, sims, sigma):
        r = lg.p_meas - ps
        dp = np.gradient(ps, lg.t)
        r_all.append(r)
        p_all.append(ps)
        dp_all.append(dp)
        lab_all.append(label_phases(lg.t, lg.current, ps, params, lg.output, lg.input_values))
        fast_all.append(np.abs(dp) >= np.quantile(np.abs(dp), EDGE_QUANTILE))
        excess.append(np.maximum(r * r - sg * sg, 0.0))
        osc.append(_dominant_frequency(lg.t, r))
    r, p, dp = np.concatenate(r_all), np.concatenate(p_all), np.concatenate(dp_all)
    lab, fast, ex = np.concatenate(lab_all), np.concatenate(fast_all), np.concatenate(excess)
    ss = float(r @ r) or 1.0

    def explained(cols: list[np.ndarray]) -> tuple[np.ndarray, float]:
        A = np.column_stack(cols)
        coef, *_ = np.linalg.lstsq(A, r, rcond=None)
        return coef, 1.0 - float(np.sum((r - A @ coef) ** 2)) / ss

    one = np.ones_like(r)
    (off,), off_share = explained([one])
    (gain, _), gain_share = explained([p, one])
    (tau, _), lag_share = explained([-dp, one])
    edge_share = float(np.sum(r[fast] ** 2)) / ss
    ex_total = float(np.sum(ex)) or 1.0
    names = names_of(params)
    stage_power = {names[k]: float(np.sum(ex[lab == k])) / ex_total for k in range(len(names)) if np.any(lab == k)}
    stage = max(stage_power, key=stage_power.__getitem__) if stage_power else None
    f_osc, osc_share = max(osc, key=lambda x: x[1]) if osc else (0.0, 0.0)
    out = {
        "offset_Pa": float(off),
        "offset_share": off_share,
        "gain_error": float(gain),
        "gain_share": gain_share,
        "lag_s": float(tau),
        "lag_share": lag_share,
        "oscillation_Hz": f_osc,
        "oscillation_share": osc_share,
        "hysteresis": any(w.shape == "hysteresis" for w in windows),
        "edge_share": edge_share,
        "stage_share": stage_power,
        "rms_Pa": float(np.sqrt(ss / r.size)),
    }
    features = []
    if off_share >= FIT_SHARE:
        features.append(f"offset {off / 1e5:+.3f} bar")
    if gain_share - off_share >= FIT_SHARE:
        features.append(f"gain error {100 * gain:+.1f} %")
    if lag_share >= FIT_SHARE:
        features.append(f"{'lag' if tau > 0 else 'lead'} {abs(tau) * 1e3:.1f} ms")
    if osc_share >= OSC_SHARE:
        features.append(f"oscillation at {f_osc:.0f} Hz")
    if out["hysteresis"]:
        features.append("hysteresis")
    if edge_share >= EDGE_SHARE:
        features.append("only at the edges")
    if stage is not None and stage_power[stage] >= STAGE_SHARE:
        features.append(f"only in the {stage} phase")
    out["features"] = features or ["no simple shape (mismatch)"]
    return out


def _dominant_frequency(t: np.ndarray, r: np.ndarray, f_min: float = 5.0) -> tuple[float, float]:
    """(frequency [Hz], share of the residual's power within +-20 % of it) of the largest spectral peak >= f_min."""
    if r.size < 16:
        return 0.0, 0.0
    dt = float(np.median(np.diff(t)))
    x = (r - np.mean(r)) * np.hanning(r.size)
    P = np.abs(np.fft.rfft(x)) ** 2
    f = np.fft.rfftfreq(r.size, dt)
    total = float(np.sum(P[1:])) or 1.0
    hi = f >= f_min
    if not np.any(hi):
        return 0.0, 0.0
    k = int(np.flatnonzero(hi)[np.argmax(P[hi])])
    band = (f >= 0.8 * f[k]) & (f <= 1.2 * f[k])
    return float(f[k]), float(np.sum(P[band])) / total
