"""Blind discovery benchmark: the diagnosis on truth-generator cases whose concealed effect it never sees.

For every case the truth generator (clutch_sim_ros.truth, kept apart from the candidate plug-ins) writes
four bench logs and a truth.json. The diagnosis gets the first three logs only (step 10 bar, staircase,
TCU shift; it holds out the last of those internally for its ranking) and never opens truth.json; the fourth
log (the step at 8 or 12 bar, an operating point the fit never saw) is the benchmark's held-out log, scored
with the calibrated base model ("before") and the diagnosed model ("after"). Only after the diagnosis
has answered is truth.json read, to fill the confusion matrix.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import numpy as np

from ..core.params import ModelConfig, load_config
from .batchsim import BatchSimulator, Model
from .dataset import load_logs
from .diagnose import DiagnoseOptions, diagnose
from .metrics import nrmse

__all__ = ["CaseResult", "run_case", "run_benchmark", "summarise", "format_summary", "per_kind", "format_kinds"]


@dataclass
class CaseResult:
    case: str
    truth: str
    predicted: str
    heldout_log: str
    heldout_nominal: float
    heldout_before: float  # calibrated base model
    heldout_after: float  # diagnosed model
    nrmse_fit_before: float
    nrmse_fit_after: float
    runtime_s: float
    explanation: str
    fitted: dict[str, Any]
    truth_params: dict[str, Any]
    decision: dict[str, Any] | None = None
    ranking: list[dict[str, Any]] | None = None
    base_validation: float | None = None
    kind: str = "single"  # single | pair | out-of-catalogue | effect-free | single-wide-base
    truth_effects: list[str] | None = None  # the concealed effects (a pair has two)
    predicted_effects: list[str] | None = None  # every effect the diagnosis named, in order
    verdict: str = ""
    base_flags: list[str] | None = None  # base parameters the calibration left at a range limit
    widened_flags: list[str] | None = None  # base parameters a widened calibration moved beyond their ranges
    look_alikes: list[str] | None = None  # effects the report says leave the same logs as a named one
    truth_base_outside: list[str] | None = None  # base parameters the rig drew beyond their stated ranges

    def to_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


def run_case(
    case_dir: str,
    logs: Sequence[str],
    config: ModelConfig,
    jobs: int | None = None,
    progress: bool = False,
    candidates: Sequence[str] | None = None,
) -> tuple[str, dict[str, Any]]:
    """Diagnose one case blind: fit logs = all but the last; returns (effect, figures). Reads no truth."""
    fit_paths, held_path = list(logs[:-1]), logs[-1]
    fit_logs = load_logs(fit_paths, config.params.p_s_nominal)
    held = load_logs([held_path], config.params.p_s_nominal)
    t0 = time.perf_counter()
    d = diagnose(config, fit_logs, DiagnoseOptions(candidates=candidates, jobs=jobs, progress=progress))
    runtime = time.perf_counter() - t0
    sim = BatchSimulator(config, held)
    nominal_unc = {n: getattr(config.params, n) for n in config.uncertain}
    out = sim.run([Model(nominal_unc, {}), Model(dict(d.calibrated), {}), d.final_model])
    vals = [nrmse(held[0].p_meas, o[0]) if o[0] is not None else float("nan") for o in out]
    return d.effect, {
        "heldout_log": os.path.basename(held_path),
        "heldout_nominal": vals[0],
        "heldout_before": vals[1],
        "heldout_after": vals[2],
        "nrmse_fit_before": d.nrmse_calibrated,
        "nrmse_fit_after": d.nrmse_after,
        "runtime_s": runtime,
        "explanation": d.explanation,
        "fitted": {k: dict(v) for k, v in d.final_model.effects.items()},
        "decision": {k: v for k, v in d.decision.items() if k != "rule"},
        "ranking": [
            {
                "effect": c.effect,
                "nrmse_fit": c.nrmse_fit,
                "nrmse_validation": c.nrmse_validation,
                "delta_bic": c.dbic,
                "score": c.score,
            }
            for c in d.ranking[:4]
        ],
        "base_validation": d.base.nrmse_validation,
        "verdict": d.verdict,
        "predicted_effects": [e["effect"] for e in d.effects],
        "look_alikes": sorted({a["effect"] for e in d.effects for a in e.get("look_alikes", [])}),
        "base_flags": [f["parameter"] for f in d.flags if f["stage"] == "base calibration"],
        "widened_flags": [f["parameter"] for f in d.flags if f["stage"] == "widened base calibration"],
    }


def run_benchmark(
    n_per_effect: int = 3,
    seed: int = 1,
    out_dir: str = "discovery",
    n_none: int | None = None,
    effects: Sequence[str] | None = None,
    jobs: int | None = None,
    on_case: Callable[[CaseResult], None] | None = None,
    n_pair: int | None = None,
    n_ooc: int | None = None,
    n_wide: int = 0,
) -> list[CaseResult]:
    """Generate (or reuse) the suite under out_dir/cases and diagnose every case blind."""
    from ..truth import TRUTH_FILE, generate_suite

    cases_dir = os.path.join(out_dir, "cases")
    suite_file = os.path.join(cases_dir, "suite.json")
    key = {
        "seed": int(seed),
        "n_per_effect": int(n_per_effect),
        "n_none": n_none,
        "effects": list(effects or []),
        "n_pair": n_pair,
        "n_ooc": n_ooc,
        "n_wide": int(n_wide),
        "generator": 2,
    }
    key_file = os.path.join(out_dir, "suite_key.json")
    cases: list[tuple[str, list[str]]] = []
    if os.path.isfile(suite_file) and os.path.isfile(key_file) and json.load(open(key_file)) == key:
        for name in json.load(open(suite_file))["cases"]:
            cdir = os.path.join(cases_dir, name)
            logs = sorted(f for f in os.listdir(cdir) if f.endswith(".csv"))
            cases.append((cdir, _programme_order(cdir, logs)))
    else:
        os.makedirs(out_dir, exist_ok=True)
        infos = generate_suite(
            n_per_effect,
            seed,
            cases_dir,
            n_none=n_none,
            effects=effects,
            jobs=max(1, int(jobs or 1)),
            n_pair=n_pair,
            n_ooc=n_ooc,
            n_wide=n_wide,
        )
        with open(key_file, "w", encoding="utf-8") as fh:
            json.dump(key, fh)
        cases = [(i.case_dir, list(i.logs)) for i in infos]
    config = load_config()
    results = []
    for cdir, logs in cases:
        predicted, fig = run_case(cdir, logs, config, jobs=jobs)
        # scoring only: the truth is read after the diagnosis has answered
        with open(os.path.join(cdir, TRUTH_FILE), encoding="utf-8") as fh:
            truth = json.load(fh)
        kind = truth.get("kind", "effect-free" if truth["effect"] == "none" else "single")
        concealed = truth.get("effects", [] if truth["effect"] == "none" else [truth["effect"]])
        res = CaseResult(
            os.path.basename(cdir),
            truth["effect"],
            predicted,
            truth_params=truth.get("params", {}),
            kind=kind,
            truth_effects=concealed,
            truth_base_outside=truth.get("base_outside_ranges", []),
            **fig,
        )
        results.append(res)
        if on_case is not None:
            on_case(res)
        _write_results(out_dir, seed, n_per_effect, results, complete=len(results) == len(cases))
    return results


def _write_results(out_dir: str, seed: int, n_per_effect: int, results: Sequence[CaseResult], complete: bool) -> None:
    """results.json after every case (a long run that is stopped keeps what it did; `complete` says if all)."""
    path = os.path.join(out_dir, "results.json")
    with open(f"{path}.tmp", "w", encoding="utf-8") as fh:
        json.dump(
            {
                "seed": seed,
                "n_per_effect": n_per_effect,
                "complete": complete,
                "results": [r.to_dict() for r in results],
                "summary": summarise(results),
            },
            fh,
            indent=2,
            default=float,
        )
    os.replace(f"{path}.tmp", path)


def _programme_order(cdir: str, logs: list[str]) -> list[str]:
    """The generator's log order (truth.json lists names only, not the effect, so it is safe to use here)."""
    order = ["step_10bar.csv", "staircase_10bar.csv", "shift_10bar.csv"]
    rest = [f for f in logs if f not in order]
    return [os.path.join(cdir, f) for f in order if f in logs] + [os.path.join(cdir, f) for f in rest]


def _named(r: CaseResult) -> list[str]:
    if r.predicted_effects is not None:
        return list(r.predicted_effects)
    return [] if r.predicted in ("none", "unexplained") else [r.predicted]


def per_kind(results: Sequence[CaseResult]) -> dict[str, dict[str, Any]]:
    """The issue-14 figures per case kind: single top-1; pair both / at least one named (and, for both, how
    often an effect the rig does not have was named); out of catalogue
    no catalogue name (and how often `unexplained`); effect-free false alarms; a single effect on a base beyond
    its ranges: top-1 as single, and how often the report flagged a parameter the rig has beyond its range; held-out
    error improved whenever something was named."""
    out: dict[str, dict[str, Any]] = {}
    for kind in KINDS:
        rs = [r for r in results if r.kind == kind]
        if not rs:
            continue
        named = [r for r in rs if _named(r)]
        row: dict[str, Any] = {
            "n": len(rs),
            "named": len(named),
            "heldout_improved_when_named": (sum(r.heldout_after < r.heldout_before for r in named), len(named)),
            "median_runtime_s": float(np.median([r.runtime_s for r in rs])),
            "max_runtime_s": float(np.max([r.runtime_s for r in rs])),
            "over_120_s": sum(r.runtime_s > 120.0 for r in rs),
        }
        if kind in ("single", "pair", "single-wide-base"):
            # a name the rig does not have, beside the true ones or instead of them: one more thing to check
            row["wrong_names"] = sum(bool(set(_named(r)) - set(r.truth_effects or [r.truth])) for r in rs)
        if kind in ("single", "single-wide-base"):
            row["top1"] = sum(r.predicted == r.truth for r in rs)
        if kind == "single-wide-base":
            # the report flagged (at a range limit, or moved beyond it by the widened fit) a parameter the rig has
            # beyond its range
            row["beyond_flagged"] = sum(
                bool((set(r.base_flags or []) | set(r.widened_flags or [])) & set(r.truth_base_outside or []))
                for r in rs
            )
        elif kind == "pair":
            row["both_named"] = sum(set(r.truth_effects or []) <= set(_named(r)) for r in rs)
            # not the target: both named, or one of them as a look-alike the report gives for a named effect
            # (a dead time beside a sensor latency on pressure-only logs)
            row["both_named_or_look_alike"] = sum(
                set(r.truth_effects or []) <= set(_named(r)) | set(r.look_alikes or []) for r in rs
            )
            row["at_least_one"] = sum(bool(set(r.truth_effects or []) & set(_named(r))) for r in rs)
        elif kind == "out-of-catalogue":
            row["no_catalogue_name"] = sum(not _named(r) for r in rs)
            row["unexplained"] = sum(r.verdict == "unexplained" for r in rs)
        elif kind == "effect-free":
            row["false_alarms"] = sum(r.predicted != "none" for r in rs)
            row["unexplained"] = sum(r.verdict == "unexplained" for r in rs)
        out[kind] = row
    return out


KINDS = ("single", "pair", "out-of-catalogue", "effect-free", "single-wide-base")

TARGETS = {
    "single": ("top1", 0.95, ">="),
    "single-wide-base": ("top1", 0.95, ">="),  # no target of the issue's own: single's
    "pair": ("both_named", 0.80, ">="),
    "out-of-catalogue": ("no_catalogue_name", 0.90, ">="),
    "effect-free": ("false_alarms", 0.05, "<="),
}


def format_kinds(kinds: dict[str, dict[str, Any]]) -> str:
    """The per-kind table (markdown), as README and docs/diagnosis.md print it."""
    lines = [
        "| kind | cases | measure | result | target | held-out error improved when named | median time |",
        "|---|---|---|---|---|---|---|",
    ]
    for kind, row in kinds.items():
        key, target, op = TARGETS[kind]
        n = row["n"]
        measures = (
            [(key, row[key])]
            + ([("at_least_one", row["at_least_one"])] if kind == "pair" else [])
            + ([("unexplained", row["unexplained"])] if "unexplained" in row else [])
        )
        txt = "; ".join(f"{m.replace('_', ' ')} {v}/{n} ({100 * v / n:.0f} %)" for m, v in measures)
        imp, nn = row["heldout_improved_when_named"]
        also = " (at least one >= 95 %)" if kind == "pair" else ""
        lines.append(
            f"| {kind} | {n} | {key.replace('_', ' ')} | {txt} | {op} {100 * target:.0f} %{also} | "
            f"{imp}/{nn} | {row['median_runtime_s']:.0f} s |"
        )
    return "\n".join(lines)


def summarise(results: Sequence[CaseResult]) -> dict[str, Any]:
    kinds = per_kind(results)
    results = [r for r in results if r.kind in ("single", "effect-free")]  # the confusion matrix: single + none
    if not results:
        return {"per_kind": kinds}
    labels = sorted({r.truth for r in results} | {r.predicted for r in results}, key=lambda s: (s == "none", s))
    conf = {t: {p: 0 for p in labels} for t in labels}
    for r in results:
        conf[r.truth][r.predicted] += 1
    eff = [r for r in results if r.truth != "none"]
    non = [r for r in results if r.truth == "none"]
    top1 = float(np.mean([r.predicted == r.truth for r in eff])) if eff else float("nan")
    overall = float(np.mean([r.predicted == r.truth for r in results])) if results else float("nan")
    fa = float(np.mean([r.predicted != "none" for r in non])) if non else float("nan")
    improved = [r.heldout_after < r.heldout_before for r in eff]
    return {
        "labels": labels,
        "confusion": conf,
        "n_cases": len(results),
        "n_effect_cases": len(eff),
        "n_none_cases": len(non),
        "top1_accuracy": top1,
        "overall_accuracy": overall,
        "false_alarm_rate": fa,
        "heldout_improved_fraction": float(np.mean(improved)) if improved else float("nan"),
        "median_heldout_nominal": float(np.median([r.heldout_nominal for r in eff])) if eff else float("nan"),
        "median_heldout_before": float(np.median([r.heldout_before for r in eff])) if eff else float("nan"),
        "median_heldout_after": float(np.median([r.heldout_after for r in eff])) if eff else float("nan"),
        "median_runtime_s": float(np.median([r.runtime_s for r in results])) if results else float("nan"),
        "per_kind": kinds,
    }


def format_summary(s: dict[str, Any]) -> str:
    if "labels" not in s:
        return format_kinds(s["per_kind"])
    labels = s["labels"]
    short = {lab: lab[:8] for lab in labels}
    w = max(len(lab) for lab in labels) + 2
    lines = [
        "confusion matrix (rows: concealed truth, columns: diagnosed)",
        " " * w + " ".join(f"{short[lab]:>8s}" for lab in labels),
    ]
    for t in labels:
        lines.append(f"{t:<{w}s}" + " ".join(f"{s['confusion'][t][p]:>8d}" for p in labels))
    lines += [
        f"top-1 accuracy on effect cases: {100 * s['top1_accuracy']:.1f} % ({s['n_effect_cases']} cases; target >= 95 %)",
        f"false-alarm rate on none cases: {100 * s['false_alarm_rate']:.1f} % ({s['n_none_cases']} cases; target <= 5 %)",
        f"overall accuracy: {100 * s['overall_accuracy']:.1f} % of {s['n_cases']} cases",
        f"held-out NRMSE improved (after < calibrated base) in {100 * s['heldout_improved_fraction']:.1f} % of effect "
        f"cases (target >= 90 %)",
        f"median held-out NRMSE on effect cases: nominal {100 * s['median_heldout_nominal']:.2f} %, calibrated base "
        f"(before) {100 * s['median_heldout_before']:.2f} %, diagnosed model (after) {100 * s['median_heldout_after']:.2f} %",
        f"median diagnosis time per case: {s['median_runtime_s']:.1f} s",
        "",
        "per kind:",
        format_kinds(s["per_kind"]),
    ]
    return "\n".join(lines)
