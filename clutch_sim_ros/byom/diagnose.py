"""Diagnose a bring-your-own base model: which missing physics does the recording ask for?

Protocol (documented in docs/byom.md):
1. calibrate the base model alone on the fit samples (bounded least squares, free run);
2. for every candidate effect, fit base + effect jointly (base values warm-started from step 1) and
   score it on the held-out validation samples (free run from the record's first sample);
3. rank by validation RMSE; a candidate is *eligible* by the decision policy (`analysis.policy.
   RelativeGainPolicy`): it lowers the validation RMSE by more than `min_gain` (5 %) of the current one,
   lowers the BIC on the fit samples, and the current model's validation RMSE still stands above
   `noise_factor` x the noise floor estimated from the data;
4. the best eligible candidate is adopted, and (up to `max_effects`) the search repeats on top of it (the
   forward-selection loop of `analysis.selection`, the same one the plants' engine runs)
   (candidates within 1 % of the best validation RMSE count as a tie: fewer parameters, then lower BIC,
   wins); nothing eligible at the first stage -> the verdict is `none`, or `unexplained` when the base
   still misses the validation samples by more than the policy's bar (the closest candidates are listed
   with why each was rejected).

The fits are the package's one fitting path (`analysis.calibrate`, through `byom.adapter`), so every named
effect's parameters carry standard errors and 95 % intervals (`analysis.calibrate.uncertainty`), and the
report carries the REPORT.json contract of `clutch-sim diagnose` (`verdict`, `effects`, `windows`, ...).
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

from ..analysis.calibrate import uncertainty
from ..analysis.locate import residual_runs, residual_shape
from ..analysis.metrics import corr_length
from ..analysis.policy import RelativeGainPolicy
from ..analysis.selection import forward_selection
from ..errors import ConfigError
from .effects import Effect, catalogue
from .fit import NRMSE_SOURCE, Dataset, FitResult, fit, noise_floor
from .model import BaseModel

__all__ = ["DiagnosisReport", "diagnose", "plot_report"]

# composite candidates that already contain others: not offered again once a part is adopted
_SUPERSETS: dict[str, set[str]] = {"input_deadband_backlash": {"input_deadband", "backlash"}}


@dataclass
class DiagnosisReport:
    """Result of `diagnose`; `to_dict()` is the JSON report, `table()` the printed one."""

    model: str
    data: str
    protocol: str
    effect: str
    effects: list[str]
    explanation: str
    ranking: list[dict[str, Any]]
    rmse_before: float
    rmse_after: float
    nrmse_before: float
    nrmse_after: float
    rmse_fit_before: float
    rmse_fit_after: float
    noise_floor: float
    base_params: dict[str, float]
    fitted_params: dict[str, Any]
    flags: list[str]
    output_unit: str
    nrmse_source: str = NRMSE_SOURCE
    baselines: dict[str, float] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)
    verdict: str = "none"  # explained | none | unexplained
    named: list[dict[str, Any]] = field(default_factory=list)  # {effect, params, uncertainty, gain_heldout}
    windows: list[dict[str, Any]] = field(default_factory=list)  # where the calibrated base misses the record
    closest: list[dict[str, Any]] = field(default_factory=list)  # nothing named: the nearest, why rejected
    rule: str = ""
    y_before: np.ndarray | None = None
    y_after: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        """The JSON report: the REPORT.json contract of `clutch-sim diagnose` (`effect`, `verdict`, `effects`
        as a list of {effect, params, uncertainty, gain_heldout}, `windows`, `ranking`, `flags`, ...)."""
        d = {k: v for k, v in self.__dict__.items() if k not in ("y_before", "y_after", "named", "effects")}
        d["effects"] = self.named
        d["effect_ids"] = list(self.effects)
        return _jsonable(d)

    def write_json(self, path: str) -> None:
        os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
        with open(path, "w", encoding="utf-8") as fh:
            json.dump(self.to_dict(), fh, indent=2)
            fh.write("\n")

    def table(self) -> str:
        u = f" [{self.output_unit}]" if self.output_unit else ""
        lines = [f"diagnosis of {self.model} on {self.data}", f"protocol: {self.protocol}",
                 f"noise floor (from data): {self.noise_floor:.4g}{u}; NRMSE from {self.nrmse_source}", "",
                 "(ok: * beats the current model by the rule, > adopted, x beats it but its strength is not "
                 "distinguishable from off)",
                 f"{'stage':>5}  {'candidate':<26}{'RMSE fit':>10}{'RMSE val':>10}{'NRMSE val':>10}{'dBIC':>10}"
                 "  ok  params"]
        for r in self.ranking:
            ps = ", ".join(f"{k}={v:.3g}" for k, v in r["params"].items())
            mark = ">" if r["adopted"] else ("*" if r["eligible"] else "x" if r.get("rejected_because") else " ")
            lines.append(f"{r['stage']:>5}  {r['effect']:<26}{r['rmse_fit']:>10.4g}{r['rmse_validation']:>10.4g}"
                         f"{100 * r['nrmse_validation']:>9.2f}%{r['delta_bic']:>10.1f}  {mark}   {ps}")
        lines += ["", f"held-out (validation) RMSE{u}: before {self.rmse_before:.4g} -> after {self.rmse_after:.4g}"
                  f"   (NRMSE {100 * self.nrmse_before:.2f}% -> {100 * self.nrmse_after:.2f}%)"]
        for name, val in self.baselines.items():
            lines.append(f"  compare: {name}: validation RMSE {val:.4g}")
        lines += [f"verdict: {self.verdict}; missing physics: {', '.join(self.effects) if self.effects else 'none'}",
                  self.explanation]
        for e in self.named:
            for name, un in e["uncertainty"].items():
                lines.append(f"  {e['effect']}.{name} = {un['value']:.4g} +- {un['se']:.2g} "
                             f"(95 %: {un['ci95'][0]:.4g} .. {un['ci95'][1]:.4g}) {un['unit']}".rstrip())
        for c in self.closest:
            lines.append(f"closest: {c['effect']}: {'; '.join(c['rejected_because'])}")
        for fl in self.flags:
            lines.append(f"flag: {fl}")
        for n in self.notes:
            lines.append(f"note: {n}")
        return "\n".join(lines)


def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


@dataclass
class _Stage:
    """One stage of the forward selection: the effect it adopted (None: nothing passed) and the model fitted."""

    effect: Effect | None
    result: FitResult
    gain: float


def _entry(stage: int, eff: Effect, res: FitResult, current: FitResult, eligible: bool) -> dict[str, Any]:
    return {"stage": stage, "effect": eff.id, "title": eff.title, "params": dict(res.effect_values[-1]),
            "units": {p.name: p.unit for p in eff.bound_params}, "base_params": dict(res.base_values),
            "rmse_fit": res.rmse_fit, "rmse_validation": res.rmse_validation, "nrmse_fit": res.nrmse_fit,
            "nrmse_validation": res.nrmse_validation, "delta_aic": res.aic - current.aic,
            "delta_bic": res.bic - current.bic, "score": res.rmse_validation / max(current.rmse_validation, 1e-300),
            "eligible": eligible, "adopted": False, "at_bounds": list(res.at_bounds)}


def diagnose(model: BaseModel, data: Dataset, *, effects: Sequence[str] | None = None,
             extra_effects: Sequence[Effect] = (), max_effects: int = 2, min_gain: float = 0.05,
             noise_factor: float = 1.2, baselines: Mapping[str, float] | None = None,
             progress: bool = False, policy: RelativeGainPolicy | None = None) -> DiagnosisReport:
    """Rank the candidate effects for `model` on `data` (see the module docstring for the protocol).
    `policy` replaces the decision rule that `min_gain` / `noise_factor` otherwise parametrise."""
    if max_effects < 1:
        raise ConfigError(f"max_effects must be >= 1, got {max_effects}")
    if not 0 <= min_gain < 1:
        raise ConfigError(f"min_gain must be in [0, 1), got {min_gain}")
    rule = policy or RelativeGainPolicy(min_gain=min_gain, noise_factor=noise_factor)
    scale = data.scale
    cands = catalogue(scale, effects, extra_effects)
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=1 + len(cands) * max_effects, desc=f"diagnose {model.name}", unit="fit", leave=False)
        except ImportError:  # pragma: no cover
            bar = None
    base = fit(model, [], data)
    if bar is not None:
        bar.update(1)
    sigma = noise_floor(data.y)
    ranking: list[dict[str, Any]] = []

    def search(named: Sequence[_Stage]) -> _Stage | None:
        """One stage: every remaining candidate fitted jointly with the named ones, the policy's best adopted."""
        chain = [st.effect for st in named if st.effect is not None]
        current = named[-1].result if named else base
        stage = len(named) + 1
        chosen_ids = {e.id for e in chain}
        pool = [c for c in cands if c.id not in chosen_ids and not (_SUPERSETS.get(c.id, set()) & chosen_ids)
                and not any(c.id in _SUPERSETS.get(x, set()) for x in chosen_ids)]
        if not pool:
            return None
        results = []
        for c in pool:
            res = fit(model, chain + [c], data, base_start=current.base_values, effect_start=current.effect_values)
            results.append((c, res))
            if bar is not None:
                bar.update(1)
        entries = []
        for c, res in results:
            ok = rule.names(current.rmse_validation, res.rmse_validation, current.bic, res.bic, sigma)
            entries.append((res.rmse_validation, c, res, ok))
        entries.sort(key=lambda e: float(f"{e[0]:.6g}"))  # stable: catalogue order breaks exact ties
        ranking.extend(_entry(stage, c, res, current, ok) for _, c, res, ok in entries)
        winners = [(c, res) for _, c, res, ok in entries if ok]  # best validation first, catalogue order on ties
        # an effect whose strength is not distinguishable from its off value is not named: the next one is
        while winners and not _distinct(winners[0][0], winners[0][1], data):
            c0 = winners.pop(0)[0]
            for r in ranking:
                if r["stage"] == stage and r["effect"] == c0.id:
                    r["eligible"] = False
                    r["rejected_because"] = "its strength is not distinguishable from off (95 % interval reaches it)"
        if not winners:
            return _Stage(None, current, 0.0)
        c, res = winners[0]
        # near-tie (validation within 1 %): prefer the simpler candidate, then the lower BIC
        ties = [(cc, rr) for cc, rr in winners if rr.rmse_validation <= 1.01 * res.rmse_validation]
        ties = [w for w in ties if w is winners[0] or _distinct(w[0], w[1], data)]
        c, res = min(ties, key=lambda w: (w[1].n_params, round(w[1].bic, 1), ties.index(w)))
        for r in ranking:
            if r["stage"] == stage and r["effect"] == c.id:
                r["adopted"] = True
        return _Stage(c, res, 1.0 - res.rmse_validation / current.rmse_validation)

    # the policy's gates act inside each stage (its `names` needs the current model above the noise), so
    # every stage is searched and its candidates are ranked in the report
    sel = forward_selection(search, lambda st: st.effect is not None, lambda st: True, max_effects)
    chain = [st.effect for st in sel.named if st.effect is not None]
    gains = [st.gain for st in sel.named]  # validation-RMSE gain of each adopted effect at its stage
    current = sel.named[-1].result if sel.named else base
    if bar is not None:
        bar.close()
    verdict = "explained" if chain else "unexplained" if rule.stands_out(base.rmse_validation, sigma) else "none"
    named = _named(chain, current, gains, data)
    closest = [] if chain else _closest(ranking, base, sigma, rule)

    u = f" {data.output_unit}" if data.output_unit else ""
    if chain:  # the values of the final joint fit (they move a little when later effects join)
        what = "; then ".join(e.describe(v, scale) for e, v in zip(chain, current.effect_values))
        explanation = (f"The base model '{model.name}' leaves out {what}. Adding "
                       f"{'it' if len(chain) == 1 else 'them'} brings the held-out free-run RMSE from "
                       f"{base.rmse_validation:.4g} to {current.rmse_validation:.4g}{u} "
                       f"(NRMSE {100 * base.nrmse_validation:.2f}% -> {100 * current.nrmse_validation:.2f}%).")
    elif verdict == "unexplained":
        near = ", ".join(c["effect"] for c in closest) or "none"
        explanation = (f"Unexplained: the calibrated base model '{model.name}' misses the held-out samples (RMSE "
                       f"{base.rmse_validation:.4g}{u}, {base.rmse_validation / max(sigma, 1e-300):.1f} x the noise "
                       f"floor {sigma:.3g}{u}), and no candidate removes enough of it ({rule.rule}). Closest: {near}; "
                       "none is named because it was only the least bad.")
    else:
        explanation = (f"No candidate beats the calibrated base model '{model.name}' beyond the noise: held-out "
                       f"RMSE {base.rmse_validation:.4g}{u}, noise floor {sigma:.3g}{u}, required gain "
                       f"{100 * rule.min_gain:.0f}% and a lower BIC.")
    fitted: dict[str, Any] = {"base": dict(current.base_values)}
    for e, v in zip(chain, current.effect_values):
        fitted[e.id] = {p.name: {"value": v[p.name], "unit": p.unit, "min": p.min, "max": p.max}
                        for p in e.bound_params}
    flags = [f"calibrated base alone: {b} (evidence of missing physics, or a bound to revisit)"
             for b in base.at_bounds]
    seen = {b.split(" (")[0] for b in base.at_bounds}
    flags += [f"final model: {b}" for b in current.at_bounds if b.split(" (")[0] not in seen]
    return DiagnosisReport(
        model=model.name, data=data.name, protocol=data.protocol or "fit/validate masks given by the caller",
        effect=chain[0].id if chain else verdict, effects=[e.id for e in chain], explanation=explanation,
        ranking=ranking, rmse_before=base.rmse_validation, rmse_after=current.rmse_validation,
        nrmse_before=base.nrmse_validation, nrmse_after=current.nrmse_validation, rmse_fit_before=base.rmse_fit,
        rmse_fit_after=current.rmse_fit, noise_floor=sigma, base_params=dict(base.base_values),
        fitted_params=fitted, flags=flags, output_unit=data.output_unit,
        baselines=dict(baselines or {}), y_before=base.y_sim, y_after=current.y_sim, verdict=verdict, named=named,
        windows=_windows(data, base.y_sim, sigma), closest=closest, rule=rule.rule)


def _distinct(effect: Effect, res: FitResult, data: Dataset) -> bool:
    """Is the effect's strength (its first parameter) distinguishable from its off value? Decided where the
    off value is the parameter's lower bound (the effect at that value leaves its signal unchanged: a delay,
    a width, a gap): the 95 % interval from the fitting path must not reach it. Effects whose off value lies
    elsewhere (a gain ratio of 1, a very fast resonance) pass."""
    p0 = effect.bound_params[0]
    vals = {**res.effect_values[-1], p0.name: p0.min}
    x = (data.u if data.u.ndim == 1 else data.u[:, 0]) if effect.where == "input" else res.y_sim
    scale = max(float(np.ptp(x)), 1e-12)
    if not np.allclose(effect.apply(np.array(x, dtype=np.float64), data.t, vals), x, rtol=0.0, atol=1e-9 * scale):
        return True
    if res.fit is None or res.simulator is None:
        return True
    r = data.y[data.fit] - res.y_sim[data.fit]
    un = uncertainty(res.simulator, res.fit, [0], corr_length(r)).get(f"{effect.id}.{p0.name}")
    return un is None or not un["ci95_reaches_min"]


def _named(chain: Sequence[Effect], final: FitResult, gains: Sequence[float], data: Dataset) -> list[dict[str, Any]]:
    """Each named effect with its values in the final joint fit, their standard errors and 95 % intervals
    (the fitting path's Gauss-Newton covariance, inflated by the residual's correlation length) and its gain."""
    if not chain or final.fit is None or final.simulator is None:
        return []
    r = data.y[data.fit] - final.y_sim[data.fit]
    unc = uncertainty(final.simulator, final.fit, [0], corr_length(r))
    out = []
    for e, vals, gain in zip(chain, final.effect_values, gains):
        out.append({"effect": e.id, "title": e.title, "params": dict(vals), "gain_heldout": gain,
                    "uncertainty": {k.split(".", 1)[1]: v for k, v in unc.items() if k.startswith(e.id + ".")}})
    return out


def _closest(ranking: Sequence[dict[str, Any]], base: FitResult, sigma: float,
             rule: RelativeGainPolicy, n: int = 3) -> list[dict[str, Any]]:
    """Nothing named: the first stage's best candidates and the rules each failed."""
    out = []
    for r in [r for r in ranking if r["stage"] == 1][:n]:
        gain = 1.0 - r["rmse_validation"] / max(base.rmse_validation, 1e-300)
        why = []
        if gain <= rule.min_gain:
            why.append(f"lowers the validation RMSE by {100 * gain:.1f} % (needs > {100 * rule.min_gain:.0f} %)")
        if r["delta_bic"] >= 0:
            why.append(f"dBIC {r['delta_bic']:+.1f} (needs < 0)")
        if not rule.worth_searching(base.rmse_validation, sigma):
            why.append(f"the base is within {rule.noise_factor:g} x the noise floor on the validation samples")
        out.append({"effect": r["effect"], "params": r["params"], "gain_heldout": gain, "delta_bic": r["delta_bic"],
                    "rejected_because": why or ["no rule failed alone"]})
    return out


def _windows(data: Dataset, y_base: np.ndarray, sigma: float, max_windows: int = 12) -> list[dict[str, Any]]:
    """Where the calibrated base misses the record: residual runs above 3 noise sigmas (and 2 % of the output
    range), smoothed over 1 % of the record, with the part (fit / validation) and the residual's shape."""
    r = data.y - y_base
    n = data.t.size
    span = float(np.ptp(data.y)) or 1.0
    smooth = max(1, n // 100)
    runs = residual_runs(r, max(3.0 * sigma, 0.02 * span), smooth, smooth)
    out = []
    for a, b in runs:
        if b - a < max(3, smooth // 2):
            continue
        part = "validation" if data.validate[a:b].mean() >= 0.5 else "fit"
        shape, lag = residual_shape(data.t[a:b], r[a:b], y_base[a:b], data.y[a:b], part)
        out.append({"log": data.name, "t_start": float(data.t[a]), "t_end": float(data.t[b - 1]), "phase": part,
                    "rms": float(np.sqrt(np.mean(r[a:b] ** 2))), "mean": float(np.mean(r[a:b])), "shape": shape,
                    "lag": lag, "time_unit": data.time_unit})
    out = [w for w in out if w["t_end"] > w["t_start"]]
    out.sort(key=lambda w: -w["rms"])
    return out[:max_windows]


def plot_report(report: DiagnosisReport, data: Dataset, path: str) -> None:
    """PNG: measured output vs the calibrated base model and the diagnosed model (free run), validation
    samples shaded, with the residuals below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if report.y_before is None or report.y_after is None:
        raise ConfigError("plot_report needs a report fresh from diagnose() (the simulated outputs)")
    fig, (ax, axr) = plt.subplots(2, 1, figsize=(11, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]})
    t = data.t
    after = "+".join(report.effects) if report.effects else "none"
    ax.plot(t, data.y, "k", lw=1.0, label=f"measured {data.output_name}")
    ax.plot(t, report.y_before, lw=1.0, label=f"base {report.model} (val RMSE {report.rmse_before:.3g})")
    ax.plot(t, report.y_after, lw=1.0, label=f"+ {after} (val RMSE {report.rmse_after:.3g})")
    axr.plot(t, data.y - report.y_before, lw=0.8, label="residual, base")
    axr.plot(t, data.y - report.y_after, lw=0.8, label="residual, diagnosed")
    for a in (ax, axr):
        edges = np.flatnonzero(np.diff(np.r_[0, data.validate.astype(int), 0]))
        for k0, k1 in zip(edges[::2], edges[1::2]):
            a.axvspan(t[k0], t[min(k1, t.size - 1)], color="0.9", zorder=0)
        a.grid(True, alpha=0.4)
        a.legend(loc="upper right", fontsize=8)
    unit = f" [{data.output_unit}]" if data.output_unit else ""
    ax.set_ylabel(f"{data.output_name}{unit}")
    axr.set_ylabel("residual")
    axr.set_xlabel(f"time [{data.time_unit}] (shaded: validation samples)")
    ax.set_title(f"{report.data}: missing physics {after}", fontsize=10)
    fig.tight_layout()
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
