"""Diagnosis outputs: REPORT.json (the contract), FITTED.yaml (a complete runnable model), PNG plots, HTML.

FITTED.yaml is written with `ModelConfig.save`, so `clutch-sim simulate --config FITTED.yaml LOG.csv` runs
the fitted model (base + chosen effect + fitted values) like any other config.
"""

from __future__ import annotations

import html
import json
import math
import os
from typing import Any, Sequence

import numpy as np

from ..core.params import ModelConfig
from .dataset import LogData
from .diagnose import Diagnosis, answer_config, model_config
from .phases import label_phases, segments

__all__ = ["report_dict", "write_report_json", "save_fitted", "write_html_report", "clean_json"]


def clean_json(obj: Any) -> Any:
    """Non-finite floats -> None (strict JSON), numpy scalars -> Python."""
    if isinstance(obj, dict):
        return {str(k): clean_json(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [clean_json(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        v = float(obj)
        return v if math.isfinite(v) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.ndarray):
        return clean_json(obj.tolist())
    return obj


def report_dict(
    d: Diagnosis, config: ModelConfig, fitted_path: str | None = None, runtime_s: float | None = None
) -> dict[str, Any]:
    calibrated = {}
    for name, v in d.calibrated.items():
        r = config.uncertain.get(name)
        calibrated[name] = {
            "value": v,
            "nominal": float(getattr(config.params, name)),
            "min": r.min if r else None,
            "max": r.max if r else None,
        }
    out = {
        "effect": d.effect,
        "verdict": d.verdict,
        "effects": d.effects,
        "explanation": d.explanation,
        "ranking": [c.to_dict() for c in d.ranking],
        "base": d.base.to_dict(),
        "nrmse_before": d.nrmse_before,
        "nrmse_calibrated": d.nrmse_calibrated,
        "nrmse_after": d.nrmse_after,
        "windows": [w.to_dict() for w in d.windows],
        "calibrated": {k: v["value"] for k, v in calibrated.items()},
        "calibrated_parameters": calibrated,
        "flags": d.flags,
        "uncertainty": d.uncertainty,
        "residual": d.residual,
        "closest": d.closest,
        "per_log": d.per_log,
        "fit_logs": d.fit_logs,
        "validation_logs": d.validation_logs,
        "noise_floor_Pa": d.noise_floor,
        "decision": d.decision,
        "fitted_model": {
            "path": fitted_path,
            "effects": {k: dict(v) for k, v in d.final_model.effects.items()},
            "parameters": dict(d.final_model.params),
        },
        "n_simulations": d.n_simulations,
        "nrmse_definition": "sqrt(mean(((p_meas - p_sim) / (max(p_meas) - min(p_meas)))^2)) per log, mean over "
        "logs (plant reference section 7, seed 004 eq. 12)",
    }
    if runtime_s is not None:
        out["runtime_s"] = runtime_s
    return clean_json(out)


def write_report_json(path: str, report: dict[str, Any]) -> None:
    tmp = f"{path}.tmp{os.getpid()}"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(report, fh, indent=2, allow_nan=False)
        fh.write("\n")
    os.replace(tmp, path)


def save_fitted(path: str, d: Diagnosis, config: ModelConfig) -> ModelConfig:
    cfg = model_config(answer_config(config, d), d.final_model)
    beyond = d.decision.get("beyond_ranges", {}).get("beyond")
    head = (
        f"Fitted by clutch-sim diagnose: verdict {d.verdict}, effects = "
        f"{', '.join(e['effect'] for e in d.effects) or d.effect}\n"
        f"NRMSE nominal {100 * d.nrmse_before:.3f} %, calibrated {100 * d.nrmse_calibrated:.3f} %, "
        f"fitted {100 * d.nrmse_after:.3f} %\n"
        f"logs: {', '.join(p['log'] for p in d.per_log)}"
        + (
            f"\nuncertain ranges widened: {', '.join(beyond)} lie beyond their stated ranges (REPORT flags)"
            if beyond
            else ""
        )
    )
    cfg.save(path, header=head)
    return cfg


def write_html_report(out_dir: str, d: Diagnosis, config: ModelConfig, logs: Sequence[LogData]) -> list[str]:
    """Before/after PNG per log and index.html; returns the files written."""
    from .plots import plot_comparison

    os.makedirs(out_dir, exist_ok=True)
    fitted = model_config(answer_config(config, d), d.final_model)
    written = []
    imgs = []
    for k, lg in enumerate(logs):
        seg = segments(label_phases(lg.t, lg.current, d.sims_final[k], fitted.params, lg.output, lg.input_values))
        png = os.path.join(out_dir, f"{k:02d}_{os.path.splitext(lg.name)[0]}.png")
        sims = {"nominal (before)": d.sims_nominal[k]}
        if d.verdict == "explained":
            sims["calibrated base"] = d.sims_calibrated[k]
            sims[f"fitted + {' + '.join(e['effect'] for e in d.effects)} (after)"] = d.sims_final[k]
        else:
            sims["calibrated base (after)"] = d.sims_final[k]
        pl = d.per_log[k]
        title = (
            f"{lg.name} [{pl['role']}]: NRMSE before {100 * pl['nrmse_before']:.2f} %, after "
            f"{100 * pl['nrmse_after']:.2f} %"
        )
        plot_comparison(
            png,
            lg.t,
            lg.p_meas,
            sims,
            seg,
            title=title,
            residuals=list(sims)[1:],
            noise_sigma=d.noise_floor.get(lg.name),
        )
        written.append(png)
        imgs.append(os.path.basename(png))
    e = html.escape
    rows = "".join(
        f"<tr><td>{e(c.effect)}</td><td>{e(', '.join(f'{k} = {v:.4g}' for k, v in c.params.items()))}</td>"
        f"<td>{_pct(c.nrmse_fit)}</td><td>{_pct(c.nrmse_validation)}</td><td>{_num(c.dbic)}</td>"
        f"<td>{_pct(c.score)}</td></tr>"
        for c in d.ranking
    )
    wins = "".join(
        f"<tr><td>{e(w.log)}</td><td>{w.t_start:.3f}</td><td>{w.t_end:.3f}</td><td>{e(w.phase)}</td>"
        f"<td>{w.rms / 1e5:.3f}</td><td>{e(w.shape)}</td></tr>"
        for w in d.windows
    )
    flags = (
        "".join(
            f"<li>{e(f['parameter'])} at its {e(f['bound'])} ({f['value']:.4g}): {e(f['evidence'])}</li>"
            for f in d.flags
        )
        or "<li>none</li>"
    )
    cal = "".join(
        f"<tr><td>{e(k)}</td><td>{v:.5g}</td><td>{getattr(config.params, k):.5g}</td></tr>"
        for k, v in d.calibrated.items()
    )
    doc = f"""<!doctype html><html><head><meta charset="utf-8"><title>clutch-sim diagnosis</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:2em auto}}table{{border-collapse:collapse}}
td,th{{border:1px solid #bbb;padding:3px 8px;font-size:13px}}img{{max-width:100%}}</style></head><body>
<h1>Diagnosis: {e(", ".join(x["effect"] for x in d.effects) or d.verdict)}</h1><p>{e(d.explanation)}</p>
<p>NRMSE (mean over logs): nominal {_pct(d.nrmse_before)}, calibrated base {_pct(d.nrmse_calibrated)},
fitted {_pct(d.nrmse_after)}. Fit logs: {e(", ".join(d.fit_logs))}; held out: {e(", ".join(d.validation_logs) or "-")}.</p>
<h2>Ranking</h2><table><tr><th>effect</th><th>params</th><th>NRMSE fit</th><th>NRMSE validation</th>
<th>&Delta;BIC</th><th>score</th></tr>
<tr><td><i>calibrated base</i></td><td></td><td>{_pct(d.base.nrmse_fit)}</td><td>{_pct(d.base.nrmse_validation)}</td><td>0</td><td>{_pct(d.base.score)}</td></tr>
{rows}</table>
<h2>Calibrated uncertain parameters</h2><table><tr><th>parameter</th><th>calibrated</th><th>nominal</th></tr>{cal}</table>
<h2>Flags</h2><ul>{flags}</ul>
<h2>Residual windows (calibrated base model)</h2><table><tr><th>log</th><th>t start [s]</th><th>t end [s]</th><th>phase</th>
<th>RMS [bar]</th><th>shape</th></tr>{wins}</table>
<h2>Before / after</h2>{"".join(f'<p><img src="{e(i)}"></p>' for i in imgs)}
</body></html>"""
    path = os.path.join(out_dir, "index.html")
    with open(path, "w", encoding="utf-8") as fh:
        fh.write(doc)
    written.append(path)
    return written


def _pct(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{100 * v:.3f} %"


def _num(v: float | None) -> str:
    return "-" if v is None or not math.isfinite(v) else f"{v:.1f}"
