"""Bounded least squares of plant and effect parameters jointly over several logs.

Each parameter is fitted in a unit coordinate z in [0, 1] across its stated range (log-spaced when it spans
decades), so one finite-difference step and one trust region suit every parameter. The residual of log l is
(y_meas - y_sim) / span_l / sqrt(n_l), so the cost is the sum of the per-log NRMSE^2 (plant reference §7)
and every log weighs the same whatever its length. The Jacobian is a forward difference whose columns are
simulated together in one parallel batch (BatchSimulator), the point itself re-used from the cost call.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Mapping, Protocol, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..core.bounded import Bounded
from ..core.effects import get_effect
from ..core.params import ModelConfig
from ..errors import FitError
from .batchsim import Model

__all__ = [
    "Simulator",
    "FitSettings",
    "FitParam",
    "FitProblem",
    "FitResult",
    "uncertain_fit_params",
    "effect_fit_params",
    "with_values",
    "value_in",
    "calibrate",
    "bound_flags",
    "uncertainty",
    "Z_95",
]

FD_STEP = 0.01  # finite-difference step in unit coordinates (1 % of a range): above solver noise, small
# enough for the strongly curved fill-timing valley (C_d vs V_dead); 2 % stalls there
FAIL_RESIDUAL = 1.0  # normalised residual of a failed simulation (NRMSE 100 %): the optimiser backs off
# Sample-crossing steps in the FD Jacobian (see FitProblem.jac): a change of one or a few samples by more
# than EDGE_JUMP of the log's range, its run (consecutive samples changing by > EDGE_JUMP / 4) at most
# EDGE_RUN samples long, is a sharp edge crossing a sample instant, not a slope.
EDGE_JUMP = 0.04
EDGE_RUN = 3
EDGE_DROP_SHARE = 2 / 3  # share of a fit's evaluations with those steps dropped from the Jacobian


#: a fitted parameter: a plant parameter (`effect` None) or a parameter of `effect` (core.bounded)
FitParam = Bounded


def uncertain_fit_params(config: ModelConfig, names: Sequence[str] | None = None) -> list[FitParam]:
    """The config's uncertain parameters (plant reference §4 table) within their ranges."""
    out = []
    for n, r in config.uncertain.items():
        if names is None or n in names:
            nominal = min(max(float(getattr(config.params, n)), r.min), r.max)
            out.append(Bounded(n, nominal, r.min, r.max, config.plant.spec(n).unit))
    return out


MAX_EFFECT_PARAMS = 2  # fit at most the first two parameters of an effect (the rest stay at their defaults)


def effect_fit_params(effect_id: str, max_params: int = MAX_EFFECT_PARAMS) -> list[FitParam]:
    """An effect's parameters as fit parameters: log-scaled when flagged, square-scaled when they start at 0."""
    eff = get_effect(effect_id)
    out = []
    for p in eff.params[:max_params]:
        sc = "log" if p.scale == "log" else "sq" if p.min == 0.0 and p.default == 0.0 else "lin"
        out.append(p.replace(scale=sc, effect=effect_id))
    return out


def with_values(fixed: Model, params: Sequence[FitParam], z: Sequence[float] | np.ndarray) -> Model:
    """`fixed` with the parameters set from their unit coordinates z: plant parameters into its values, an
    effect's into that effect's (the others kept)."""
    plant = dict(fixed.params)
    effects = {k: dict(v) for k, v in fixed.effects.items()}
    for p, zi in zip(params, z):
        if p.effect is None:
            plant[p.name] = p.from_unit(zi)
        else:
            effects.setdefault(p.effect, {})[p.name] = p.from_unit(zi)
    return Model(plant, effects)


def value_in(fixed: Model, p: FitParam) -> float:
    """The value `fixed` gives parameter p (its default where the model leaves it unset)."""
    if p.effect is None:
        return float(fixed.params.get(p.name, p.default))
    return float(fixed.effects.get(p.effect, {}).get(p.name, p.default))


@dataclass
class FitResult:
    params: list[FitParam]
    z: np.ndarray
    model: Model
    nrmse: list[float]  # per fitted log
    cost: float  # sum of NRMSE^2 over the fitted logs
    n_sims: int = 0
    history: list[float] = field(default_factory=list)

    @property
    def values(self) -> dict[str, float]:
        return {p.key: p.from_unit(z) for p, z in zip(self.params, self.z)}

    @property
    def mean_nrmse(self) -> float:
        return float(np.mean(self.nrmse)) if self.nrmse else float("nan")


class FitLog(Protocol):
    """A log as the fitting path sees it: the judged output as measured, its length and its range."""

    @property
    def name(self) -> str: ...
    @property
    def p_meas(self) -> np.ndarray: ...
    @property
    def n(self) -> int: ...
    @property
    def span(self) -> float: ...


class Simulator(Protocol):
    """What the one fitting path needs of a simulator: its logs and the judged output of many models on
    them (None where a simulation failed). `BatchSimulator` is the plants' one (the compiled batch kernel);
    `byom.adapter.ModelSimulator` adapts a bring-your-own model and its sample masks."""

    n_sims: int

    @property
    def logs(self) -> Sequence[FitLog]: ...

    def run(
        self, models: Sequence[Model], log_indices: Sequence[int] | None = None
    ) -> list[list[np.ndarray | None]]: ...


@dataclass(frozen=True)
class FitSettings:
    """Numerical settings of the fitting path (the defaults suit the plants' compiled simulations).

    `fd_step` is the forward-difference step in unit coordinates; `drop_edges` runs the first leg of a fit
    without the sample-crossing steps of sharp edges in the Jacobian (FitProblem.jac); `xtol` / `ftol` are
    scipy's trust-region stops."""

    fd_step: float = FD_STEP
    drop_edges: bool = True
    xtol: float = 1e-4
    ftol: float = 1e-4


class FitProblem:
    """Residuals of a parametrised model on a subset of the simulator's logs."""

    def __init__(
        self,
        sim: Simulator,
        params: Sequence[FitParam],
        fixed: Model,
        log_indices: Sequence[int],
        fd_step: float = FD_STEP,
    ):
        self.sim = sim
        self.params = list(params)
        self.fixed = fixed
        self.log_indices = list(log_indices)
        self.fd_step = fd_step
        self.drop_edges = True  # Jacobian without sample-crossing steps of sharp edges (see jac)
        self._cache: dict[bytes, np.ndarray] = {}

    def model(self, z: np.ndarray) -> Model:
        return with_values(self.fixed, self.params, z)

    def _residual(self, sims: Sequence[np.ndarray | None]) -> np.ndarray:
        parts = []
        for li, ps in zip(self.log_indices, sims):
            log = self.sim.logs[li]
            if ps is None:
                parts.append(np.full(log.n, FAIL_RESIDUAL / math.sqrt(log.n)))
            else:
                parts.append((log.p_meas - ps) / (log.span * math.sqrt(log.n)))
        return np.concatenate(parts)

    def residuals_many(self, Z: Sequence[np.ndarray]) -> list[np.ndarray]:
        """Residual vectors of many points in one batch (cached by point)."""
        keys = [np.asarray(z, dtype=np.float64).tobytes() for z in Z]
        todo = [k for k in dict.fromkeys(keys) if k not in self._cache]
        if todo:
            models = [self.model(np.frombuffer(k)) for k in todo]
            out = self.sim.run(models, self.log_indices)
            for k, sims in zip(todo, out):
                self._cache[k] = self._residual(sims)
        if len(self._cache) > 64:  # keep memory bounded: drop the oldest
            for k in list(self._cache)[: len(self._cache) - 64]:
                if k not in keys:
                    del self._cache[k]
        return [self._cache[k] for k in keys]

    def fun(self, z: np.ndarray) -> np.ndarray:
        return self.residuals_many([z])[0]

    def jac(self, z: np.ndarray) -> np.ndarray:
        z = np.asarray(z, dtype=np.float64)
        pts, steps = [], []
        for k in range(z.size):
            h = self.fd_step if z[k] + self.fd_step <= 1.0 else -self.fd_step
            zk = z.copy()
            zk[k] += h
            pts.append(zk)
            steps.append(h)
        res = self.residuals_many([z] + pts)
        r0 = res[0]
        keep = self._drop_edge_crossings if self.drop_edges else (lambda d: d)
        return np.column_stack([keep(rk - r0) / h for rk, h in zip(res[1:], steps)])

    def _drop_edge_crossings(self, d: np.ndarray) -> np.ndarray:
        """The FD difference without sample-crossing steps of sharp edges (zeroed).

        The fill end and the release end are edges faster than the sampling (~10 % of the range within a
        fraction of a millisecond). Point-sampled, their residual is a step function of every timing
        parameter: where an FD step moves such an edge across a sample instant, that one sample changes by
        the whole edge height, and where it does not, nothing changes. A smooth dependence moves a sample by
        a few per mille per 1 % parameter step, so one 20 % spike outweighs the whole column: Gauss-Newton
        then takes that timing direction for stiff and crawls (seed 2 case_022: a dead time stalled at
        1.05 % NRMSE where it fits to the noise), and only candidates that keep the edges sharp suffer
        (a sensor lag rounds them and has no such entries). The cost itself still counts those samples.
        """
        out = d.copy()
        a = 0
        for li in self.log_indices:
            n = self.sim.logs[li].n
            seg = out[a : a + n]
            big = np.abs(seg) * math.sqrt(n)  # |change| / range, per sample
            on = np.concatenate(([False], big > EDGE_JUMP / 4, [False]))
            edges = np.flatnonzero(on[1:] != on[:-1])
            for s0, s1 in zip(edges[::2], edges[1::2]):  # runs [s0, s1)
                if s1 - s0 <= EDGE_RUN and big[s0:s1].max() > EDGE_JUMP:
                    seg[s0:s1] = 0.0
            a += n
        return out

    def per_log_nrmse(self, z: np.ndarray) -> list[float]:
        r = self.fun(z)
        out, a = [], 0
        for li in self.log_indices:
            n = self.sim.logs[li].n
            out.append(float(np.sqrt(np.sum(r[a : a + n] ** 2))))
            a += n
        return out


def calibrate(
    sim: Simulator,
    params: Sequence[FitParam],
    fixed: Model,
    log_indices: Sequence[int],
    z0: np.ndarray | None = None,
    max_nfev: int = 30,
    on_iter: Callable[[], None] | None = None,
    settings: FitSettings | None = None,
) -> FitResult:
    """Bounded least squares (trust-region reflective) from z0 (default: the fixed model's values / mid-range).

    THE fitting path of the package: every plant's calibration and effect fits, and bring-your-own models
    through their adapter (byom.adapter), go through it."""
    st = settings or FitSettings()
    prob = FitProblem(sim, params, fixed, log_indices, fd_step=st.fd_step)
    if not prob.params:
        z = np.zeros(0)
        nr = prob.per_log_nrmse(z)
        return FitResult([], z, prob.model(z), nr, float(np.sum(np.square(nr))), 0)
    if z0 is None:
        z0 = np.array(
            [
                p.to_unit(fixed.params.get(p.name, 0.5 * (p.min + p.max))) if p.effect is None else 0.5
                for p in prob.params
            ]
        )
    z0 = np.clip(np.asarray(z0, dtype=np.float64), 0.0, 1.0)
    n0 = sim.n_sims
    history: list[float] = []

    def fun(z):
        r = prob.fun(z)
        history.append(float(r @ r))
        return r

    def jac(z):
        J = prob.jac(z)
        if on_iter is not None:
            on_iter()
        return J

    def cost(z):
        r = prob.fun(z)
        return float(r @ r)

    # Two legs: first without the sample-crossing steps of sharp edges in the Jacobian (FitProblem.jac),
    # so timing parameters can travel; then with the plain forward differences for the rest of the
    # budget. The cost still counts the edge samples, whose small steps a Jacobian without them does not
    # predict: near the minimum such steps reject trust-region steps until the region collapses (an
    # xtol stop), where the plain differences, not slopes but of the right size, keep the steps short.
    z, left = z0, max_nfev
    try:
        legs = ((True, max(1, round(EDGE_DROP_SHARE * max_nfev))), (False, max_nfev)) if st.drop_edges else ()
        for drop_edges, budget in legs or ((False, max_nfev),):
            budget = min(budget, left)
            if budget < 1:
                break
            prob.drop_edges = drop_edges
            sol = least_squares(
                fun,
                z,
                jac=jac,
                bounds=(0.0, 1.0),
                method="trf",
                x_scale=1.0,
                max_nfev=budget,
                ftol=st.ftol,
                xtol=st.xtol,
                gtol=1e-10,
            )
            left -= sol.nfev
            z_end = np.clip(sol.x, 0.0, 1.0)
            if cost(z_end) < cost(z):
                z = z_end
    except (ValueError, np.linalg.LinAlgError) as exc:
        raise FitError(f"least-squares fit of {', '.join(p.key for p in prob.params)} failed: {exc}") from None
    nr = prob.per_log_nrmse(z)
    return FitResult(prob.params, z, prob.model(z), nr, float(np.sum(np.square(nr))), sim.n_sims - n0, history)


def bound_flags(result: FitResult, tol: float = 0.02) -> list[dict]:
    """Parameters that ended within `tol` (unit coordinate) of a bound: evidence of missing physics (seed 002)."""
    out = []
    for p, z in zip(result.params, result.z):
        if z <= tol or z >= 1.0 - tol:
            out.append(
                {
                    "parameter": p.key,
                    "value": p.from_unit(z),
                    "bound": "min" if z <= tol else "max",
                    "range": [p.min, p.max],
                    "unit": p.unit,
                }
            )
    return out


Z_95 = 1.959963984540054  # two-sided 95 % quantile of the normal distribution


def uncertainty(
    sim: Simulator,
    res: FitResult,
    log_indices: Sequence[int],
    corr_length: float,
    settings: FitSettings | None = None,
) -> dict[str, dict]:
    """Standard error and 95 % confidence interval of every fitted parameter, {key: {...}}.

    From the Jacobian of the weighted residual at the fit (Gauss-Newton: cov = (J^T W J)^-1), each log's
    rows weighted by the inverse of its own residual variance per sample, and inflated by the residual's
    correlation length in samples (neighbouring residual samples are not independent: the same N_eff as
    the diagnosis' BIC). The interval is taken in the unit coordinate and mapped to values, so it respects
    the range and the log / square scalings; `slope` is d cost / d z there (a parameter at a bound whose
    cost still falls outwards would go beyond its range if it could).
    """
    if not res.params:
        return {}
    prob = FitProblem(sim, res.params, res.model, log_indices, fd_step=(settings or FitSettings()).fd_step)
    J = prob.jac(res.z)
    r = prob.fun(res.z)
    w = np.empty_like(r)
    a = 0
    for li in prob.log_indices:
        n = sim.logs[li].n
        w[a : a + n] = 1.0 / max(float(np.sqrt(np.mean(r[a : a + n] ** 2))), 1e-12)
        a += n
    Jw = J * w[:, None]
    cov = max(float(corr_length), 1.0) * np.linalg.pinv(Jw.T @ Jw, rcond=1e-12)
    grad = 2.0 * J.T @ r
    out = {}
    for k, (p, z) in enumerate(zip(res.params, res.z)):
        se_z = float(np.sqrt(max(cov[k, k], 0.0)))
        lo_z, hi_z = z - Z_95 * se_z, z + Z_95 * se_z
        out[p.key] = {
            "value": p.from_unit(z),
            "se": abs(p.slope(z)) * se_z,
            "se_unit": se_z,
            "ci95": [p.from_unit(lo_z), p.from_unit(hi_z)],
            "ci95_reaches_min": bool(lo_z <= 0.0),
            "ci95_reaches_max": bool(hi_z >= 1.0),
            "slope": float(grad[k]),
            "unit": p.unit,
        }
    return out


def fixed_model(values: Mapping[str, float], effects: Mapping[str, Mapping[str, float]] | None = None) -> Model:
    return Model(dict(values), {k: dict(v) for k, v in (effects or {}).items()})
