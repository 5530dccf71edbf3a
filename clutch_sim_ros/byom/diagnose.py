"""Diagnose a bring-your-own base model: which missing physics does the recording ask for?

Protocol (documented in docs/byom.md):
1. calibrate the base model alone on the fit samples (bounded least squares, free run);
2. for every candidate effect, fit base + effect jointly (base values warm-started from step 1) and
   score it on the held-out validation samples (free run from the record's first sample);
3. rank by validation RMSE; a candidate is *eligible* only if it lowers the validation RMSE by more
   than `min_gain` (5 %) of the current one, lowers the BIC on the fit samples, and the current model's
   validation RMSE still stands above `noise_factor` x the noise floor estimated from the data;
4. the best eligible candidate is adopted, and (up to `max_effects`) the search repeats on top of it
   (candidates within 1 % of the best validation RMSE count as a tie: fewer parameters, then lower BIC,
   wins); nothing eligible at the first stage -> the answer is `none`.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from typing import Any, Mapping, Sequence

import numpy as np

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
    y_before: np.ndarray | None = None
    y_after: np.ndarray | None = None

    def to_dict(self) -> dict[str, Any]:
        d = {k: v for k, v in self.__dict__.items() if k not in ("y_before", "y_after")}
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
                 "(ok: * beats the current model by the rule, > adopted)",
                 f"{'stage':>5}  {'candidate':<26}{'RMSE fit':>10}{'RMSE val':>10}{'NRMSE val':>10}{'dBIC':>10}"
                 "  ok  params"]
        for r in self.ranking:
            ps = ", ".join(f"{k}={v:.3g}" for k, v in r["params"].items())
            mark = ">" if r["adopted"] else ("*" if r["eligible"] else " ")
            lines.append(f"{r['stage']:>5}  {r['effect']:<26}{r['rmse_fit']:>10.4g}{r['rmse_validation']:>10.4g}"
                         f"{100 * r['nrmse_validation']:>9.2f}%{r['delta_bic']:>10.1f}  {mark}   {ps}")
        lines += ["", f"held-out (validation) RMSE{u}: before {self.rmse_before:.4g} -> after {self.rmse_after:.4g}"
                  f"   (NRMSE {100 * self.nrmse_before:.2f}% -> {100 * self.nrmse_after:.2f}%)"]
        for name, val in self.baselines.items():
            lines.append(f"  compare: {name}: validation RMSE {val:.4g}")
        lines += [f"missing physics: {', '.join(self.effects) if self.effects else 'none'}", self.explanation]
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
             progress: bool = False) -> DiagnosisReport:
    """Rank the candidate effects for `model` on `data` (see the module docstring for the protocol)."""
    if max_effects < 1:
        raise ConfigError(f"max_effects must be >= 1, got {max_effects}")
    if not 0 <= min_gain < 1:
        raise ConfigError(f"min_gain must be in [0, 1), got {min_gain}")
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
    chain: list[Effect] = []
    current = base
    ranking: list[dict[str, Any]] = []
    for stage in range(1, max_effects + 1):
        chosen_ids = {e.id for e in chain}
        pool = [c for c in cands if c.id not in chosen_ids and not (_SUPERSETS.get(c.id, set()) & chosen_ids)
                and not any(c.id in _SUPERSETS.get(x, set()) for x in chosen_ids)]
        if not pool:
            break
        results = []
        for c in pool:
            res = fit(model, chain + [c], data, base_start=current.base_values, effect_start=current.effect_values)
            results.append((c, res))
            if bar is not None:
                bar.update(1)
        above_noise = current.rmse_validation > noise_factor * sigma
        entries = []
        for c, res in results:
            ok = bool(above_noise and res.rmse_validation < (1 - min_gain) * current.rmse_validation
                      and res.bic < current.bic)
            entries.append((res.rmse_validation, c, res, ok))
        entries.sort(key=lambda e: float(f"{e[0]:.6g}"))  # stable: catalogue order breaks exact ties
        ranking += [_entry(stage, c, res, current, ok) for _, c, res, ok in entries]
        winners = [(c, res) for _, c, res, ok in entries if ok]  # best validation first, catalogue order on ties
        if not winners:
            break
        c, res = winners[0]
        # near-tie (validation within 1 %): prefer the simpler candidate, then the lower BIC
        ties = [(cc, rr) for cc, rr in winners if rr.rmse_validation <= 1.01 * res.rmse_validation]
        c, res = min(ties, key=lambda w: (w[1].n_params, round(w[1].bic, 1), ties.index(w)))
        for r in ranking:
            if r["stage"] == stage and r["effect"] == c.id:
                r["adopted"] = True
        chain.append(c)
        current = res
    if bar is not None:
        bar.close()

    u = f" {data.output_unit}" if data.output_unit else ""
    if chain:  # the values of the final joint fit (they move a little when later effects join)
        what = "; then ".join(e.describe(v, scale) for e, v in zip(chain, current.effect_values))
        explanation = (f"The base model '{model.name}' leaves out {what}. Adding "
                       f"{'it' if len(chain) == 1 else 'them'} brings the held-out free-run RMSE from "
                       f"{base.rmse_validation:.4g} to {current.rmse_validation:.4g}{u} "
                       f"(NRMSE {100 * base.nrmse_validation:.2f}% -> {100 * current.nrmse_validation:.2f}%).")
    else:
        explanation = (f"No candidate beats the calibrated base model '{model.name}' beyond the noise: held-out "
                       f"RMSE {base.rmse_validation:.4g}{u}, noise floor {sigma:.3g}{u}, required gain "
                       f"{100 * min_gain:.0f}% and a lower BIC.")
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
        effect=chain[0].id if chain else "none", effects=[e.id for e in chain], explanation=explanation,
        ranking=ranking, rmse_before=base.rmse_validation, rmse_after=current.rmse_validation,
        nrmse_before=base.nrmse_validation, nrmse_after=current.nrmse_validation, rmse_fit_before=base.rmse_fit,
        rmse_fit_after=current.rmse_fit, noise_floor=sigma, base_params=dict(base.base_values),
        fitted_params=fitted, flags=flags, output_unit=data.output_unit,
        baselines=dict(baselines or {}), y_before=base.y_sim, y_after=current.y_sim)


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
