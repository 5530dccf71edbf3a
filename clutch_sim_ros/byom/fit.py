"""Fit / predict / score a base model with a chain of effects, by bounded least squares on free-run output.

Every fit is of the FREE-RUN simulation (no one-step-ahead prediction): the model sees only the input,
so a good held-out score means the physics, not the measured output, carries the prediction. The fit is
the package's one fitting path (`analysis.calibrate`: bounded parameters in [0, 1] unit coordinates, log
for `log_scale` ones, trust-region least squares) through `byom.adapter.ModelSimulator`; a cheap grid
screen picks the starting points for the effect parameters (dead times, resonances and play widths have
local minima) before the best few are refined.
"""
from __future__ import annotations

import itertools
import math
from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..analysis.batchsim import Model
from ..analysis.calibrate import FitProblem, FitSettings, calibrate
from ..analysis.calibrate import FitResult as CalibrationResult
from ..errors import ConfigError, FitError
from .adapter import ModelSimulator, apply_chain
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
    nfev: int = 0  # free runs of the record the fit took
    success: bool = True
    params: list[Param] = field(default_factory=list, repr=False)  # the fitted parameters (the fit's layout)
    z: np.ndarray | None = field(default=None, repr=False)  # their unit coordinates at the fit
    simulator: ModelSimulator | None = field(default=None, repr=False)
    fit: CalibrationResult | None = field(default=None, repr=False)  # the fitting path's own result


def predict(model: BaseModel, effects: Sequence[Effect], base_values: Mapping[str, float],
            effect_values: Sequence[Mapping[str, float]], t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Free-run output of base model + effects (input effects in list order, then the model, then output
    effects in list order)."""
    return apply_chain(model, effects, base_values, effect_values, np.asarray(t, dtype=np.float64), u)


def _layout(model: BaseModel, effects: Sequence[Effect], fit_base: bool) -> list[Param]:
    """Every free parameter: the base model's (effect None), then each effect's (effect = its id)."""
    lay: list[Param] = list(model.params) if fit_base else []
    for e in effects:
        lay += [p.replace(effect=e.id) for p in e.bound_params]
    return lay


def _start_grid(lay: Sequence[Param], z0: np.ndarray, free_from: int, max_points: int) -> list[np.ndarray]:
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


#: the fitting path's settings for user models: a fine forward-difference step (their outputs are smooth
#: free runs, not sampled edges of a stiff plant), and scipy's tight default stops
SETTINGS = FitSettings(fd_step=1e-3, drop_edges=False, xtol=1e-8, ftol=1e-8)


def fit(model: BaseModel, effects: Sequence[Effect], data: Dataset, *, base_start: Mapping[str, float] | None = None,
        effect_start: Sequence[Mapping[str, float]] | None = None, fit_base: bool = True, n_refine: int = 3,
        max_starts: int = 28, max_nfev: int = 300) -> FitResult:
    """Bounded least squares of base (+ effects) on the fit samples; scored on the validation samples.

    The fit runs on the package's one fitting path (`analysis.calibrate.calibrate`, through the adapter
    `byom.adapter.ModelSimulator`). `base_start` (e.g. the calibrated base values) and `effect_start` (e.g.
    values from an earlier stage) seed the search; effect parameters without a start are screened on a grid
    first, and the best `n_refine` starts are refined.
    """
    effects = list(effects)
    base0 = dict(model.values())
    if base_start:
        base0.update({k: float(v) for k, v in base_start.items() if k in base0})
    lay = _layout(model, effects, fit_base)
    if not lay:
        raise FitError(f"model {model.name}: nothing to fit (no parameters)")
    known = list(effect_start or [])
    start_values = [{p.name: float(known[i][p.name]) if i < len(known) and p.name in known[i] else p.value
                     for p in e.bound_params} for i, e in enumerate(effects)]
    z0 = np.empty(len(lay))
    free_from = len(lay)
    owner = {e.id: i for i, e in enumerate(effects)}
    for j, p in enumerate(lay):
        if p.effect is None:
            z0[j] = p.to_unit(base0[p.name])
        else:
            i = owner[p.effect]
            z0[j] = p.to_unit(start_values[i][p.name])
            if not (i < len(known) and p.name in known[i]):
                free_from = min(free_from, j)
    sim = ModelSimulator(model, effects, data, {"fit": data.fit, "validate": data.validate})
    fixed = Model(base0, {e.id: dict(v) for e, v in zip(effects, start_values)})
    starts = _start_grid(lay, z0, free_from, max_starts)
    screen = FitProblem(sim, lay, fixed, [0], fd_step=SETTINGS.fd_step).residuals_many(starts)
    order = np.argsort([float(r @ r) for r in screen])[: max(1, n_refine)]
    try:
        fits = [calibrate(sim, lay, fixed, [0], z0=starts[j], max_nfev=max_nfev, settings=SETTINGS) for j in order]
    except FitError as exc:
        raise FitError(f"model {model.name} + {[e.id for e in effects]}: {exc}") from None
    best = min(fits, key=lambda r: r.cost)
    b = {**base0, **{k: float(v) for k, v in best.model.params.items()}}
    ev = [dict(best.model.effects[e.id]) for e in effects]
    y_sim = apply_chain(model, effects, b, ev, data.t, data.u)
    k = len(lay)
    r_fit, r_val, n_fit, n_val, aic, bic = _scores(data, y_sim, k)
    at_bounds = []
    for zj, p in zip(best.z, lay):
        where = model.name if p.effect is None else p.effect
        side = p.at_bound(zj, 1e-3)
        if side and getattr(p, side) != p.value:
            at_bounds.append(f"{where}.{p.name} at its {'lower' if side == 'min' else 'upper'} bound "
                             f"({p.from_unit(zj):.4g} {p.unit})".rstrip())
    return FitResult(tuple(e.id for e in effects), b, ev, y_sim, r_fit, r_val, n_fit, n_val, k, int(data.fit.sum()),
                     aic, bic, at_bounds, sim.n_sims, True, lay, best.z, sim, best)
