"""Fit / predict / score a base model with a chain of effects, by bounded least squares on free-run output.

Every fit is of the FREE-RUN simulation (no one-step-ahead prediction): the model sees only the input,
so a good held-out score means the physics, not the measured output, carries the prediction. Parameters
are fitted in [0, 1] coordinates (log for `log_scale` ones) so one finite-difference step suits all of
them; a cheap grid screen picks the starting points for the effect parameters (dead times, resonances
and play widths have local minima) before `scipy.optimize.least_squares` refines the best few.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..errors import ConfigError, FitError, SimulationError
from .effects import Effect, SignalScale
from .model import BaseModel, Param

__all__ = ["Dataset", "FitResult", "predict", "fit", "rmse", "nrmse", "NRMSE_SOURCE", "noise_floor"]

try:  # the project's metric (plant reference §7) when the analysis package provides it
    from ..analysis.metrics import noise_floor as _noise_floor
    from ..analysis.metrics import nrmse as _nrmse

    NRMSE_SOURCE = "clutch_sim_ros.analysis.metrics"
except ImportError:  # pragma: no cover - fallback when analysis is absent
    NRMSE_SOURCE = "clutch_sim_ros.byom.fit (local)"

    def _nrmse(measured: np.ndarray, simulated: np.ndarray) -> float:
        span = float(np.ptp(measured))
        return float(np.sqrt(np.mean(((measured - simulated) / span) ** 2))) if span > 0 else float("inf")

    def _noise_floor(y: np.ndarray) -> float:
        d2 = np.diff(np.asarray(y, dtype=np.float64), 2)
        return float(np.median(np.abs(d2 - np.median(d2))) / 0.6744897501960817 / np.sqrt(6.0))


def rmse(measured: np.ndarray, simulated: np.ndarray) -> float:
    """Root-mean-square error in the data's own units."""
    return float(np.sqrt(np.mean((np.asarray(measured) - np.asarray(simulated)) ** 2)))


def nrmse(measured: np.ndarray, simulated: np.ndarray) -> float:
    """RMSE / measured range (plant reference §7), from analysis.metrics when available."""
    return _nrmse(np.asarray(measured, dtype=np.float64), np.asarray(simulated, dtype=np.float64))


def noise_floor(y: np.ndarray) -> float:
    return float(_noise_floor(np.asarray(y, dtype=np.float64)))


@dataclass
class Dataset:
    """One recording and its protocol: `fit` and `validate` are boolean masks over the samples.

    The whole record is always simulated from its first sample (free run); the masks only choose which
    samples the loss (fit) or the score (validate) looks at.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    fit: np.ndarray
    validate: np.ndarray
    name: str = "data"
    time_unit: str = "s"
    input_name: str = "u"
    output_name: str = "y"
    output_unit: str = ""
    protocol: str = ""

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=np.float64)
        self.u = np.asarray(self.u, dtype=np.float64)
        self.y = np.asarray(self.y, dtype=np.float64)
        self.fit = np.asarray(self.fit, dtype=bool)
        self.validate = np.asarray(self.validate, dtype=bool)
        n = self.t.size
        if n < 10:
            raise ConfigError(f"{self.name}: need at least 10 samples, got {n}")
        for label, arr in (("input", self.u), ("output", self.y), ("fit mask", self.fit),
                           ("validation mask", self.validate)):
            if arr.shape[0] != n:
                raise ConfigError(f"{self.name}: {label} has {arr.shape[0]} rows, time has {n}")
        for label, arr in (("time", self.t), ("input", self.u), ("output", self.y)):
            if not np.all(np.isfinite(arr)):
                k = int(np.argmax(~np.isfinite(arr.reshape(n, -1)).any(axis=1)))
                raise ConfigError(f"{self.name}: non-finite {label} at row {k + 1}")
        dt = np.diff(self.t)
        if np.any(dt <= 0):
            raise ConfigError(f"{self.name}: time not strictly increasing at row {int(np.argmax(dt <= 0)) + 2}")
        if np.max(np.abs(dt - np.median(dt))) > 0.01 * np.median(dt):
            raise ConfigError(f"{self.name}: time is not uniformly sampled (needed by the effect filters)")
        if self.fit.sum() < 5 or self.validate.sum() < 5:
            raise ConfigError(f"{self.name}: fit ({int(self.fit.sum())}) and validation ({int(self.validate.sum())}) "
                              "parts need at least 5 samples each")

    @property
    def scale(self) -> SignalScale:
        u0 = self.u if self.u.ndim == 1 else self.u[:, 0]
        return SignalScale.from_signals(self.t, u0, self.time_unit, self.y)


@dataclass
class FitResult:
    """Fitted values and scores of one model chain (base + effects)."""

    effects: tuple[str, ...]
    base_values: dict[str, float]
    effect_values: list[dict[str, float]]
    y_sim: np.ndarray
    rmse_fit: float
    rmse_validation: float
    nrmse_fit: float
    nrmse_validation: float
    n_params: int
    n_fit: int
    aic: float
    bic: float
    at_bounds: list[str] = field(default_factory=list)
    nfev: int = 0
    success: bool = True


def _apply_chain(model: BaseModel, effects: Sequence[Effect], base_values: Mapping[str, float],
                 effect_values: Sequence[Mapping[str, float]], t: np.ndarray, u: np.ndarray) -> np.ndarray:
    u_eff = np.array(u, dtype=np.float64, copy=True)
    for eff, vals in zip(effects, effect_values):
        if eff.where == "input":
            if u_eff.ndim == 1:
                u_eff = np.asarray(eff.apply(u_eff, t, vals), dtype=np.float64)
            else:  # effects act on the first input channel
                u_eff[:, 0] = eff.apply(u_eff[:, 0], t, vals)
    y = model.simulate(base_values, t, u_eff)
    for eff, vals in zip(effects, effect_values):
        if eff.where == "output":
            y = np.asarray(eff.apply(y, t, vals), dtype=np.float64)
    return y


def predict(model: BaseModel, effects: Sequence[Effect], base_values: Mapping[str, float],
            effect_values: Sequence[Mapping[str, float]], t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Free-run output of base model + effects (input effects in list order, then the model, then output
    effects in list order)."""
    if len(effects) != len(effect_values):
        raise ConfigError(f"{len(effects)} effects but {len(effect_values)} value sets")
    return _apply_chain(model, effects, base_values, effect_values, np.asarray(t, dtype=np.float64), u)


def _layout(model: BaseModel, effects: Sequence[Effect], fit_base: bool) -> list[tuple[int, Param]]:
    """(owner, param) for every free parameter; owner -1 = base model, i = effects[i]."""
    lay: list[tuple[int, Param]] = [(-1, p) for p in model.params] if fit_base else []
    for i, e in enumerate(effects):
        lay += [(i, p) for p in e.bound_params]
    return lay


def _unpack(z: np.ndarray, lay: Sequence[tuple[int, Param]], base_fixed: Mapping[str, float],
            n_eff: int) -> tuple[dict[str, float], list[dict[str, float]]]:
    base = dict(base_fixed)
    effv: list[dict[str, float]] = [{} for _ in range(n_eff)]
    for zi, (owner, p) in zip(z, lay):
        v = p.from_unit(zi)
        if owner < 0:
            base[p.name] = v
        else:
            effv[owner][p.name] = v
    return base, effv


def _start_grid(lay: Sequence[tuple[int, Param]], z0: np.ndarray, free_from: int, max_points: int) -> list[np.ndarray]:
    """Starting points: z0, plus a small grid over the parameters from index `free_from` on."""
    idx = list(range(free_from, len(lay)))
    if not idx:
        return [z0]
    levels = {1: (0.1, 0.3, 0.5, 0.7, 0.9), 2: (0.15, 0.5, 0.85), 3: (0.2, 0.5, 0.8)}.get(len(idx), (0.25, 0.75))
    pts = [z0]
    for combo in itertools.product(levels, repeat=len(idx)):
        z = z0.copy()
        z[idx] = combo
        pts.append(z)
        if len(pts) >= max_points:
            break
    return pts


def _scores(data: Dataset, y_sim: np.ndarray, k: int) -> tuple[float, float, float, float, float, float]:
    f, v = data.fit, data.validate
    r_fit = rmse(data.y[f], y_sim[f])
    r_val = rmse(data.y[v], y_sim[v])
    n = int(f.sum())
    rss = max(r_fit ** 2 * n, 1e-300)
    aic = n * math.log(rss / n) + 2 * k
    bic = n * math.log(rss / n) + k * math.log(n)
    return r_fit, r_val, nrmse(data.y[f], y_sim[f]), nrmse(data.y[v], y_sim[v]), aic, bic


def fit(model: BaseModel, effects: Sequence[Effect], data: Dataset, *, base_start: Mapping[str, float] | None = None,
        effect_start: Sequence[Mapping[str, float]] | None = None, fit_base: bool = True, n_refine: int = 3,
        max_starts: int = 28, max_nfev: int = 300) -> FitResult:
    """Bounded least squares of base (+ effects) on the fit samples; scored on the validation samples.

    `base_start` (e.g. the calibrated base values) and `effect_start` (e.g. values from an earlier stage)
    seed the search; effect parameters without a start are screened on a grid.
    """
    effects = list(effects)
    base0 = dict(model.values())
    if base_start:
        base0.update({k: float(v) for k, v in base_start.items() if k in base0})
    lay = _layout(model, effects, fit_base)
    if not lay:
        raise FitError(f"model {model.name}: nothing to fit (no parameters)")
    known = list(effect_start or [])
    z0 = np.empty(len(lay))
    free_from = len(lay)
    for j, (owner, p) in enumerate(lay):
        if owner < 0:
            z0[j] = p.to_unit(min(max(base0[p.name], p.min), p.max))
        elif owner < len(known) and p.name in known[owner]:
            z0[j] = p.to_unit(min(max(known[owner][p.name], p.min), p.max))
        else:
            z0[j] = p.to_unit(p.value)
            free_from = min(free_from, j)
    f = data.fit

    def resid(z: np.ndarray) -> np.ndarray:
        b, ev = _unpack(z, lay, base0, len(effects))
        try:
            y = _apply_chain(model, effects, b, ev, data.t, data.u)
        except SimulationError:
            return np.full(int(f.sum()), 1e6)
        return y[f] - data.y[f]

    starts = _start_grid(lay, z0, free_from, max_starts)
    costs = [float(np.sum(resid(z) ** 2)) for z in starts]
    order = np.argsort(costs)[: max(1, n_refine)]
    best = None
    nfev = 0
    for j in order:
        try:
            r = least_squares(resid, starts[j], bounds=(0.0, 1.0), diff_step=1e-3, x_scale=1.0,
                              max_nfev=max_nfev, method="trf")
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise FitError(f"model {model.name} + {[e.id for e in effects]}: least squares failed: {exc}") from exc
        nfev += int(r.nfev)
        if best is None or r.cost < best.cost:
            best = r
    assert best is not None
    b, ev = _unpack(best.x, lay, base0, len(effects))
    y_sim = _apply_chain(model, effects, b, ev, data.t, data.u)
    k = len(lay)
    r_fit, r_val, n_fit, n_val, aic, bic = _scores(data, y_sim, k)
    at_bounds = []
    for zj, (owner, p) in zip(best.x, lay):
        where = model.name if owner < 0 else effects[owner].id
        if (zj <= 1e-3 and p.min != p.value) or (zj >= 1 - 1e-3 and p.max != p.value):
            side = "lower" if zj <= 1e-3 else "upper"
            at_bounds.append(f"{where}.{p.name} at its {side} bound ({p.from_unit(zj):.4g} {p.unit})".rstrip())
    return FitResult(tuple(e.id for e in effects), b, ev, y_sim, r_fit, r_val, n_fit, n_val, k, int(f.sum()),
                     aic, bic, at_bounds, nfev, bool(best.success))
