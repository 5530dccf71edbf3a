"""Model-vs-bench diagnosis: calibrate, locate the mismatch, rank missing-physics candidates out of sample.

    result = diagnose(load_config(), load_logs(paths, p_s), DiagnoseOptions(jobs=2))

1. Base calibration: the uncertain parameters (plant reference §4, within their ranges) jointly over the
   fit logs, and again over all logs for the report (warm start).
2. Locate: residual windows of the calibrated base model (locate.py).
3. Candidates, coarse to fine: every effect's strength on a grid (others at their typical values, uncertain
   parameters at the base calibration), all in one parallel batch; then a short bounded least-squares
   polish of effect + uncertain parameters from the best grid point, for the promising candidates.
0. The logs are put in a canonical order (by content), so the answer does not depend on their order.
4. Ranking by out-of-sample evidence: the base and the leading candidates are validated leave one log out
   (refitted without each log in turn, simulated on it). score = NRMSE_validation * exp(dBIC_fit / (2 N_eff)), dBIC against the calibrated base on the fit
   logs with N_eff the number of independent residual samples (residual correlation length accounted for):
   held-out error, times the penalised in-sample gain. Among nested candidates (Effect.nests: a sensor lag
   with no lag share is a dead time) the simpler leads unless the richer one's BIC is lower by > 10. The
   answer is `none` unless the best candidate removes a clear part of the base model's error *above the
   noise floor* on the held-out data (less of it when the in-sample evidence is very strong).
   The named strength's 95 % interval (Jacobian at the fit, residual correlation accounted for) must not
   reach its off value. Nothing named while the error stands well out of the noise: `unexplained`, with a
   description of the residual and the closest entries and why each was rejected.
5. Forward selection: with a named effect in the model, the search again (up to three effects), then
   every named effect refitted jointly.
6. Uncertain parameters that the base calibration drives to a bound are flagged (seed 002's lesson: a fit
   that needs C_d at its limit is compensating for physics the model lacks), with the evidence.
"""

from __future__ import annotations

import copy
import hashlib
import math
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any, Callable, Mapping, Sequence, TypeGuard, cast

import numpy as np
from scipy.stats import qmc

from ..core.effects import effect_ids, effects_for, get_effect
from ..core.params import ModelConfig
from ..errors import FitError
from .batchsim import BatchSimulator, Model, map_fits, set_jobs
from .calibrate import (
    FitParam,
    FitProblem,
    FitResult,
    bound_flags,
    calibrate,
    effect_fit_params,
    uncertain_fit_params,
    uncertainty,
    value_in,
    with_values,
)
from .dataset import LogData
from .locate import Window, describe_residual, locate_windows
from .metrics import bic_of, corr_length, effective_samples, likelihood_ratio, noise_floor, nrmse
from .policy import EvidencePolicy
from .selection import Selection, forward_selection

__all__ = ["DiagnoseOptions", "Candidate", "Diagnosis", "diagnose", "model_config", "answer_config"]

GRID_FACTORS = (0.1, 0.25, 0.5, 1.0, 1.5, 2.0, 4.0, 8.0)  # x the effect's typical strength
# The decision rule is the policy object `DiagnoseOptions.policy` (analysis/policy.py). Its defaults and why:
# "unexplained" needs the base error >= 2 noise sigmas out held out and in-sample (every effect case of seeds 2
# and 5 was >= 2.5 in-sample); an effect is named only where the residual stands 2 sigmas out in-sample: below,
# the base (or the model with the effects named so far) fits within the noise and model-form slack (seed 51
# case_011, effect-free: 1.1 sigma, and entrained air "removed" 21 % of it with dBIC -50).
DEFAULT_POLICY = EvidencePolicy()
N_CLOSEST = 3  # catalogue entries reported as the closest, with why each was rejected
NEXT_POLISH_TOP = 4  # forward selection: polish / refine fewer candidates in the searches after the first
NEXT_REFINE_TOP = 2
# the next search's refit replaces the named stages' fit only when it leaves this much less held out: equal
# models differ in the last digits (125_021: 2e-15) and must not flip which one the report is judged on
REFIT_TOLERANCE = 1e-9
POLISH_STARTS = 2  # polish each candidate from its best two starts (calibrated, nominal, profile)
PROFILE_SV_REL = 0.01  # profile correction: base Jacobian directions above 1 % of the largest singular value
FAIR_BASE_PATH = (0.3,)  # fair base: the candidate's strength lowered to these fractions before 0 ...
FAIR_BASE_LEG_NFEV = 4  # ... with this many evaluations of the uncertain values at each


@dataclass
class DiagnoseOptions:
    candidates: Sequence[str] | None = None  # effect ids (default: the whole catalogue)
    validation: Sequence[int] | None = None  # indices of held-out logs (default: leave one log out in turn)
    jobs: int | None = None  # threads: numba's, and independent fits side by side (map_fits); None: all cores
    base_nfev: int = 30
    polish_nfev: int = 5
    final_nfev: int = 6
    polish_top: int = 10  # polish at most this many screened candidates
    refine_top: int = 3  # ... and refine the best few of those further
    refine_nfev: int = 12
    profile_nfev: int = 4  # uncertain-only refit at each candidate's profile start
    validate_top: int = 3  # leave-one-out validation of the best few (in-sample BIC)
    loo_nfev: int = 4  # refit of a model on a fold's training logs (warm start)
    progress: bool = True
    uncertain: Sequence[str] | None = None  # restrict the calibrated parameters (default: all uncertain)
    max_effects: int = 3  # forward selection: name at most this many effects
    # an unexplained answer first checks whether the base beyond its ranges reaches the logs (a global search,
    # the costliest part of a stage); off for the stops of `_other_first`'s orders, and for a greedy stop whose
    # verdict decides nothing but the "may be partial" sentence (`_stop_verdict_decides`): there it can turn the
    # stop's `unexplained` into `none`, but not change what the answer names or leaves
    check_out_of_range: bool = True
    # an `unexplained` answer whose base comes clearly nearer beyond its ranges: the whole diagnosis again with every
    # uncertain range widened (`_beyond_ranges`); off inside that search (it widens once)
    search_beyond_ranges: bool = True
    # ... which calibrates stage 1's base from the values the out-of-range check found (a start, not a bound) ...
    base_start: Mapping[str, float] | None = None
    # ... and has no rival check: its base may already leave the stated ranges, the rival's question
    rival_check: bool = True
    policy: EvidencePolicy = field(default_factory=EvidencePolicy)  # when an effect is named (analysis/policy.py)


@dataclass
class Candidate:
    effect: str
    params: dict[str, float]
    uncertain: dict[str, float]
    nrmse_fit: float
    nrmse_validation: float
    bic: float
    dbic: float
    score: float
    n_params: int
    screened_only: bool = False
    heldout_per_log: dict[int, float] = field(default_factory=dict, repr=False)  # canonical log index -> NRMSE

    def to_dict(self) -> dict[str, Any]:
        return {
            "effect": self.effect,
            "params": self.params,
            "nrmse_fit": self.nrmse_fit,
            "nrmse_validation": self.nrmse_validation,
            "score": self.score,
            "bic": self.bic,
            "delta_bic": self.dbic,
            "n_params": self.n_params,
            "uncertain": self.uncertain,
            "polished": not self.screened_only,
        }


@dataclass
class Diagnosis:
    effect: str
    explanation: str
    ranking: list[Candidate]
    base: Candidate
    nrmse_before: float
    nrmse_calibrated: float
    nrmse_after: float
    per_log: list[dict[str, Any]]
    windows: list[Window]
    calibrated: dict[str, float]
    final_model: Model
    flags: list[dict[str, Any]]
    fit_logs: list[str]
    validation_logs: list[str]
    noise_floor: dict[str, float]
    decision: dict[str, Any]
    n_simulations: int
    verdict: str = "none"  # explained | none | unexplained
    effects: list[dict[str, Any]] = field(default_factory=list)  # the named effects, in order of acceptance
    uncertainty: dict[str, dict] = field(default_factory=dict)  # of the final fit's parameters
    sims_nominal: list[np.ndarray] = field(repr=False, default_factory=list)
    sims_calibrated: list[np.ndarray] = field(repr=False, default_factory=list)
    sims_final: list[np.ndarray] = field(repr=False, default_factory=list)
    stages: list[list[Candidate]] = field(repr=False, default_factory=list)  # forward selection: each search's ranking
    residual: dict[str, Any] = field(default_factory=dict)  # what the final model's residual looks like
    closest: list[dict[str, Any]] = field(default_factory=list)  # nothing named: the nearest entries, why rejected


def model_config(config: ModelConfig, model: Model) -> ModelConfig:
    """A complete ModelConfig of a fitted model (base + effects + fitted values), for FITTED.yaml."""
    cfg = config.with_params(**{k: float(v) for k, v in model.params.items()})
    return cfg.with_effects({k: dict(v) for k, v in model.effects.items()})


def _typical(effect_id: str) -> dict[str, float]:
    eff = get_effect(effect_id)
    typ = dict(getattr(eff, "typical", {}) or {})
    out = {}
    for p in eff.params:
        v = typ.get(p.name)
        if v is None:
            v = p.default if p.default != p.min else p.min + 0.05 * (p.max - p.min)
        out[p.name] = min(max(float(v), p.min), p.max)
    return out


def _grid(effect_id: str, fps: list[FitParam]) -> list[dict[str, float]]:
    """Strength grid of the effect's first parameter around its typical value; the others at typical."""
    typ = _typical(effect_id)
    p0 = fps[0]
    vals = sorted({min(max(typ[p0.name] * f, p0.min), p0.max) for f in GRID_FACTORS})
    if p0.scale == "log" or typ[p0.name] <= 0:
        vals = [p0.from_unit(z) for z in np.linspace(0.05, 0.95, len(GRID_FACTORS))]
    out = []
    for v in vals:
        d = dict(typ)
        d[p0.name] = v
        out.append(d)
    return out


def _small_start(effect_id: str, fps: list[FitParam]) -> dict[str, float]:
    """The effect near its off value (a small strength; others at typical): a start nested in the base model."""
    d = _typical(effect_id)
    p0 = fps[0]
    if p0.scale == "sq":
        d[p0.name] = p0.from_unit(0.1)  # 1 % of the range
    elif p0.scale == "log":
        d[p0.name] = p0.from_unit(0.02)
    else:
        d[p0.name] = min(max(0.1 * d[p0.name], p0.min), p0.max)
    return d


def _profile_starts(
    sim: BatchSimulator,
    unc: list[FitParam],
    nominal: Model,
    base_fit: FitResult,
    fit_idx: list[int],
    logs: Sequence[LogData],
    models: list[Model],
    owners: list[tuple[str, int]],
    screen: list,
    nfev: int,
    on_iter: Callable[[], None] | None = None,
    jobs: int | None = 1,
) -> dict[str, tuple[float, dict[str, float], np.ndarray]]:
    """Per candidate: (cost, effect values, uncertain z) after refitting the uncertain values at the grid point
    that is best once the base's compensation is undone linearly (screening with the calibrated values, owner
    start set 0); the refits side by side on `jobs` threads (`map_fits`)."""
    prob = FitProblem(sim, unc, nominal, fit_idx)
    J = prob.jac(base_fit.z)
    U, sv, Vt = np.linalg.svd(J, full_matrices=False)
    keep = sv > PROFILE_SV_REL * sv[0] if sv.size and sv[0] > 0 else np.zeros(sv.size, bool)
    # (directions the fit logs do not determine are left alone: their pseudo-inverse is noise)
    corr_models, corr_owner = [], []
    for m, (c, si), sims in zip(models, owners, screen):
        if si != 0 or not _complete(sims):
            continue
        r = np.concatenate(
            [(logs[k].p_meas - s) / (logs[k].span * math.sqrt(logs[k].n)) for k, s in zip(fit_idx, sims)]
        )
        dz = -(Vt[keep].T @ ((U[:, keep].T @ r) / sv[keep]))
        zu = np.clip(base_fit.z + dz, 0.0, 1.0)
        corr_models.append(with_values(Model({}, m.effects), unc, zu))
        corr_owner.append((c, zu, m))
    best: dict[str, tuple[float, np.ndarray, Model]] = {}
    for (c, zu, m), sims in zip(corr_owner, sim.run(corr_models, fit_idx) if corr_models else []):
        if not _complete(sims):
            continue
        cost = float(sum(nrmse(logs[k].p_meas, s) ** 2 for k, s in zip(fit_idx, sims)))
        if c not in best or cost < best[c][0]:
            best[c] = (cost, zu, m)

    def refit(c: str) -> FitResult:
        _cost, zu, m = best[c]
        return calibrate(
            sim, unc, Model(dict(nominal.params), m.effects), fit_idx, z0=zu, max_nfev=nfev, on_iter=on_iter
        )

    refits = map_fits(refit, list(best), jobs)
    return {c: (res.cost, dict(best[c][2].effects[c]), res.z) for c, res in zip(best, refits)}


SCAN_COARSE = np.linspace(-0.10, 0.10, 21)  # strength scan: +-10 % in 1 % steps, then ...
SCAN_FINE = np.linspace(-0.01, 0.01, 21)  # ... +-1 % in 0.1 % steps around the best


def _complete(sims: Sequence[np.ndarray | None]) -> TypeGuard[Sequence[np.ndarray]]:
    """Every log simulated (BatchSimulator.run gives None for a log the model cannot simulate)."""
    return all(s is not None for s in sims)


def _effect_values(res: FitResult, effect_id: str) -> dict[str, float]:
    """The effect's complete values in a fit: its fitted parameters over the fixed (typical) rest."""
    fitted = {p.name: p.from_unit(z) for p, z in zip(res.params, res.z) if p.effect == effect_id}
    return {**res.model.effects[effect_id], **fitted}


def _strength_scan(
    sim: BatchSimulator,
    res: FitResult,
    effect_id: str,
    strength: FitParam,
    unc: list[FitParam],
    fit_idx: list[int],
    on_iter: Callable[[], None] | None = None,
) -> FitResult:
    """A 1-D scan of the effect's strength around its fitted value (everything else held), then the uncertain
    values refitted there; the better of that and `res`.

    A strength whose cost valley is narrower than one finite-difference step is invisible to Gauss-Newton; a
    scan finds it for a few dozen simulations. Found with the earlier dead time, which delayed the command
    by sub-sample amounts: the plant's sharp edges crossing sample instants made its cost a staircase with a
    ~0.1 ms valley (seed 22 case_024: 0.68 % NRMSE after the polish, 0.26 % at the best delay). The dead
    time is smooth now (core/effects/dead_time.py); the scan stays as the guard for any such parameter.
    """
    k = next(i for i, p in enumerate(res.params) if p.effect == effect_id and p.name == strength.name)
    prob = FitProblem(sim, res.params, res.model, fit_idx)
    v0 = strength.from_unit(res.z[k])
    if v0 <= strength.min:
        return res
    best_z, best_cost = res.z, res.cost
    for rel in (SCAN_COARSE, SCAN_FINE):
        centre = strength.from_unit(best_z[k])
        pts = []
        for f in rel:
            z = best_z.copy()
            z[k] = strength.to_unit(centre * (1.0 + f))
            pts.append(z)
        for z, r in zip(pts, prob.residuals_many(pts)):
            cost = float(r @ r)
            if cost < best_cost:
                best_z, best_cost = z, cost
        if on_iter is not None:
            on_iter()
    if best_cost >= res.cost:
        return res
    n_unc = len(unc)
    held = prob.model(best_z)
    refit = calibrate(sim, unc, held, fit_idx, z0=best_z[-n_unc:], max_nfev=4, on_iter=on_iter)
    z_full = np.concatenate([best_z[:-n_unc], refit.z]) if refit.cost < best_cost else best_z
    nr = prob.per_log_nrmse(z_full)
    return FitResult(res.params, z_full, prob.model(z_full), nr, float(np.sum(np.square(nr))), res.n_sims, res.history)


def evidenced(gain: float, dbic: float, rest_sigma: float = 0.0) -> bool:
    """The default policy's evidence rule (EvidencePolicy.evidenced)."""
    return DEFAULT_POLICY.evidenced(gain, dbic, rest_sigma)


def _prefer_nested(ranking: list[Candidate], policy: EvidencePolicy = DEFAULT_POLICY) -> list[Candidate]:
    """Occam among nested candidates: when the leader reproduces a simpler fitted candidate with some of its
    parameters fixed (Effect.nests), the simpler one leads unless the leader's extra freedom is very strongly
    evidenced in-sample (its BIC, which already pays for the extra parameters, lower by more than
    -policy.strong_dbic). A dead time fits a true dead time as well as a sensor lag with no lag share does; the
    better held-out figure of either is then chance."""
    if not ranking or not math.isfinite(ranking[0].score):
        return ranking
    lead = ranking[0]
    for simpler in get_effect(lead.effect).nests if lead.effect != "none" else {}:
        alt = next((r for r in ranking if r.effect == simpler and math.isfinite(r.score)), None)
        if alt is not None and not policy.prefers_richer(lead.bic - alt.bic):
            return [alt] + [r for r in ranking if r is not alt]
    return ranking


def _fmt_value(v: float, unit: str) -> str:
    if unit == "s":
        return f"{v * 1e3:.3g} ms"
    if unit == "A":
        return f"{v * 1e3:.3g} mA"
    if unit == "Pa":
        return f"{v / 1e5:.3g} bar"
    if unit == "1":
        return f"{v:.3g}"
    return f"{v:.3g} {unit}".strip()


class _Bar:
    """tqdm on stderr (or nothing): one tick per fitting stage, simulation count in the postfix."""

    def __init__(self, total: int, enabled: bool, sim: BatchSimulator):
        self.sim = sim
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                desc="diagnose",
                unit="stage",
                leave=False,
                dynamic_ncols=True,
                mininterval=0.5,
                disable=None,
            )  # None: off when stderr is not a terminal

    def tick(self, what: str, n: int = 1) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(f"{what}, {self.sim.n_sims} sims")
            self.bar.update(n)

    def note(self, what: str) -> None:
        if self.bar is not None:
            self.bar.set_postfix_str(f"{what}, {self.sim.n_sims} sims")
            self.bar.refresh()

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None


WIDEN_RANGES = 1.0  # the out-of-range check widens every uncertain range by this many widths on each side


def _widened(p: FitParam) -> FitParam:
    """The range one width (WIDEN_RANGES) wider on each side; a positive parameter stays above half its minimum."""
    w = WIDEN_RANGES * (p.max - p.min)
    lo = p.min - w
    if p.min > 0.0:
        lo = max(lo, 0.5 * p.min)
    return replace(p, min=lo, max=p.max + w)


PUSH_BEYOND = 0.5  # the widened fit's second start: every pinned parameter this many widths beyond its bound
GLOBAL_SCREEN = 256  # the widened base fit: quasi-random points screened over the widened box ...
GLOBAL_POLISH = 6  # ... and the best this many polished (besides the local starts)


def _widened_fit(
    sim: BatchSimulator,
    unc: list[FitParam],
    nominal: Model,
    fit_idx: list[int],
    base_fit: FitResult,
    nfev: int,
    global_search: bool = False,
    jobs: int | None = 1,
) -> tuple[list[FitParam], FitResult]:
    """The base calibrated on the fit logs with every uncertain range widened (`_widened`): from the bounded
    fit, and from it with every parameter it left at a bound moved PUSH_BEYOND widths beyond that bound; the
    lower cost wins. A local search from the bound stays in the bound's basin (seed 73 case_019: C_d 0.641
    from its bound 0.644 where the rig had 0.588), and the rival must be fitted as well as the effect it is
    weighed against (the candidates get grids and profile starts).

    `global_search` adds starts from all over the widened box (GLOBAL_SCREEN scrambled Sobol points with a
    fixed seed, the best GLOBAL_POLISH polished): the widened box has several valleys and the local starts
    can end in the wrong one (seed 77 case_028, effect-free, its base outside five ranges: 7.1 noise sigmas
    left from the local starts, 1.5 from the screen's best; seed 75 case_016 5.0 -> 0.8, case_027 2.6 -> 0.9). The
    starts are fitted side by side on `jobs` threads (`map_fits`)."""
    wide = [_widened(p) if p.effect is None else p for p in unc]  # (a reopened effect keeps its range)
    at = {f["parameter"]: f["bound"] for f in bound_flags(base_fit)}
    starts, pushed = [], []
    for p, w, z in zip(unc, wide, base_fit.z):
        v = p.from_unit(z)
        starts.append(w.to_unit(v))
        if p.key in at and p.effect is None:
            v = p.min - PUSH_BEYOND * (p.max - p.min) if at[p.key] == "min" else p.max + PUSH_BEYOND * (p.max - p.min)
        pushed.append(w.to_unit(min(max(v, w.min), w.max)))
    z0s = [np.array(starts)] + ([np.array(pushed)] if at else [])
    if global_search:
        z0s += _screened_starts(sim, wide, nominal, fit_idx, GLOBAL_SCREEN, GLOBAL_POLISH)
    fits = map_fits(lambda z0: calibrate(sim, wide, nominal, fit_idx, z0=z0, max_nfev=nfev), z0s, jobs)
    return wide, min(fits, key=lambda r: r.cost)  # (the first of equal costs: deterministic)


def _screened_starts(
    sim: BatchSimulator, params: list[FitParam], fixed: Model, idx: list[int], n_points: int, keep: int
) -> list[np.ndarray]:
    """The `keep` lowest-cost of `n_points` scrambled Sobol points (fixed seed) over the parameters' box."""
    points = qmc.Sobol(len(params), scramble=True, seed=0).random(n_points)
    models = [with_values(fixed, params, row) for row in points]
    costs = [
        float(sum(nrmse(sim.logs[k].p_meas, s) ** 2 for k, s in zip(idx, sims))) if _complete(sims) else math.inf
        for sims in sim.run(models, idx)
    ]
    return [points[i] for i in np.argsort(costs, kind="stable")[:keep]]


def _beyond_flags(unc: list[FitParam], values: dict[str, float], evidence: str) -> list[dict[str, Any]]:
    """Flags of the parameters a widened calibration moved beyond their stated ranges."""
    return [
        {
            "parameter": p.key,
            "value": values[p.name],
            "bound": "max" if values[p.name] > p.max else "min",
            "range": [p.min, p.max],
            "unit": p.unit,
            "stage": "widened base calibration",
            "evidence": f"beyond its stated range: calibrated with the ranges widened it moves to "
            f"{_fmt_value(values[p.name], p.unit)}; " + evidence,
            "pushes_beyond_range": True,
        }
        for p in unc
        if not p.min <= values[p.name] <= p.max
    ]


def _rival_check(
    widened: tuple[list[FitParam], FitResult],
    unc: list[FitParam],
    heldout: Callable[[FitResult, str], dict[int, float]],
    noise_val: float,
    e_effect2: float,
    effect: str,
    policy: EvidencePolicy,
) -> dict[str, Any]:
    """On naming `effect` on a base pinned at its bounds: the base with every range widened (`_widened_fit`),
    validated on the same folds as the effect. It `rivals` the effect when some parameter ends beyond its range
    and its held-out excess is within `policy.rival_ratio` of the effect's: the rig's base may lie outside the
    ranges instead (a caveat in the report and those parameters flagged; the effect stays named); it `vetoes`
    it when that excess is below `policy.rival_veto_ratio` of the effect's."""
    wide, res = widened
    held = heldout(res, "widened base")
    e_w2 = max(float(np.mean(np.square(list(held.values())))) - noise_val**2, 0.0)
    values = {p.name: w.from_unit(z) for p, w, z in zip(unc, wide, res.z)}
    ratio = math.sqrt(e_w2 / e_effect2) if e_effect2 > 0 else math.inf
    evidence = (
        f"the base so calibrated reaches the held-out logs with {ratio:.2f}x the excess error of the model with "
        f"{effect} (rival within {policy.rival_ratio:g}x): check those parameters on the rig before adding {effect}"
    )
    flags = _beyond_flags(unc, values, evidence)
    return {
        "rivals": bool(flags) and policy.base_rivals(math.sqrt(e_w2), math.sqrt(e_effect2)),
        "vetoes": bool(flags) and policy.base_beats(math.sqrt(e_w2), math.sqrt(e_effect2)),
        "rival_veto_ratio": policy.rival_veto_ratio,
        "rule": f"the base refitted with every range widened by {WIDEN_RANGES:g} width(s) reaches the held-out logs "
        f"within {policy.rival_ratio:g}x of the effect's excess error, with some parameter beyond its range",
        "effect": effect,
        "excess_ratio": ratio,
        "rival_ratio": policy.rival_ratio,
        "excess_widened_heldout": math.sqrt(e_w2),
        "excess_effect_heldout": math.sqrt(e_effect2),
        "values": values,
        "beyond": [p.name for p in unc if not p.min <= values[p.name] <= p.max],
        "flags": flags,
    }


def _effect_on_rival(
    sim: BatchSimulator,
    widened: tuple[list[FitParam], FitResult],
    effect_fit: FitResult,
    effect_params: list[FitParam],
    fit_idx: list[int],
    heldout: Callable[[FitResult, str], dict[int, float]],
    excess_rival: float,
    noise_val: float,
    n_eff: float,
    opt: DiagnoseOptions,
) -> dict[str, Any]:
    """Before a rival vetoes an effect: the effect fitted on top of the rival (its parameters and the widened
    base's together, from the rival's optimum and from the effect's own fit, and from the rival with the effect
    off), validated on the same folds. A base beyond its ranges that reaches the held-out logs a little better
    than the effect does not show the effect is not there: a current deadband is an F_0 offset over much of
    these logs, and the rival mimicked true deadbands at 0.85-0.95x of their excess (fresh seeds 100 case_031,
    107 case_005, 110 case_015). The question the veto asks is whether the data need the effect once the base
    may leave its ranges; the effect is `needed` when it is distinguishable from its off value on top of the
    rival (the profile-likelihood test of `EvidencePolicy.strength_distinct`) and removes
    `policy.min_total_gain` of the rival's held-out excess."""
    wide, rival = widened
    params = effect_params + wide
    n_eff_params = len(effect_params)
    effect = cast(str, effect_params[0].effect)
    fixed = Model(dict(rival.model.params), {**rival.model.effects, effect: dict(effect_fit.model.effects[effect])})
    z_effect = [p.to_unit(value_in(effect_fit.model, p)) for p in effect_params]
    z_effect_base = [w.to_unit(min(max(value_in(effect_fit.model, w), w.min), w.max)) for w in wide]
    z_off = [p.to_unit(p.default) for p in effect_params]
    # the third start is the rival itself (the effect at its off value): the fit on top of the rival is never
    # worse than the rival, so a failed fit from the effect's values is not read as evidence against it
    # (fresh seed 113 case_006: from those two starts the deadband ended above the rival's cost, LR -5.4)
    starts = [
        np.array(list(z_eff) + list(z_base))
        for z_eff, z_base in ((z_effect, rival.z), (z_effect, z_effect_base), (z_off, rival.z))
    ]
    fits = map_fits(
        lambda z0: calibrate(sim, params, fixed, fit_idx, z0=z0, max_nfev=opt.refine_nfev), starts, opt.jobs
    )
    on_rival = min(fits, key=lambda r: r.cost)  # (the first of equal costs: deterministic)
    lr_off = likelihood_ratio(rival.cost, on_rival.cost, n_eff)
    e_rival2 = excess_rival**2
    held = heldout(on_rival, "effect on the widened base")
    e_on2 = max(float(np.mean(np.square(list(held.values())))) - noise_val**2, 0.0)
    gain = (e_rival2 - e_on2) / e_rival2 if e_rival2 > 0 else 0.0
    return {
        "excess_effect_on_rival_heldout": math.sqrt(e_on2),
        "gain_over_rival": gain,
        "lr_off_on_rival": lr_off,
        "effect_values_on_rival": {p.name: p.from_unit(z) for p, z in zip(effect_params, on_rival.z[:n_eff_params])},
        "needed_beyond_rival": opt.policy.needed_beyond_rival(gain, lr_off),
        "needed_rule": f"the effect fitted on top of the rival removes >= {100 * opt.policy.min_total_gain:.0f} % of its "
        f"held-out excess and its strength is distinct from off there (profile LR > {opt.policy.strength_lr:.2f})",
    }


def _veto_reason(rival: dict[str, Any]) -> str:
    beyond = rival["beyond"]
    gain = rival.get("gain_over_rival")
    removes = "none" if gain is None or gain <= 0 else f"{100 * gain:.0f} %"
    on_top = (
        f", and fitted on top of it {rival['effect']} removes {removes} of its held-out excess (profile LR "
        f"{rival['lr_off_on_rival']:.1f})"
        if gain is not None
        else ""
    )
    return (
        f"the base alone, with {', '.join(beyond)} beyond the stated range{'s' if len(beyond) > 1 else ''}, reaches "
        f"the held-out logs better ({rival['excess_ratio']:.2f}x the excess error of the model with "
        f"{rival['effect']}, below {rival['rival_veto_ratio']:g}x){on_top}"
    )


def _out_of_range_check(
    widened: tuple[list[FitParam], FitResult],
    unc: list[FitParam],
    fit_idx: list[int],
    base_fit: FitResult,
    noise_n: list[float],
    noise_fit: float,
    policy: EvidencePolicy,
) -> dict[str, Any]:
    """The base calibrated again on the fit logs with every uncertain range widened (`_widened`). It `explains`
    the residual when that leaves it within the `unexplained` threshold of the noise AND some parameter ends
    beyond its stated range: the rig's base lies outside the ranges (flagged with the values), no effect is
    missing. (A stage of its own: only reached when nothing was named and the residual stands out.)"""
    wide, res = widened
    e2 = float(np.mean([max(e**2 - noise_n[k] ** 2, 0.0) for e, k in zip(res.nrmse, fit_idx)]))
    sigmas = math.sqrt(e2) / noise_fit if noise_fit > 0 else math.inf
    before = float(np.mean([max(e**2 - noise_n[k] ** 2, 0.0) for e, k in zip(base_fit.nrmse, fit_idx)]))
    before_sigmas = math.sqrt(before) / noise_fit if noise_fit > 0 else math.inf
    values = {p.name: w.from_unit(z) for p, w, z in zip(unc, wide, res.z)}
    flags = _beyond_flags(
        unc,
        values,
        f"the residual falls from {before_sigmas:.1f} to {sigmas:.1f} noise sigmas; the rig's base lies outside "
        "the ranges, no missing effect is needed",
    )
    beyond = [p for p in unc if not p.min <= values[p.name] <= p.max]
    return {
        "explains": bool(beyond) and sigmas <= policy.unexplained_sigma,
        "rule": f"base refitted with every range widened by {WIDEN_RANGES:g} width(s) on each side leaves <= "
        f"{policy.unexplained_sigma:g} noise sigmas in the fit logs, with some parameter beyond its range",
        "sigmas_before": before_sigmas,
        "sigmas_widened": sigmas,
        "values": values,
        "beyond": [p.name for p in beyond],
        "flags": flags,
    }


def _flag(f: dict[str, Any], unc: dict[str, dict], stage: str, effect: str | None = None) -> dict[str, Any]:
    """A bound flag with its evidence: the interval, and whether the cost still falls beyond the bound."""
    u = unc.get(f["parameter"], {})
    slope = u.get("slope", 0.0)
    beyond = (f["bound"] == "max" and slope < 0.0) or (f["bound"] == "min" and slope > 0.0)
    if effect is not None and f["parameter"].startswith(effect + "."):
        what = "fitted effect parameter at its bound: the effect's form may not match the rig"
    elif effect is not None:
        what = "uncertain parameter still at its limit with the effect added"
    else:
        what = (
            "calibrated base parameter at its range limit: the base model compensates for physics it lacks (seed 002)"
        )
    if beyond:
        what += "; the fit would go beyond the stated range (the cost still falls outwards)"
    return {
        **f,
        "stage": stage,
        "evidence": what,
        "ci95": u.get("ci95"),
        "se": u.get("se"),
        "cost_slope_unit": slope,
        "pushes_beyond_range": beyond,
    }


def _closest(
    sim: BatchSimulator,
    ranking: list[Candidate],
    fitted: dict[str, FitResult],
    fps_of: dict[str, list[FitParam]],
    e_base2: float,
    noise_val: float,
    fit_idx: list[int],
    corr: float,
    fit_sigma: float = math.inf,
    policy: EvidencePolicy = DEFAULT_POLICY,
    lr_off: dict[str, float] | None = None,
    later: bool = False,
) -> list[dict[str, Any]]:
    """The validated candidates that came closest, each with the rules it failed (held-out gain, BIC,
    strength distinguishable from its off value, a residual that stands out in the fit logs)."""
    out = []
    for c in [r for r in ranking if math.isfinite(r.score) and r.effect in fitted][:N_CLOSEST]:
        e_c2 = max(float(np.mean(np.square(list(c.heldout_per_log.values())))) - noise_val**2, 0.0)
        gain = (e_base2 - e_c2) / e_base2 if e_base2 > 0 else 0.0
        strength = uncertainty(sim, fitted[c.effect], fit_idx, corr)[f"{c.effect}.{fps_of[c.effect][0].name}"]
        why = []
        rest = math.sqrt(e_c2) / noise_val if noise_val > 0 else 0.0
        if not policy.evidenced(gain, min(c.dbic, policy.min_dbic - 1.0), rest):
            why.append(
                f"removes {100 * gain:.0f} % of the held-out error above the noise and leaves {rest:.1f} "
                f"noise sigmas (needs {100 * policy.min_gain:.0f} %, or {100 * policy.min_gain_strong:.0f} % with "
                f"dBIC < {policy.strong_dbic:g} leaving <= {policy.unexplained_sigma:g} sigmas)"
            )
        if c.dbic >= policy.min_dbic:
            why.append(f"dBIC {c.dbic:+.1f} (needs < {policy.min_dbic:g})")
        if policy.short_below_first_gate(gain, fit_sigma, 1.0, later):
            why.append(
                f"a further effect below {policy.name_sigma:g} noise sigmas must remove >= "
                f"{100 * policy.next_min_gain:.0f} % of what is left held out (it removes {100 * gain:.0f} %)"
            )
        if not policy.worth_searching(fit_sigma, 1.0, later) and not policy.decisive_below_gate(
            gain, c.dbic, fit_sigma, 1.0, later
        ):
            below = (
                ""
                if later
                else f"; above {policy.weak_sigma:g} if it removes >= {100 * policy.weak_min_gain:.0f} % with dBIC < "
                f"{policy.strong_dbic:g}"
            )
            why.append(
                f"the base misses the fit logs by only {fit_sigma:.1f} noise sigmas (an effect is named above "
                f"{policy.gate_sigma(later):g}{below})"
            )
        if not policy.strength_distinct(strength["ci95_reaches_min"], (lr_off or {}).get(c.effect, 0.0)):
            why.append(
                "its strength is not distinguishable from zero (95 % interval reaches the off value, and the "
                "profile likelihood does not exclude it)"
            )
        out.append(
            {
                "effect": c.effect,
                "params": c.params,
                "gain_heldout": gain,
                "delta_bic": c.dbic,
                "nrmse_heldout": c.nrmse_validation,
                "strength_ci95": strength["ci95"],
                "rejected_because": why or ["the residual stands out but no rule failed alone (combined gates)"],
            }
        )
    return out


def canonical_order(logs: Sequence[LogData]) -> list[int]:
    """Indices of the logs sorted by their content (SHA-256 of time, command, supply and pressure): the order
    the diagnosis works in, the same whatever order the logs were given in."""

    def key(lg: LogData) -> str:
        h = hashlib.sha256()
        for a in (lg.t, lg.current, lg.p_meas, np.array([lg.supply])):
            h.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
        return h.hexdigest()

    keys = [key(lg) for lg in logs]
    return sorted(range(len(logs)), key=lambda k: keys[k])


def validation_folds(n: int, val_idx: Sequence[int]) -> list[tuple[list[int], list[int]]]:
    """(training logs, held-out logs) of every validation fold: leave one log out in turn (every log is held
    out once, so no log is privileged), or the one split the user chose; none with a single log."""
    if val_idx:
        return [([k for k in range(n) if k not in val_idx], list(val_idx))]
    return [([j for j in range(n) if j != k], [k]) for k in range(n)] if n >= 2 else []


def heldout_nrmse(
    sim: BatchSimulator,
    res: FitResult,
    folds: Sequence[tuple[list[int], list[int]]],
    fit_idx: Sequence[int],
    nfev: int,
    on_iter: Callable[[], None] | None = None,
    jobs: int | None = 1,
) -> dict[int, float]:
    """NRMSE of a fitted model on every fold's held-out logs, {log index: NRMSE}: refitted (warm start from
    the fit, `nfev` evaluations of the same parameters) on the fold's training logs first, unless those are
    the logs it was fitted on. Without folds (one log) the figures are in-sample. The folds are fitted side by
    side on `jobs` threads (`map_fits`)."""
    if not folds:
        return {k: e for k, e in zip(fit_idx, res.nrmse)}

    def fold(train_test: tuple[list[int], list[int]]) -> dict[int, float]:
        train, test = train_test
        model = res.model
        if list(train) != list(fit_idx) and res.params:
            model = calibrate(sim, res.params, res.model, train, z0=res.z, max_nfev=nfev, on_iter=on_iter).model
        return {
            k: nrmse(sim.logs[k].p_meas, s) if s is not None else 1.0 for k, s in zip(test, sim.run([model], test)[0])
        }

    out: dict[int, float] = {}
    for held in map_fits(fold, list(folds), jobs):
        out.update(held)
    return out


def diagnose(config: ModelConfig, logs: Sequence[LogData], options: DiagnoseOptions | None = None) -> Diagnosis:
    """Forward selection of missing effects (`analysis.selection`, the loop every engine front end shares): the
    single-effect search (_search_one), then, while it names one and the residual still stands out of the
    noise in-sample, the search again with the named effects in the model (their values held, re-validated
    leave-one-out at each step), up to `max_effects`; finally every named effect's parameters and the
    uncertain ones refitted jointly over all logs. An `unexplained` answer whose base, widened beyond its
    ranges, comes clearly nearer the logs is searched once more with the ranges widened (`_beyond_ranges`)."""
    opt = options or DiagnoseOptions()
    answer = _diagnose_within(config, logs, opt)
    if opt.search_beyond_ranges and _unexplained_beyond_ranges(answer, opt.policy):
        return _beyond_ranges(config, logs, opt, answer)
    return answer


def _unexplained_beyond_ranges(answer: Diagnosis, policy: EvidencePolicy) -> bool:
    """An `unexplained` answer whose out-of-range check moved the base beyond its stated ranges and removed there at
    least `min_gain` of the base's in-sample excess (`EvidencePolicy.base_beyond_worth_searching`): the rig's base
    may lie outside the ranges AND something may be missing. Not after a rival veto: that veto has already fitted
    the effect on top of the widened base and found it not needed there (`EvidencePolicy.needed_beyond_rival`, a
    stricter share than a widened search's `min_gain`: effect-free rigs beyond their ranges had effects remove 34
    and 36 % over the rival on seeds 92-110)."""
    oor = answer.decision.get("out_of_range") or {}
    return (
        answer.verdict == "unexplained"
        and not (answer.decision.get("base_rival") or {}).get("vetoes")
        and bool(oor.get("beyond"))
        and "sigmas_widened" in oor
        and policy.base_beyond_worth_searching(oor["sigmas_before"], oor["sigmas_widened"])
    )


def _widened_config(config: ModelConfig) -> ModelConfig:
    """The config with every uncertain range widened as the out-of-range check widens it (`_widened`)."""
    return replace(config, uncertain={n: _widened(r) for n, r in config.uncertain.items()})


def _beyond_ranges(config: ModelConfig, logs: Sequence[LogData], opt: DiagnoseOptions, within: Diagnosis) -> Diagnosis:
    """Within the stated ranges nothing explains the logs, and the base beyond them comes clearly nearer: a rig whose base lies
    outside the ranges may also miss an effect, and within the ranges the base misfit hides it (the benchmark's
    single-wide-base kind, development seeds 117/118: a supply droop, a sensor lag, a spool friction and a coil on
    bases beyond three to five ranges answered `unexplained`). The whole diagnosis runs once more on the config
    with every range widened, every gate as before; where it names effects, they are the answer, with the base
    parameters beyond their stated ranges flagged; else the answer within the ranges stands. The search and its
    outcome are in REPORT `decision.beyond_ranges`."""
    wide_opt = replace(
        opt,
        search_beyond_ranges=False,
        check_out_of_range=False,
        rival_check=False,
        base_start=_widened_values(within, config),
    )
    wide = _diagnose_within(_widened_config(config), logs, wide_opt)
    record: dict[str, Any] = {
        "rule": f"an `unexplained` answer whose base, widened beyond its ranges, removes >= "
        f"{100 * opt.policy.min_gain:.0f} % of its in-sample excess is diagnosed again with every uncertain range "
        f"widened by {WIDEN_RANGES:g} width(s) on each side; effects it names are the answer, the base parameters "
        f"beyond their stated ranges flagged",
        "verdict_within_ranges": within.verdict,
        "verdict_widened": wide.verdict,
        "named_widened": [e["effect"] for e in wide.effects],
    }
    if wide.verdict != "explained":
        within.decision["beyond_ranges"] = record
        return within
    unc = uncertain_fit_params(config, opt.uncertain)
    values = {p.name: value_in(wide.final_model, p) for p in unc}
    named = ", ".join(e["effect"] for e in wide.effects)
    beyond = _beyond_flags(unc, values, f"named with {named} once the ranges were widened")
    record["beyond"] = [f["parameter"] for f in beyond]
    record["within_ranges"] = {"effect": within.effect, "explanation": within.explanation}
    wide.flags = [f for f in wide.flags if f.get("parameter") not in record["beyond"]] + beyond
    wide.decision["beyond_ranges"] = record
    if beyond:
        shown = ", ".join(f"{f['parameter']} = {_fmt_value(f['value'], f['unit'])}" for f in beyond)
        wide.explanation = (
            f"Within the stated ranges no catalogue effect explains these logs (and the base beyond them comes "
            f"clearly nearer); with every range widened by {WIDEN_RANGES:g} width(s) they are explained, and the base lies "
            f"beyond its stated ranges ({shown}): check those parameters on the rig. " + wide.explanation
        )
    return wide


def answer_config(config: ModelConfig, d: Diagnosis) -> ModelConfig:
    """The config the answer's model lives in: the stated ranges, or the widened ones where the answer was found
    beyond them (`_beyond_ranges`), so that FITTED.yaml holds its values within its own ranges and loads."""
    return _widened_config(config) if d.decision.get("beyond_ranges", {}).get("beyond") else config


def _widened_values(answer: Diagnosis, config: ModelConfig) -> dict[str, float] | None:
    """The uncertain values of the widened base fit the answer made (its out-of-range check, else its rival): the
    widened box has several valleys, and that fit searched it globally (`_widened_fit`)."""
    for key in ("out_of_range", "base_rival"):
        values = answer.decision.get(key, {}).get("values")
        if values:
            return {k: float(v) for k, v in values.items() if k in config.uncertain}
    return None


def _diagnose_within(config: ModelConfig, logs: Sequence[LogData], opt: DiagnoseOptions) -> Diagnosis:
    """The forward selection on the config's ranges as they are (`diagnose` without the search beyond them)."""
    sel, answer_without, name_other = _select(config, logs, opt)
    if not sel.named:  # stage 1 named nothing: it is the answer (none / unexplained)
        return cast(Diagnosis, sel.stopped_by)
    sel, answer_without = _other_first(config, logs, opt, sel, answer_without, cast(NameOther, name_other))
    first = sel.named[0]
    judged = _final_veto(first, sel.named[-1], len(sel.named), opt.policy)
    if judged.get("vetoes"):
        # the base beyond its ranges beats the final model too: stage 1's answer without the effect (the base's,
        # with the reason)
        vetoed = answer_without({first.effect: _veto_reason(first.decision["base_rival"])})
        vetoed.decision["base_rival"].update(judged)
        return vetoed
    enough = _explains_enough(first, sel.named[-1], opt.policy, refit=sel.stopped_by)
    if not enough["explains"]:
        # the named effects leave most of the residual, far out of the noise: not an explanation
        named = ", ".join(d.effect for d in sel.named)
        short = answer_without(
            {
                first.effect: f"the model with {named} removes only {100 * enough['total_gain']:.0f} % of the "
                f"held-out error above the noise and leaves {enough['rest_sigma']:.1f} noise sigmas (an answer "
                f"removes >= {100 * opt.policy.min_total_gain:.0f} % or leaves <= {opt.policy.unexplained_sigma:g})"
            }
        )
        short.decision["explains_enough"] = {**enough, "named": [d.effect for d in sel.named]}
        return short
    first.decision["explains_enough"] = enough
    nxt = sel.stopped_by
    if nxt is not None:
        first.decision.setdefault(
            "next_search", {"verdict": nxt.verdict, **{k: v for k, v in nxt.decision.items() if k != "rule"}}
        )
        if nxt.verdict == "unexplained":
            first.decision["rest_unexplained"] = _rest_unexplained(nxt, enough, opt.policy)
    if len(sel.named) > 1 or _refit_is_better(enough):
        # (the final model starts from the better fit of the named effects: the refit when it leaves less)
        start = cast(Diagnosis, nxt).final_model if _refit_is_better(enough) else None
        return _with_look_alikes(_combine(config, logs, sel.named, opt, start=start))
    first.explanation += _partial_answer(first.decision)
    return _with_look_alikes(first)


def _with_look_alikes(d: Diagnosis) -> Diagnosis:
    """Each named effect's catalogue look-alikes (Effect.look_alikes: effects that leave the same logs as it, or
    as a part of it), in its REPORT entry and in the explanation: the answer names one, the logs allow either."""
    named = {e["effect"] for e in d.effects}
    for e in d.effects:
        effect = get_effect(e["effect"])
        found = effect.look_alikes(e["params"], e.get("uncertainty", {}))
        alikes = {other: found[other] for other in found if other not in named}
        e["look_alikes"] = [{"effect": other, "params": vals, "why": why} for other, (vals, why) in alikes.items()]
        for other, (vals, why) in alikes.items():
            units = {p.name: p.unit for p in get_effect(other).params}
            shown = ", ".join(f"{k} = {_fmt_value(v, units.get(k, ''))}" for k, v in vals.items())
            d.explanation += (
                f" These logs cannot tell the {effect.title} ({e['effect']}) from a {get_effect(other).title} "
                f"({other}, {shown}): {why}; the answer names one, the rig may hold either or both."
            )
    return d


AnswerWithout = Callable[[dict[str, str]], Diagnosis]  # a stage's answer without its effect, given why
NameOther = Callable[[str], "tuple[Diagnosis, AnswerWithout | None] | None"]  # a stage naming another candidate


def _select(
    config: ModelConfig,
    logs: Sequence[LogData],
    opt: DiagnoseOptions,
    first_stage: tuple[Diagnosis, AnswerWithout | None] | None = None,
) -> tuple[Selection[Diagnosis], AnswerWithout, NameOther | None]:
    """One forward selection, from stage 1's search (or the `first_stage` given: its answer, and without its
    effect), and stage 1's answer without its effect (for a veto or an answer that does not explain enough)
    and with another candidate named (for `_other_first`)."""
    # stage 1's rival veto is judged on the model the selection reaches (a pair's two effects), not on its
    # one effect alone: stage 1 names, hands back its answer without the effect, and `_final_veto` decides
    without_first: list[AnswerWithout | None] = [None]
    name_other: list[NameOther | None] = [None]

    def search(named: Sequence[Diagnosis]) -> Diagnosis | None:
        if not named:
            if first_stage is not None:
                first, without_first[0] = first_stage
            else:
                first, without_first[0], name_other[0] = _search_one(config, logs, opt, defer_veto=True)
            return first
        model_cfg = config
        for d in named:
            model_cfg = model_config(model_cfg, d.final_model)
        rest = [c for c in (opt.candidates or effects_for(config.plant)) if c not in model_cfg.effects]
        if not rest:
            return None
        narrower = replace(
            opt,
            candidates=rest,
            polish_top=min(opt.polish_top, NEXT_POLISH_TOP),
            refine_top=min(opt.refine_top, NEXT_REFINE_TOP),
            check_out_of_range=opt.check_out_of_range and _stop_verdict_decides(named, opt.policy),
        )
        return _search_one(model_cfg, logs, narrower, reopen=[d.effect for d in named])[0]

    def misses_beyond_noise(d: Diagnosis) -> bool:
        e_fit2 = float(np.mean([max(p["nrmse_after"] ** 2 - p["noise_nrmse"] ** 2, 0.0) for p in d.per_log]))
        noise = float(np.sqrt(np.mean([p["noise_nrmse"] ** 2 for p in d.per_log])))
        return opt.policy.worth_searching(math.sqrt(e_fit2), noise, later=True)

    sel = forward_selection(search, lambda d: d.verdict == "explained", misses_beyond_noise, opt.max_effects)
    return sel, cast(AnswerWithout, without_first[0]), name_other[0]


def _stop_verdict_decides(named: Sequence[Diagnosis], policy: EvidencePolicy) -> bool:
    """Whether a search after the effects `named` that names nothing decides anything by its verdict
    (`unexplained` or `none`), so that its out-of-range search is worth its cost: only where the named effects
    explain enough and leave enough for other first effects to be tried (`EvidencePolicy.tries_other_first`).
    Elsewhere that verdict decides only whether the answer says it may be partial, and the answer says the
    base beyond its ranges was not searched for the rest (fresh seed 99 case_022, a dead time + line: 30 of its
    130 s in that search, with 3.2 noise sigmas left)."""
    enough = _explains_enough(named[0], named[-1], policy)
    return bool(enough["explains"]) and policy.tries_other_first(enough["rest_sigma"], True)


def _other_first(
    config: ModelConfig,
    logs: Sequence[LogData],
    opt: DiagnoseOptions,
    greedy: Selection[Diagnosis],
    greedy_without: AnswerWithout,
    name_other: NameOther,
) -> tuple[Selection[Diagnosis], AnswerWithout]:
    """When the greedy selection explains enough yet leaves a rest that stands out and that no further entry
    removes, the selection again from stage 1's close runners-up (`EvidencePolicy.tries_other_first`); the
    one that leaves clearly least held out is kept. Each path passed every stage's policy on its own; the comparison is
    recorded in stage 1's decision (`other_first`) of the path kept."""
    policy = opt.policy
    first = greedy.named[0]
    enough = _explains_enough(first, greedy.named[-1], policy)
    rest = enough["rest_sigma"]
    nxt = greedy.stopped_by
    # (only an answer that explains enough: one that does not is `unexplained` already, and other orders would
    # search out the least bad combination of entries for physics the catalogue may not hold; the same test
    # decided whether the greedy stop searched the base beyond its ranges)
    if not (_stop_verdict_decides(greedy.named, policy) and nxt is not None and nxt.verdict == "unexplained"):
        return greedy, greedy_without
    best_val = first.ranking[0].nrmse_validation if first.ranking else math.nan
    # (not a richer or simpler form of the first effect: the ranking already chose between nested ones by Occam)
    others = [
        r.effect
        for r in first.ranking[1:]
        if math.isfinite(r.nrmse_validation)
        and policy.other_first(best_val, r.nrmse_validation)
        and not _nested_pair(first.effect, r.effect)
    ][: policy.other_first_top]
    tried = [{"first": first.effect, "named": [d.effect for d in greedy.named], "rest_sigma_heldout": rest}]
    kept, kept_without, kept_rest = greedy, greedy_without, rest
    # each other order searched for at most other_first_effects, and its stop's verdict is not refined by the
    # out-of-range search (a verdict after the last named effect changes neither what it names nor what it
    # leaves): a bounded cost per order (91_022 187 -> 142 s side by side; 89_027 stays at ~169 s, its time in two
    # second-stage rival fits)
    other_opt = replace(opt, max_effects=min(opt.max_effects, policy.other_first_effects), check_out_of_range=False)
    for effect in others:
        stage1 = name_other(effect)
        if stage1 is None:  # the policy does not name it as the first effect
            tried.append({"first": effect, "named": [], "rest_sigma_heldout": None})
            continue
        sel, without, _ = _select(config, logs, other_opt, first_stage=stage1)
        r = _explains_enough(sel.named[0], sel.named[-1], policy)["rest_sigma"]
        tried.append({"first": effect, "named": [d.effect for d in sel.named], "rest_sigma_heldout": r})
        if policy.prefers_other_first(kept_rest, r):
            kept, kept_without, kept_rest = sel, without, r
        if policy.settles_other_first(kept_rest):  # below the bar that started the other orders
            break
    kept_first = kept.named[0]
    kept_first.decision["other_first"] = {
        "rule": f"a greedy answer leaving >= {policy.other_first_sigma:g} noise sigmas unexplained held out is "
        f"searched again from each stage-1 runner-up within {policy.other_first_ratio:g}x of the best's held-out "
        f"NRMSE (at most {policy.other_first_top}, none a nested form of it, in ranking order until the order kept leaves < "
        f"{policy.other_first_sigma:g} sigmas), each for at most {policy.other_first_effects} effects; another order is kept when it leaves <= "
        f"{100 * (1 - policy.next_min_gain):.0f} % of the excess power the greedy one leaves",
        "tried": tried,
        "kept": kept_first.effect,
    }
    return kept, kept_without


def _nested_pair(a: str, b: str) -> bool:
    """One effect is a special case of the other (`Effect.nests`: a sensor lag with no lag share is a dead time)."""
    return b in get_effect(a).nests or a in get_effect(b).nests


def _rest_unexplained(nxt: Diagnosis, enough: dict[str, Any], policy: EvidencePolicy) -> dict[str, Any]:
    """The named effects explain enough to be the answer, yet what they leave still stands out and the search
    after them found nothing (its verdict `unexplained`): what that rest looks like and what came closest, so
    the answer is reported as partial (fresh seed 86 case_003, a deadband + line: entrained air named, 91 % of
    the held-out excess removed, 13 noise sigmas left)."""
    dec = nxt.decision
    return {
        "sigma_heldout": enough["rest_sigma"],
        # (the base beyond its ranges is searched for a rest only where the stop's verdict decides something)
        "out_of_range_searched": dec.get("out_of_range", {}).get("searched", True),
        "out_of_range_below_sigma": policy.other_first_sigma,
        "sigma_fit": dec["base_excess_fit_nrmse"] / dec["noise_fit_nrmse"] if dec["noise_fit_nrmse"] > 0 else math.inf,
        "features": list(nxt.residual.get("features", [])),
        "closest": [
            {"effect": c["effect"], "gain_heldout": c["gain_heldout"], "rejected_because": c["rejected_because"]}
            for c in nxt.closest
        ],
    }


def _partial_answer(decision: dict[str, Any]) -> str:
    """The sentence an `explained` answer ends with when what it leaves is itself unexplained; else ''."""
    rest = decision.get("rest_unexplained")
    if not rest:
        return ""
    near = ", ".join(f"{c['effect']} removing {100 * c['gain_heldout']:.0f} %" for c in rest["closest"][:2])
    unsearched = (
        ""
        if rest.get("out_of_range_searched", True)
        else f", or base parameters beyond their stated ranges (not searched for a rest under "
        f"{rest['out_of_range_below_sigma']:g} sigmas)"
    )
    shows = f" (it shows {', '.join(rest['features'])})" if rest["features"] else ""
    return (
        f" The answer may be partial: what the model leaves still stands {rest['sigma_heldout']:.1f} noise sigmas "
        f"out held out{shows}, and no further catalogue effect removes enough of it"
        f"{f' (closest: {near})' if near else ''}; the rest may be physics the catalogue does not hold"
        f"{unsearched} (REPORT decision.rest_unexplained)."
    )


def _explains_enough(
    first: Diagnosis, last: Diagnosis, policy: EvidencePolicy, refit: Diagnosis | None = None
) -> dict[str, Any]:
    """The final model of the selection against stage 1's base: the share of the base's held-out excess it
    removes and what it leaves, in noise sigmas (from the last stage's base excess and gain). `refit`: the
    search after the last named effect, whose base IS the model with the named effects, refitted (`reopen`)
    and validated by the same folds; when it leaves less held out, that is what the named effects leave."""
    e0, noise = first.decision["base_excess_nrmse"], first.decision["noise_nrmse"]
    e_named = math.sqrt(max(last.decision["base_excess_nrmse"] ** 2 * (1.0 - last.decision.get("gain", 0.0)), 0.0))
    e_refit = refit.decision["base_excess_nrmse"] if refit is not None else math.inf
    refit_better = e_refit < e_named * (1.0 - REFIT_TOLERANCE)
    e_final = e_refit if refit_better else e_named
    total = 1.0 - e_final**2 / e0**2 if e0 > 0 else 0.0
    rest = e_final / noise if noise > 0 else math.inf
    out = {
        "total_gain": total,
        "rest_sigma": rest,
        "explains": policy.explains_enough(total, rest),
        "rule": f"the named effects together remove >= {100 * policy.min_total_gain:.0f} % of the base's held-out "
        f"excess or leave <= {policy.unexplained_sigma:g} noise sigmas",
    }
    if refit is not None:
        out["excess_heldout_named_stage"] = e_named
        out["excess_heldout_refit"] = e_refit
        out["refit_better"] = refit_better
        out["judged_on"] = "the next search's refit" if refit_better else "the last named stage's fit"
    return out


def _refit_is_better(enough: dict[str, Any]) -> bool:
    """The search after the last named effect refitted the named effects to a model that leaves less held out
    than the stages' own fits (fresh seed 117 case_019, a supply droop: stage 1's droop settled in a valley at
    R_sup 1.2e9 leaving 2.0 noise sigmas; refitted with the uncertain values in the next search, 0.46)."""
    return bool(enough.get("refit_better", False))


def _final_veto(first: Diagnosis, last: Diagnosis, n_named: int, policy: EvidencePolicy) -> dict[str, Any]:
    """Stage 1's rival (the base with its ranges widened, some parameter beyond them) against stage 1's effect
    AND the final model of the selection (its held-out excess from the last stage's gain): it `vetoes` when it
    reaches the held-out logs better than both. The comparison is recorded in stage 1's `base_rival`."""
    riv = first.decision.get("base_rival")
    if not riv or not riv.get("beyond"):
        return {}
    stage = last.decision
    e_final = math.sqrt(max(stage["base_excess_nrmse"] ** 2 * (1.0 - stage.get("gain", 0.0)), 0.0))
    w = riv["excess_widened_heldout"]
    judged = {
        "rival_veto_ratio": policy.rival_veto_ratio,
        "excess_final_heldout": e_final,
        "final_ratio": w / e_final if e_final > 0 else math.inf,
        "veto_judged_on": f"stage 1's effect and the final model ({n_named} effect{'s' if n_named > 1 else ''})",
        "vetoes": policy.base_beats(w, riv["excess_effect_heldout"])
        and policy.base_beats(w, e_final)
        and not riv.get("needed_beyond_rival", False),
    }
    riv.update(judged)
    return judged


def _combine(
    config: ModelConfig,
    logs: Sequence[LogData],
    stages: list[Diagnosis],
    opt: DiagnoseOptions,
    start: Model | None = None,
) -> Diagnosis:
    """One Diagnosis of the forward selection: stage 1's ranking, base and windows, every named effect in
    order, the final model refitted jointly (uncertain + all named effects' parameters) over all logs, from
    `start` (default: the last stage's final model)."""
    first, last = stages[0], stages[-1]
    given = list(logs)
    canon = canonical_order(given)
    clogs = [given[k] for k in canon]
    sim = BatchSimulator(config, clogs)
    unc = uncertain_fit_params(config, opt.uncertain)
    named = [d.effect for d in stages]
    params = [p for c in named for p in effect_fit_params(c)] + unc
    start = last.final_model if start is None else start
    z0 = np.array([p.to_unit(value_in(start, p)) for p in params])
    all_idx = list(range(len(clogs)))
    joint = calibrate(sim, params, start, all_idx, z0=z0, max_nfev=opt.final_nfev)  # never worse than z0
    corr = corr_length(FitProblem(sim, params, start, all_idx).fun(joint.z))
    n_eff = effective_samples(sum(lg.n for lg in clogs), corr)
    # (a single named effect's nested choice was made by stage 1's ranking; the final fit revisits it only where a
    # later effect may have taken over the richer one's extra freedom)
    named, joint, nested_final = (
        _simpler_nested_final(sim, unc, joint, named, n_eff, opt) if len(named) > 1 else (named, joint, [])
    )
    unc_joint = uncertainty(sim, joint, all_idx, corr)
    fin = sim.run([joint.model])[0]
    by_name = {lg.name: (lg, s) for lg, s in zip(clogs, fin)}
    per_log = []
    for p in first.per_log:
        lg, s = by_name[p["log"]]
        per_log.append({**p, "nrmse_after": nrmse(lg.p_meas, s) if s is not None else p["nrmse_after"]})
    effects = []
    for d, c in zip(stages, named):
        e = dict(d.effects[0])
        if c != d.effect:  # replaced by the simpler entry it reduced to (_simpler_nested_final)
            e = {**e, "effect": c, "params": dict(joint.model.effects[c]), "named_in_stage_as": d.effect}
        joint_vals = {p.name: p.from_unit(z) for p, z in zip(joint.params, joint.z) if p.effect == c}
        e["params"] = {**e["params"], **joint_vals}
        e["uncertainty"] = {k.split(".", 1)[1]: v for k, v in unc_joint.items() if k.startswith(c + ".")}
        effects.append(e)
    flags = [f for f in first.flags if f["stage"] in ("base calibration", "widened base calibration")]
    flags += [
        _flag(f, unc_joint, "final fit", next((c for c in named if f["parameter"].startswith(c + ".")), ""))
        for f in bound_flags(joint)
    ]
    decision = dict(first.decision)
    decision["stages"] = [{k: v for k, v in d.decision.items() if k != "rule"} for d in stages]
    if nested_final:
        decision["nested_final"] = nested_final
    after = float(np.mean([p["nrmse_after"] for p in per_log]))
    # (the joint fit is never worse than its start, the last stage's final model, which simulated every log)
    sims_final = cast(list[np.ndarray], [by_name[lg.name][1] for lg in given])
    d = Diagnosis(
        named[0],
        "",
        first.ranking,
        first.base,
        first.nrmse_before,
        first.nrmse_calibrated,
        after,
        per_log,
        first.windows,
        first.calibrated,
        joint.model,
        flags,
        first.fit_logs,
        first.validation_logs,
        first.noise_floor,
        decision,
        sum(x.n_simulations for x in stages) + sim.n_sims,
        "explained",
        effects,
        unc_joint,
        first.sims_nominal,
        first.sims_calibrated,
        sims_final,
    )
    d.stages = [x.ranking for x in stages]
    sigma = [first.noise_floor[lg.name] for lg in clogs]
    fin_ok = [s if s is not None else lg.p_meas for lg, s in zip(clogs, fin)]
    d.residual = describe_residual(clogs, fin_ok, model_config(config, joint.model).params, sigma, first.windows)
    d.explanation = (
        explain(d, effects[0]["params"], given) + _nested_final_note(nested_final) + _partial_answer(decision)
    )
    return d


def _simpler_nested_final(
    sim: BatchSimulator,
    unc: list[FitParam],
    joint: FitResult,
    named: list[str],
    n_eff: float,
    opt: DiagnoseOptions,
) -> tuple[list[str], FitResult, list[dict[str, Any]]]:
    """Occam among nested entries once more, on the final joint model: a named effect that reduces to a simpler
    catalogue entry (Effect.nests) not named beside it is replaced by that entry, refitted jointly from the
    reduced values, unless its extra freedom is very strongly evidenced (`EvidencePolicy.prefers_richer` on
    the two joint fits' BIC over all logs). Stage 1 chose between the nested pair on its own fits, where the
    richer one's extra parameter may hold what a later effect takes over: fresh seed 107 case_015, a dead time
    + entrained air, was named a sensor lag + the air, the sensor lag's lag share 0.0004 in the joint fit, i.e.
    a pure delay. Returns the names, the joint fit kept and the record of each comparison."""
    n_logs = len(sim.logs)

    def bic(res: FitResult) -> float:
        return bic_of(res.cost, n_logs, len(res.params), n_eff)

    records: list[dict[str, Any]] = []
    for richer in list(named):
        effect = get_effect(richer)
        for simpler in effect.nests:
            if simpler in named:
                continue
            reduced = {**_typical(simpler), **effect.reduce_to(simpler, joint.model.effects[richer])}
            effects = {
                (simpler if k == richer else k): (reduced if k == richer else dict(v))
                for k, v in joint.model.effects.items()
            }
            trial = [simpler if c == richer else c for c in named]
            params = [p for c in trial for p in effect_fit_params(c)] + unc
            start = Model(dict(joint.model.params), effects)
            z0 = np.array([p.to_unit(value_in(start, p)) for p in params])
            alt = calibrate(sim, params, start, list(range(n_logs)), z0=z0, max_nfev=opt.final_nfev)
            dbic = bic(joint) - bic(alt)
            keeps_richer = opt.policy.prefers_richer(dbic)
            records.append(
                {
                    "named": richer,
                    "simpler": simpler,
                    "reduced_values": {k: float(v) for k, v in effect.nests[simpler].items()},
                    "delta_bic_richer_vs_simpler": dbic,
                    "kept": richer if keeps_richer else simpler,
                    "strong_dbic": opt.policy.strong_dbic,
                    "rule": f"the richer one is kept only with dBIC <= {opt.policy.strong_dbic:g} over the joint fits",
                }
            )
            if not keeps_richer:
                named, joint = trial, alt
                break
    return named, joint, records


def _nested_final_note(records: Sequence[Mapping[str, Any]]) -> str:
    """The explanation's sentence for each named effect replaced by the simpler entry it reduced to."""
    s = ""
    for r in records:
        if r["kept"] == r["named"]:
            continue
        rich, simple = get_effect(r["named"]), get_effect(r["simpler"])
        fixed = ", ".join(f"{k} = {v:g}" for k, v in r["reduced_values"].items())
        s += (
            f" The search named the {simple.title} as a {rich.title} ({r['named']}); with the other effects in the "
            f"final joint fit the {simple.title} ({r['simpler']}, the {rich.title} with {fixed}) fits as well (dBIC "
            f"{r['delta_bic_richer_vs_simpler']:+.1f} for the richer form, which needs <= {r['strong_dbic']:g}), "
            "so the simpler entry is named."
        )
    return s


def _search_one(
    config: ModelConfig,
    logs: Sequence[LogData],
    opt: DiagnoseOptions,
    defer_veto: bool = False,
    reopen: Sequence[str] = (),
) -> tuple[Diagnosis, AnswerWithout | None, NameOther]:
    """Calibrate, locate, and name at most one missing effect beyond the config's own (the pipeline above).
    The fitted parameters of the config's effects in `reopen` (those named by earlier stages) are fitted again
    with the uncertain ones, in the base and with every candidate. Returns the stage's Diagnosis and, when it
    names an effect, how to answer without it (from the same fits; given {effect: why it is not named}), for
    `diagnose` to give when it upholds a veto `defer_veto` deferred or the named effects do not explain
    enough; else None."""
    logs = list(logs)
    if not logs:
        raise FitError("diagnose needs at least one log")
    later = bool(reopen)  # a further effect on top of those named: the policy's later-stage gate
    set_jobs(opt.jobs)
    known = effect_ids()
    # default: the catalogue entries that can act on this plant (its hooks and signals)
    cands = list(effects_for(config.plant) if opt.candidates is None else opt.candidates)
    for c in cands:
        if c not in known:
            raise FitError(f"unknown candidate effect '{c}' (known: {', '.join(known)})")
        why = get_effect(c).not_applicable(config.plant)
        if why:
            raise FitError(f"candidate effect '{c}' does not apply to plant {config.plant.id}: {why}")
    cands = [c for c in cands if c not in config.effects]
    # the diagnosis works on the logs in a canonical order (by content), so neither its answer nor its
    # floating-point path depends on the order they were given in; results are mapped back at the end
    given = list(logs)
    canon = canonical_order(given)
    logs = [given[k] for k in canon]
    n = len(logs)
    if opt.validation is not None:
        val_given = sorted(set(int(v) for v in opt.validation))
        if any(v < 0 or v >= n for v in val_given) or len(val_given) >= n:
            raise FitError(f"validation log indices {val_given} must leave at least one of the {n} logs for fitting")
        val_idx = sorted(canon.index(v) for v in val_given)
    else:
        val_idx = []
    fit_idx = [k for k in range(n) if k not in val_idx]
    folds = validation_folds(n, val_idx)

    sim = BatchSimulator(config, logs)
    # forward selection refits what earlier stages named, as stepwise regression re-estimates every term: a
    # first effect fitted alone has absorbed what it could of a second (a dead time the lag of a coil: seeds
    # 79/80's dead time + coil pairs, the coil then left 2.8-3.4 sigma it could not remove on the held dead time)
    unc = uncertain_fit_params(config, opt.uncertain) + [p for c in reopen for p in effect_fit_params(c)]
    base_keys = {p.key for p in unc if p.effect is None}
    base_effects = {k: dict(v) for k, v in config.effects.items()}
    nominal = Model({p.name: getattr(config.params, p.name) for p in unc if p.effect is None}, base_effects)
    z_nominal = np.array([p.to_unit(value_in(nominal, p)) for p in unc])
    z_start = z_nominal
    if opt.base_start is not None and not reopen:
        base_start = Model(
            {**nominal.params, **{k: float(v) for k, v in opt.base_start.items() if k in base_keys}}, base_effects
        )
        z_start = np.array([p.to_unit(value_in(base_start, p)) for p in unc])
    sigma = [noise_floor(lg.p_meas) for lg in logs]
    noise_n = [s / lg.span for s, lg in zip(sigma, logs)]
    bar = _Bar(6 + min(opt.polish_top, len(cands)), opt.progress, sim)
    try:
        # ---- 0. nominal ------------------------------------------------------------------------
        nom_sims = cast(list[np.ndarray], sim.run([nominal])[0])  # (a log it cannot simulate is an error here)
        if any(s is None for s in nom_sims):
            bad = [logs[k].name for k, s in enumerate(nom_sims) if s is None]
            raise FitError(f"the given model does not simulate {', '.join(bad)}")
        # ---- 1. base calibration on the fit logs (all logs unless --validate chose held-out ones) --
        base_fit = calibrate(
            sim, unc, nominal, fit_idx, z0=z_start, max_nfev=opt.base_nfev, on_iter=lambda: bar.note("base fit")
        )
        bar.tick("base calibrated")
        n_fit = sum(logs[k].n for k in fit_idx)
        r_base = FitProblem(sim, unc, nominal, fit_idx).fun(base_fit.z)
        corr = corr_length(r_base)
        n_eff = effective_samples(n_fit, corr)

        def bic(cost: float, k: int) -> float:
            return bic_of(cost, len(fit_idx), k, n_eff)

        def lr_off_of(c: str) -> float:
            """Profile-likelihood ratio of candidate c's strength at its off value (= the fair base, refitted)."""
            return likelihood_ratio(base_fit.cost, fitted[c].cost, n_eff)

        bar.tick("base on all logs")
        # ---- 3a. screening -------------------------------------------------------------------
        # every grid point twice: with the base-calibrated uncertain values (which may already compensate
        # for the effect, e.g. F_0 at a bound for a deadband) and with the nominal ones
        unc_sets = [base_fit.z, z_nominal]
        screen_models, owners = [], []
        fps_of: dict[str, list[FitParam]] = {}
        for c in cands:
            fps = effect_fit_params(c)
            if not fps:
                continue
            fps_of[c] = fps
            for g in _grid(c, fps):
                eff = dict(base_effects)
                eff[c] = g
                for si, zu in enumerate(unc_sets):
                    screen_models.append(with_values(Model({}, eff), unc, zu))
                    owners.append((c, si))
        screen = sim.run(screen_models, fit_idx) if screen_models else []
        # best grid point per (candidate, start set): (cost, effect values, uncertain z)
        best_screen: dict[str, dict[int, tuple[float, dict[str, float], np.ndarray]]] = {}
        for m, (c, si), sims in zip(screen_models, owners, screen):
            if not _complete(sims):
                continue
            cost = float(sum(nrmse(logs[k].p_meas, s) ** 2 for k, s in zip(fit_idx, sims)))
            cur = best_screen.setdefault(c, {})
            if si not in cur or cost < cur[si][0]:
                cur[si] = (cost, dict(m.effects[c]), unc_sets[si])
        # ---- 3a'. profile start: the uncertain values refitted with the effect present ------------
        # The calibrated base has already absorbed what it could of the missing effect (a dead time
        # into the fill timing, a supply droop into V_dead/k_pack), so at a realistic strength the
        # effect is penalised twice and the weakest grid point wins; the nominal values are far off
        # in the directions the logs do determine. A linear correction (the base Jacobian's
        # pseudo-inverse, well-determined directions only) undoes the compensation at every grid point;
        # at the best corrected point the uncertain values are refitted with the effect held fixed.
        profile = (
            _profile_starts(
                sim,
                unc,
                nominal,
                base_fit,
                fit_idx,
                logs,
                screen_models,
                owners,
                screen,
                opt.profile_nfev,
                on_iter=lambda: bar.note("profile starts"),
                jobs=opt.jobs,
            )
            if screen_models
            else {}
        )
        for c, prof in profile.items():
            best_screen.setdefault(c, {})[len(unc_sets)] = prof
        bar.tick("screened")
        # ---- 3b. polish from the best two starts of every candidate, then refine the leading few --
        order = sorted(best_screen, key=lambda c: min(v[0] for v in best_screen[c].values()))

        def polish(task: tuple[str, dict[str, float], np.ndarray]) -> FitResult:
            c, start, zu = task
            fixed_eff = dict(base_effects)
            fixed_eff[c] = dict(start)  # unfitted parameters stay at their typical values
            fixed = Model(dict(base_fit.model.params), fixed_eff)
            z0 = np.array([p.to_unit(start[p.name]) for p in fps_of[c]] + list(zu))
            return calibrate(
                sim,
                fps_of[c] + unc,
                fixed,
                fit_idx,
                z0=z0,
                max_nfev=opt.polish_nfev,
                on_iter=partial(bar.note, f"polish {c}"),
            )

        polish_tasks = [
            (c, start, zu)
            for c in order[: opt.polish_top]
            for _cost, start, zu in sorted(best_screen[c].values(), key=lambda v: v[0])[:POLISH_STARTS]
        ]
        fitted: dict[str, FitResult] = {}
        for (c, _start, _zu), res in zip(polish_tasks, map_fits(polish, polish_tasks, opt.jobs)):
            if c not in fitted or res.cost < fitted[c].cost:
                fitted[c] = res
        bar.tick(f"polished {len(order[: opt.polish_top])} candidates", min(opt.polish_top, len(order)))

        # refine the leading few twice: on from the polish, and afresh from the calibrated base's uncertain
        # values with the effect at its polished values. A polish that began at a profile start can settle
        # in a neighbouring valley of the uncertain parameters (F_0 vs k_a vs the fill timing): seed 21
        # case_019's dead time stalled at 0.69 % NRMSE there, where the base's own values lead to 0.31 %.
        def refine(task: tuple[str, str]) -> FitResult:
            c, how = task
            res = fitted[c]
            if how == "on":
                return calibrate(
                    sim,
                    res.params,
                    res.model,
                    fit_idx,
                    z0=res.z,
                    max_nfev=opt.refine_nfev,
                    on_iter=partial(bar.note, f"refine {c}"),
                )
            n_eff_par = len(res.params) - len(unc)
            return calibrate(
                sim,
                res.params,
                Model(dict(base_fit.model.params), res.model.effects),
                fit_idx,
                z0=np.concatenate([res.z[:n_eff_par], base_fit.z]),
                max_nfev=opt.refine_nfev,
                on_iter=partial(bar.note, f"refine {c}"),
            )

        def scan(c: str) -> FitResult:
            return _strength_scan(sim, fitted[c], c, fps_of[c][0], unc, fit_idx, on_iter=partial(bar.note, f"scan {c}"))

        leaders = sorted(fitted, key=lambda c: fitted[c].cost)[: opt.refine_top]
        refine_tasks = [(c, how) for c in leaders for how in ("on", "afresh")]
        refined = map_fits(refine, refine_tasks, opt.jobs)
        for k, c in enumerate(leaders):  # (cont, fresh, polished): the first of equal costs, as ever
            fitted[c] = min((refined[2 * k], refined[2 * k + 1], fitted[c]), key=lambda r: r.cost)
        for c, res in zip(leaders, map_fits(scan, leaders, opt.jobs)):
            fitted[c] = res
        # nested candidates (Effect.nests) start afresh from the richer candidate's fit reduced to them (a
        # sensor lag fitted with no lag share IS a dead time of its latency): the simpler one's own polish
        # may have ended in a worse valley, and the nested comparison in the ranking needs its best fit
        for c in list(fitted):
            effect = get_effect(c)
            for simpler in effect.nests:
                if simpler not in fps_of:
                    continue
                res = fitted[c]
                vals = effect.reduce_to(simpler, _effect_values(res, c))
                fps = fps_of[simpler]
                eff_y = dict(base_effects)
                eff_y[simpler] = {**_typical(simpler), **vals}
                z0 = np.array([p.to_unit(eff_y[simpler][p.name]) for p in fps] + list(res.z[-len(unc) :]))
                red = calibrate(
                    sim,
                    fps + unc,
                    Model(dict(base_fit.model.params), eff_y),
                    fit_idx,
                    z0=z0,
                    max_nfev=opt.polish_nfev,
                    on_iter=partial(bar.note, f"nested {simpler}"),
                )
                if simpler not in fitted or red.cost < fitted[simpler].cost:
                    fitted[simpler] = red
        bar.tick("refined")

        # ---- 3c. fair base: continue the base fit from the best candidates' fits --------------------
        # (a candidate's polish also keeps optimising the uncertain parameters; its gain must not be
        # mere extra convergence of the base model). The base IS the candidate at strength 0, so the
        # base is refitted along that path: the effect's strength lowered in steps, the uncertain values
        # refitted at each. Dropping the effect at once leaves the uncertain values compensating for it
        # (seed 2 case_003: without its 2.6 mA deadband a candidate's uncertain values fit at 1.08 %, the
        # base at 0.46 %) and the base never reaches the basin the candidate's extra freedom found.
        def fair_base(c: str) -> FitResult:
            res = fitted[c]
            zu = res.z[len(res.params) - len(unc) :]
            strength = fps_of[c][0]
            eff_vals = dict(res.model.effects[c])
            for frac in FAIR_BASE_PATH:
                eff = dict(base_effects)
                eff[c] = {**eff_vals, strength.name: strength.min + frac * (eff_vals[strength.name] - strength.min)}
                leg = calibrate(
                    sim,
                    unc,
                    Model(dict(nominal.params), eff),
                    fit_idx,
                    z0=zu,
                    max_nfev=FAIR_BASE_LEG_NFEV,
                    on_iter=lambda: bar.note("base re-check"),
                )
                zu = leg.z
            return calibrate(sim, unc, nominal, fit_idx, z0=zu, max_nfev=8, on_iter=lambda: bar.note("base re-check"))

        fair_from = sorted(fitted, key=lambda c: fitted[c].cost)[:2]
        for alt in map_fits(fair_base, fair_from, opt.jobs):
            if alt.cost < base_fit.cost:
                base_fit = alt

        # ---- 3d. nested guarantee: at strength 0 an effect IS the base model, so its fit may never be
        # worse than the (possibly re-checked) calibrated base. A candidate that landed worse is polished
        # again from the base's uncertain values with the effect at a small strength; if that still does
        # not beat the base, it keeps that small-strength start (no worse than the base, up to the tiny
        # strength), so it competes on what the effect itself adds.
        def from_small(c: str) -> FitResult:
            fps = fps_of[c]
            small = _small_start(c, fps)
            fixed_eff = dict(base_effects)
            fixed_eff[c] = dict(small)
            fixed = Model(dict(base_fit.model.params), fixed_eff)
            z0 = np.array([p.to_unit(small[p.name]) for p in fps] + list(base_fit.z))
            return calibrate(
                sim,
                fps + unc,
                fixed,
                fit_idx,
                z0=z0,
                max_nfev=opt.polish_nfev + 3,
                on_iter=partial(bar.note, f"nested {c}"),
            )

        worse = [c for c in fitted if fitted[c].cost > base_fit.cost]
        for c, res in zip(worse, map_fits(from_small, worse, opt.jobs)):
            fitted[c] = res if res.cost < fitted[c].cost else fitted[c]
        # ---- 1b. the calibrated base on all logs (for the report, the windows and the final answer) --
        base_all = (
            base_fit
            if not val_idx
            else calibrate(
                sim,
                unc,
                nominal,
                list(range(n)),
                z0=base_fit.z,
                max_nfev=max(3, opt.final_nfev),
                on_iter=lambda: bar.note("base, all logs"),
            )
        )
        cal_sims = cast(list[np.ndarray], sim.run([base_all.model])[0])  # (calibrated on these logs: simulates them)
        # ---- 2. locate -----------------------------------------------------------------------
        windows: list[Window] = []
        cal_cfg = model_config(config, base_all.model)
        for k, lg in enumerate(logs):
            windows += locate_windows(lg, cal_sims[k], cal_cfg.params, sigma[k])
        windows.sort(key=lambda w: (-w.rms, w.log, w.t_start))

        # ---- 4. validation and ranking -------------------------------------------------------
        # in-sample first (BIC on the fit logs), then the held-out figures of the base and of the leading
        # candidates (and the simpler ones they nest), fold by fold
        def heldout(res: FitResult, what: str) -> dict[int, float]:
            return heldout_nrmse(
                sim, res, folds, fit_idx, opt.loo_nfev, on_iter=lambda: bar.note(f"held out: {what}"), jobs=opt.jobs
            )

        by_bic = sorted(fitted, key=lambda c: (bic(fitted[c].cost, len(fitted[c].params)), c))
        to_validate = list(by_bic[: opt.validate_top])
        for c in list(to_validate):
            to_validate += [s for s in get_effect(c).nests if s in fitted and s not in to_validate]
        # the base and the candidates validated side by side (map_fits), each as it would be alone
        validated = ["none"] + [c for c in by_bic if c in to_validate]
        helds = dict(
            zip(
                validated,
                map_fits(lambda c: heldout(base_fit if c == "none" else fitted[c], c), validated, opt.jobs),
            )
        )
        base_held = helds["none"]
        bic_base = bic(base_fit.cost, len(unc))
        base_val = float(np.mean(list(base_held.values())))
        base_cand = Candidate(
            "none",
            {},
            base_fit.values,
            base_fit.mean_nrmse,
            base_val,
            bic_base,
            0.0,
            base_val,
            len(unc),
            heldout_per_log=base_held,
        )
        ranking: list[Candidate] = []
        for c in by_bic:
            res = fitted[c]
            k_par = len(res.params)
            b = bic(res.cost, k_par)
            db = b - bic_base
            held = helds.get(c, {})
            v = float(np.mean(list(held.values()))) if held else float("nan")
            score = v * math.exp(max(min(db / (2.0 * n_eff), 50.0), -50.0)) if held else float("inf")
            eff_vals = _effect_values(res, c)
            unc_vals = {p.name: p.from_unit(z) for p, z in zip(res.params, res.z) if p.effect is None}
            ranking.append(
                Candidate(c, eff_vals, unc_vals, res.mean_nrmse, v, b, db, score, k_par, heldout_per_log=held)
            )
        for c in cands:  # screened but not polished (or not simulable): listed for completeness
            if c not in fitted:
                starts = best_screen.get(c, {})  # {start set: (cost, effect values, uncertain z)}
                cost, start = min(starts.values(), key=lambda v: v[0])[:2] if starts else (float("nan"), _typical(c))
                ranking.append(
                    Candidate(
                        c,
                        start,
                        {},
                        math.sqrt(cost / len(fit_idx)) if cost == cost else float("nan"),
                        float("nan"),
                        float("nan"),
                        float("nan"),
                        float("inf"),
                        0,
                        True,
                    )
                )
        ranking.sort(key=lambda r: (r.score if r.score == r.score else float("inf"), r.effect))
        ranking = _prefer_nested(ranking, opt.policy)
        bar.tick("validated")
        # ---- decision ----------------------------------------------------------------------------
        held_idx = sorted(base_held)
        noise_val = float(np.sqrt(np.mean([noise_n[k] ** 2 for k in held_idx])))
        base_ms = float(np.mean(np.square(list(base_held.values()))))
        e_base2 = max(base_ms - noise_val**2, 0.0)
        best = ranking[0] if ranking and math.isfinite(ranking[0].score) else None
        noise_fit = float(np.sqrt(np.mean([noise_n[k] ** 2 for k in fit_idx])))
        e_fit2 = float(np.mean([max(e**2 - noise_n[k] ** 2, 0.0) for e, k in zip(base_fit.nrmse, fit_idx)]))
        how = (
            f"leave one log out ({len(folds)} folds)"
            if folds and not val_idx
            else "held-out (chosen logs)"
            if val_idx
            else "in-sample (one log)"
        )
        widened_once: list[tuple[list[FitParam], FitResult]] = []

        def widened_base() -> tuple[list[FitParam], FitResult]:
            """The base calibrated with its ranges widened, searched over the whole widened box: the rival of a
            named effect and the out-of-range check of an `unexplained` answer alike, fitted once per stage. The
            rival must be fitted as well as the effect it is weighed against: from the local starts alone it
            ended in another valley (fresh seed 88 case_009, effect-free with four parameters beyond their ranges:
            c_v at 1.83 for the rig's 2.27, 1.94x the excess of the air named; from the whole box 0.49x, vetoed;
            seed 86 case_011's leak 1.08x -> 0.28x)."""
            if not widened_once:
                widened_once.append(
                    _widened_fit(sim, unc, nominal, fit_idx, base_fit, opt.base_nfev, global_search=True, jobs=opt.jobs)
                )
            return widened_once[0]

        def decide(
            best: Candidate | None, only_if_named: bool = False
        ) -> tuple[Diagnosis, AnswerWithout | None] | None:
            """The stage's answer with `best` as its candidate: the policy's tests, the rival check, the report;
            and, when it names `best`, the answer without it. `only_if_named`: None when it does not name `best`
            (without the report's costlier parts: the out-of-range search and the closest entries)."""
            decision: dict[str, Any] = {
                "noise_nrmse": noise_val,
                "base_excess_nrmse": math.sqrt(e_base2),
                "noise_fit_nrmse": noise_fit,
                "base_excess_fit_nrmse": math.sqrt(e_fit2),
                "validation": how,
                "rule": opt.policy.rule,
                "name_sigma": opt.policy.gate_sigma(later),
                "min_gain": opt.policy.min_gain,
                "stands_out_fit": opt.policy.worth_searching(math.sqrt(e_fit2), noise_fit, later),
            }
            if not later:  # the first gate's decisive-evidence path (EvidencePolicy.decisive_below_gate)
                decision["decisive_below_gate"] = {
                    "sigma": opt.policy.weak_sigma,
                    "min_gain": opt.policy.weak_min_gain,
                    "max_delta_bic": opt.policy.strong_dbic,
                }
            chosen = None
            if best is not None:
                cand_ms = float(np.mean(np.square(list(best.heldout_per_log.values()))))
                e_c2 = max(cand_ms - noise_val**2, 0.0)
                gain = (e_base2 - e_c2) / e_base2 if e_base2 > 0 else 0.0
                decision.update({"best": best.effect, "gain": gain, "delta_bic": best.dbic})
                # missing physics shows in the fit logs too: a base that fits them to their noise has nothing
                # left for an effect to explain there, and its held-out excess is extrapolation of uncertain
                # values those logs do not pin down (seed 2 case_003, effect-free: fit logs 0.3 sigma above
                # noise, held out 0.9 sigma; every effect case of seeds 2 and 5 is >= 2.5 sigma in-sample)
                # A weak effect can be strongly evidenced in the fit logs yet show only a little on the
                # held-out log (a supply droop shows in the fast fill of a step and a staircase much more than
                # in a shift's ramp: seed 21 case_006, dBIC -34 with 20 % held-out gain; seed 22 case_009,
                # dBIC -134 with 18 %). The held-out log must still confirm it: seed 24 case_029, effect-free,
                # reached dBIC -83 with a held-out gain of 0.
                # an effect whose strength is not distinguishable from its off value is not named
                best_unc = uncertainty(sim, fitted[best.effect], fit_idx, corr)
                strength_unc = best_unc[f"{best.effect}.{fps_of[best.effect][0].name}"]
                lr_off = lr_off_of(best.effect)
                distinct = opt.policy.strength_distinct(strength_unc["ci95_reaches_min"], lr_off)
                decision.update(
                    {
                        "strength_ci95": strength_unc["ci95"],
                        "strength_lr_off": lr_off,
                        "strength_distinct_from_off": distinct,
                    }
                )
                if opt.policy.names(
                    math.sqrt(e_base2),
                    noise_val,
                    math.sqrt(e_fit2),
                    noise_fit,
                    gain,
                    best.dbic,
                    math.sqrt(e_c2) / noise_val,
                    distinct,
                    later,
                ):
                    chosen = best
                    if not decision["stands_out_fit"]:
                        decision["named_below_gate"] = True  # the policy's decisive-evidence path
            rival: dict[str, Any] = {}
            if (
                chosen is not None
                and opt.rival_check
                and any(f["parameter"] in base_keys for f in bound_flags(base_fit))
            ):
                # the base pinned at its bounds: could it reach the held-out logs as well with its parameters beyond
                # their stated ranges? A caveat within rival_ratio; better than the effect: a veto (with `defer_veto`
                # the effect stays named and the answer without it is handed back too: `diagnose` judges the veto on
                # the final model of the selection)
                rival = _rival_check(widened_base(), unc, heldout, noise_val, e_c2, chosen.effect, opt.policy)
                if rival["vetoes"]:
                    rival.update(
                        _effect_on_rival(
                            sim,
                            widened_base(),
                            fitted[chosen.effect],
                            fps_of[chosen.effect],
                            fit_idx,
                            heldout,
                            rival["excess_widened_heldout"],
                            noise_val,
                            n_eff,
                            opt,
                        )
                    )
                    rival["vetoes"] = not rival["needed_beyond_rival"]
                decision["base_rival"] = {k: v for k, v in rival.items() if k != "flags"}
            vetoed = bool(rival.get("vetoes"))
            if vetoed and not defer_veto:
                chosen = None
            if chosen is None and only_if_named:
                return None

            def answer(
                chosen: Candidate | None, decision: dict[str, Any], rejected: dict[str, str] | None = None
            ) -> Diagnosis:
                """The stage's Diagnosis with `chosen` named (or nothing): the final model, verdict, flags, report;
                `rejected`: {effect: why it is not named} where a later judgement rejected it."""
                # ---- 5. final model on all logs --------------------------------------------------
                if chosen is not None:
                    c = chosen.effect
                    res = fitted[c]
                    final = (
                        res
                        if not val_idx
                        else calibrate(
                            sim,
                            res.params,
                            res.model,
                            list(range(n)),
                            z0=res.z,
                            max_nfev=opt.final_nfev,
                            on_iter=lambda: bar.note("final fit"),
                        )
                    )
                    final_model = final.model
                    final_params = _effect_values(final, c)
                    flags_fit = final
                    final_unc = best_unc if final is res else uncertainty(sim, final, list(range(n)), corr)
                    effects = [
                        {
                            "effect": c,
                            "params": final_params,
                            "gain_heldout": decision["gain"],
                            "delta_bic": chosen.dbic,
                            "nrmse_heldout": chosen.nrmse_validation,
                            "uncertainty": {
                                k.split(".", 1)[1]: v for k, v in final_unc.items() if k.startswith(c + ".")
                            },
                        }
                    ]
                else:
                    final_model = base_all.model
                    final_params = {}
                    flags_fit = base_all
                    final_unc, effects = {}, []
                base_unc = uncertainty(sim, base_all, list(range(n)), corr)
                fin_raw = sim.run([final_model])[0]
                stands_out = bool(windows) and opt.policy.stands_out(
                    math.sqrt(e_base2), noise_val, math.sqrt(e_fit2), noise_fit
                )
                verdict = "explained" if chosen is not None else "unexplained" if stands_out else "none"
                out_of_range: dict[str, Any] = {}
                if verdict == "unexplained" and not opt.check_out_of_range:
                    decision["out_of_range"] = {"searched": False, "explains": False}
                elif verdict == "unexplained":
                    # before answering "unexplained": could the base reach the logs with its parameters beyond their
                    # stated ranges? Then the answer is the base's parameters (flagged), not missing physics. A
                    # global search: a false "unexplained" would come from a valley the local starts missed
                    out_of_range = _out_of_range_check(
                        widened_base(),
                        unc,
                        fit_idx,
                        base_fit,
                        noise_n,
                        noise_fit,
                        opt.policy,
                    )
                    decision["out_of_range"] = {k: v for k, v in out_of_range.items() if k != "flags"}
                    if out_of_range["explains"]:
                        verdict = "none"
                residual = describe_residual(
                    logs, [s if s is not None else c for s, c in zip(fin_raw, cal_sims)], cal_cfg.params, sigma, windows
                )
                closest = (
                    []
                    if chosen is not None
                    else _closest(
                        sim,
                        ranking,
                        fitted,
                        fps_of,
                        e_base2,
                        noise_val,
                        fit_idx,
                        corr,
                        math.sqrt(e_fit2) / noise_fit if noise_fit > 0 else math.inf,
                        opt.policy,
                        {c: lr_off_of(c) for c in fitted},
                        later,
                    )
                )
                reasons = dict(rejected or {})
                if vetoed:
                    reasons.setdefault(rival["effect"], _veto_reason(rival))
                for c_near in closest:
                    if c_near["effect"] in reasons:
                        c_near["rejected_because"] = [reasons[c_near["effect"]]] + [
                            w for w in c_near["rejected_because"] if not w.startswith("the residual stands out but")
                        ]
                bar.tick("final model")
                fin_sims = [s if s is not None else cal_sims[k] for k, s in enumerate(fin_raw)]
                flags = [_flag(f, base_unc, "base calibration") for f in bound_flags(base_all)]
                flags += out_of_range.get("flags", []) if out_of_range.get("explains") else []
                flags += rival.get("flags", []) if rival.get("rivals") else []
                if chosen is not None:
                    flags += [_flag(f, final_unc, "final fit", chosen.effect) for f in bound_flags(flags_fit)]
                # back to the order the logs were given in
                back = [canon.index(j) for j in range(n)]  # given position j -> canonical index
                per_log = []
                for k in back:
                    lg = logs[k]
                    role = (
                        "validation" if k in val_idx else ("fit, held out in turn" if folds and not val_idx else "fit")
                    )
                    per_log.append(
                        {
                            "log": lg.name,
                            "path": lg.path,
                            "role": role,
                            "nrmse_before": nrmse(lg.p_meas, nom_sims[k]),
                            "nrmse_calibrated": nrmse(lg.p_meas, cal_sims[k]),
                            "nrmse_after": nrmse(lg.p_meas, fin_sims[k]),
                            "noise_floor_Pa": sigma[k],
                            "noise_nrmse": noise_n[k],
                            "supply_Pa": lg.supply,
                            "nrmse_heldout_calibrated": base_held.get(k),
                            "nrmse_heldout_after": (chosen.heldout_per_log if chosen is not None else base_held).get(k),
                        }
                    )
                before = float(np.mean([p["nrmse_before"] for p in per_log]))
                calib = float(np.mean([p["nrmse_calibrated"] for p in per_log]))
                after = float(np.mean([p["nrmse_after"] for p in per_log]))
                validation_logs = sorted(logs[k].name for k in (val_idx or (range(n) if folds else [])))
                diag = Diagnosis(
                    chosen.effect if chosen is not None else verdict,
                    "",
                    ranking,
                    base_cand,
                    before,
                    calib,
                    after,
                    per_log,
                    windows,
                    dict(base_all.values),
                    final_model,
                    flags,
                    sorted(logs[k].name for k in fit_idx),
                    validation_logs,
                    {lg.name: s for lg, s in zip(logs, sigma)},
                    decision,
                    sim.n_sims,
                    verdict,
                    effects,
                    final_unc or base_unc,
                    [nom_sims[k] for k in back],
                    [cal_sims[k] for k in back],
                    [fin_sims[k] for k in back],
                    residual=residual,
                    closest=closest,
                )
                diag.explanation = explain(diag, final_params, logs)
                return diag

            # the answer without the effect, for `diagnose` to give when it upholds a deferred veto (the same fits)
            without = partial(answer, None, copy.deepcopy(decision)) if chosen is not None else None
            return answer(chosen, decision), without

        def name_other(effect: str) -> tuple[Diagnosis, AnswerWithout | None] | None:
            """The stage answered with another validated candidate as its best (`diagnose`'s other first effects),
            or None when the policy does not name it."""
            return decide(next(r for r in ranking if r.effect == effect), only_if_named=True)

        return (*cast(tuple[Diagnosis, AnswerWithout | None], decide(best)), name_other)
    finally:
        bar.close()


def _below_naming_gate(decision: dict[str, Any]) -> str:
    """Why a candidate that removes much of the held-out excess was not named: the base stood too little out
    of the noise in-sample (the naming gate, by design: it keeps effect-free rigs quiet)."""
    noise, excess = decision.get("noise_fit_nrmse", 0.0), decision.get("base_excess_fit_nrmse", 0.0)
    best, gain = decision.get("best", "none"), decision.get("gain", 0.0)
    gate, min_gain = decision.get("name_sigma", DEFAULT_POLICY.name_sigma), decision.get("min_gain", 1.0)
    if decision.get("stands_out_fit", True) or noise <= 0.0 or best == "none" or not gain >= min_gain:
        return ""
    dec = decision.get("decisive_below_gate")
    weak = (
        f" (or {dec['sigma']:g} with decisive evidence: >= {100 * dec['min_gain']:.0f} % removed, dBIC < "
        f"{dec['max_delta_bic']:g})"
        if dec
        else ""
    )
    return (
        f". The base stood {excess / noise:.1f} noise sigmas out in the fit logs, below the {gate:g} needed to name "
        f"anything{weak}; {best} came closest (it would remove {100 * gain:.0f} % of "
        "the held-out excess, dBIC "
        f"{decision.get('delta_bic', float('nan')):+.1f}): a longer or richer log decides"
    )


def explain(d: Diagnosis, final_params: dict[str, float], logs: Sequence[LogData]) -> str:
    """One or two sentences: what was left out, fitted values with units, where it shows."""
    where = ""
    if d.windows:
        w = d.windows[0]
        phases = []
        for x in d.windows[:4]:
            if x.phase not in phases:
                phases.append(x.phase)
        where = (
            f"; it shows as {w.shape} in the {' and '.join(phases[:2])} phase"
            f"{'s' if len(phases[:2]) > 1 else ''} (largest in {w.log} at {w.t_start:.2f}-{w.t_end:.2f} s, "
            f"{w.rms / 1e5:.2f} bar RMS)"
        )
    if d.verdict == "unexplained":
        near = "; ".join(f"{c['effect']} ({', '.join(c['rejected_because'])})" for c in d.closest) or "none fitted"
        return (
            f"Unexplained: the calibrated base model misses by more than the noise (NRMSE "
            f"{100 * d.nrmse_calibrated:.2f} %, noise floor {100 * d.decision['noise_nrmse']:.2f} %), and no "
            f"catalogue effect removes enough of it on held-out logs. The residual shows "
            f"{', '.join(d.residual.get('features', []))}{where}. Closest catalogue entries, rejected: {near}."
        )
    if d.effect == "none":
        s = (
            f"No candidate effect explains the mismatch beyond the sensor noise: the calibrated base model fits "
            f"with NRMSE {100 * d.nrmse_calibrated:.2f} % (nominal {100 * d.nrmse_before:.2f} %, noise floor "
            f"{100 * d.decision['noise_nrmse']:.2f} %)"
        )
        oor = d.decision.get("out_of_range", {})
        riv = d.decision.get("base_rival", {})
        if riv.get("vetoes"):
            s += f". {riv['effect']} came closest but is not named: {_veto_reason(riv)}"
        s += _below_naming_gate(d.decision)
        if oor.get("explains"):
            return s + (
                f". The residual stood out ({oor['sigmas_before']:.1f} noise sigmas in the fit logs) but the base "
                f"reaches the logs with {', '.join(oor['beyond'])} beyond the stated range"
                f"{'s' if len(oor['beyond']) > 1 else ''} ({oor['sigmas_widened']:.1f} sigmas left): check those "
                "parameters on the rig; no missing effect is needed."
            )
        if d.flags:
            s += (
                ". Note: "
                + ", ".join(f"{f['parameter']} ran to its {f['bound']}" for f in d.flags[:3])
                + " in the calibration, a hint of physics the catalogue does not cover"
            )
        return s + "."
    eff = get_effect(d.effect)
    units = {p.name: p.unit for p in eff.params}
    vals = ", ".join(
        f"{k} = {_fmt_value(v, units.get(k, ''))}"
        for k, v in final_params.items()
        if k in {p.name for p in eff.params[:2]}
    )
    title = eff.title or d.effect
    held = d.ranking[0]
    s = (
        f"The model left out the {title} ({d.effect}): fitted {vals}{where}. Adding it takes the NRMSE from "
        f"{100 * d.nrmse_calibrated:.2f} % (calibrated base; nominal {100 * d.nrmse_before:.2f} %) to "
        f"{100 * d.nrmse_after:.2f} %, held-out {100 * d.base.nrmse_validation:.2f} % -> "
        f"{100 * held.nrmse_validation:.2f} %."
    )
    for n_held, e in enumerate(d.effects[1:], start=2):
        more = get_effect(e["effect"])
        units_m = {p.name: p.unit for p in more.params}
        vals_m = ", ".join(
            f"{k} = {_fmt_value(v, units_m.get(k, ''))}"
            for k, v in e["params"].items()
            if k in {p.name for p in more.params[:2]}
        )
        earlier, held_now = ("it", "both") if n_held == 2 else ("them", f"all {n_held}")
        s += (
            f" With {earlier} in the model, the search again names the {more.title or e['effect']} ({e['effect']}): "
            f"fitted {vals_m}, removing {100 * e['gain_heldout']:.0f} % of the remaining held-out error above the "
            f"noise; the final model holds {held_now}, refitted jointly."
        )
    # a richer candidate that reduces to this one and fitted about as well (the nested rule chose this one)
    richer = next(
        (
            o
            for o in d.ranking[1:]
            if o.effect != "none"
            and math.isfinite(o.bic)
            and d.effect in get_effect(o.effect).nests
            and abs(o.bic - held.bic) < -DEFAULT_POLICY.strong_dbic
        ),
        None,
    )
    # (unless the effect gives that one as its look-alike: _with_look_alikes says so then)
    if richer is not None and richer.effect not in get_effect(d.effect).look_alikes(final_params, {}):
        fixed = ", ".join(f"{k} = {v:g}" for k, v in get_effect(richer.effect).nests[d.effect].items())
        s += (
            f" A {get_effect(richer.effect).title} with {fixed} ({richer.effect}) is the same model on these logs "
            f"and fits as well; pressure logs alone cannot tell the two apart, and the simpler one is named."
        )
    if d.decision.get("named_below_gate"):
        dec = d.decision
        s += (
            f" The base stood only {dec['base_excess_fit_nrmse'] / dec['noise_fit_nrmse']:.1f} noise sigmas out in the "
            f"fit logs (below the {dec['name_sigma']:g} of the first gate); it is named on decisive evidence "
            f"({100 * dec['gain']:.0f} % of the held-out excess removed, dBIC {dec['delta_bic']:+.1f}): a weak effect."
        )
    riv = d.decision.get("base_rival", {})
    if riv.get("rivals"):
        ranges = f"range{'s' if len(riv['beyond']) > 1 else ''}"
        how = (
            f"slightly better ({riv['excess_ratio']:.2f}x this model's excess error), yet fitted on top of it "
            f"{riv['effect']} still removes {100 * riv['gain_over_rival']:.0f} % of what it leaves (profile LR "
            f"{riv['lr_off_on_rival']:.1f})"
            if riv.get("needed_beyond_rival")
            else f"nearly as well ({riv['excess_ratio']:.2f}x this model's excess error, within {riv['rival_ratio']:g}x)"
        )
        s += (
            f" Caveat: the base alone, with {', '.join(riv['beyond'])} beyond the stated {ranges}, reaches the "
            f"held-out logs {how}: check those parameters on the rig before trusting {riv['effect']}."
        )
    return s
