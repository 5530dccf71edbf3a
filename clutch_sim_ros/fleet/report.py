"""`clutch-sim fleet report`: a static HTML summary of RESULTS.parquet an engineer reads at a glance.

index.html + PNGs (matplotlib): named effects by rig and over the production days, NRMSE before/after,
each named effect's fitted strength over the days with a least-squares trend line, and the outliers (errors,
named effects, flagged or badly fitting sets) linked to per-set pages (sets/<key>.html + the set's REPORT.json).
"""
from __future__ import annotations

import datetime as dt
import html
import json
import os
import re
from collections import Counter
from typing import Any

import numpy as np

from .results import read_results

__all__ = ["outliers", "trend", "write_fleet_report"]

OUTLIER_NRMSE_IQR = 3.0   # a set whose NRMSE after exceeds Q3 + 3 IQR of the fleet's is an outlier


def _safe(key: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]", "_", key)


def _day(row: dict[str, Any]) -> dt.date | None:
    try:
        return dt.date.fromisoformat((row.get("date") or "").split(",")[0])
    except ValueError:
        return None


def trend(days: np.ndarray, values: np.ndarray) -> tuple[float, float, float]:
    """Least-squares line values = a + b * day: (a, b per day, Pearson r)."""
    if days.size < 3 or np.ptp(days) == 0:
        return float("nan"), float("nan"), float("nan")
    b, a = np.polyfit(days, values, 1)
    r = float(np.corrcoef(days, values)[0, 1]) if np.ptp(values) > 0 else float("nan")
    return float(a), float(b), r


def outliers(rows: list[dict[str, Any]]) -> list[tuple[dict[str, Any], str]]:
    """Sets worth a look, with the reason: error, named effect, bound flags, NRMSE after far out of the fleet's."""
    after = np.array([r["nrmse_after"] for r in rows if r.get("nrmse_after") is not None])
    limit = float("inf")
    if after.size >= 4:
        q1, q3 = np.percentile(after, [25, 75])
        limit = q3 + OUTLIER_NRMSE_IQR * (q3 - q1)
    out = []
    for r in rows:
        if r.get("verdict") == "error":
            out.append((r, f"error: {r.get('error')}"))
        elif r.get("verdict") == "effect":
            out.append((r, f"named effect {r['effect']}"))
        elif r.get("nrmse_after") is not None and r["nrmse_after"] > limit:
            out.append((r, f"NRMSE after {100 * r['nrmse_after']:.2f} % > fleet Q3 + {OUTLIER_NRMSE_IQR:g} IQR"))
        elif r.get("flags"):
            out.append((r, f"flags: {'; '.join(r['flags'])}"))
    order = {"error": 0, "named": 1, "NRMSE": 2, "flags": 3}
    return sorted(out, key=lambda x: (order[x[1].split()[0].rstrip(":")], x[0]["set_key"]))


def _bar_counts(ax, groups: list[str], rows: list[dict[str, Any]], field: str, title: str) -> None:
    labels = sorted({r.get("effect") or "error" for r in rows}, key=lambda e: (e == "none", e == "error", e))
    bottom = np.zeros(len(groups))
    for lab in labels:
        counts = np.array([sum(1 for r in rows if (r.get(field) or "?") == g and (r.get("effect") or "error") == lab)
                           for g in groups], dtype=float)
        color = {"none": "#c8d6e5", "error": "#7f7f7f"}.get(lab)
        ax.bar(range(len(groups)), counts, bottom=bottom, label=lab, color=color)
        bottom += counts
    ax.set_xticks(range(len(groups)))
    ax.set_xticklabels(groups, rotation=60 if len(groups) > 6 else 0, ha="right" if len(groups) > 6 else "center",
                       fontsize=8)
    ax.set_ylabel("sets")
    ax.set_title(title)
    ax.legend(fontsize=8)


def _figures(rows: list[dict[str, Any]], out_dir: str) -> dict[str, str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figs = {}
    rigs = sorted({r.get("rig") or "?" for r in rows})
    dates = sorted({r.get("date") or "?" for r in rows})
    fig, axes = plt.subplots(1, 2, figsize=(13, 4.2), gridspec_kw={"width_ratios": [1, 2.4]})
    _bar_counts(axes[0], rigs, rows, "rig", "verdict by rig")
    _bar_counts(axes[1], dates, rows, "date", "verdict by production day")
    fig.tight_layout()
    figs["effects"] = "effects.png"
    fig.savefig(os.path.join(out_dir, figs["effects"]), dpi=90)
    plt.close(fig)

    ok = [r for r in rows if r.get("nrmse_before") is not None]
    fig, ax = plt.subplots(figsize=(7, 3.8))
    if ok:
        vals = np.array([[r["nrmse_before"], r["nrmse_calibrated"], r["nrmse_after"]] for r in ok]) * 100
        lo, hi = max(vals.min() * 0.8, 1e-3), vals.max() * 1.25
        bins = np.geomspace(lo, hi, 30)
        for k, (lab, col) in enumerate((("nominal model", "#d62728"), ("calibrated base", "#ff7f0e"),
                                        ("diagnosed model", "#2ca02c"))):
            ax.hist(vals[:, k], bins=bins, alpha=0.55, label=f"{lab} (median {np.median(vals[:, k]):.2f} %)", color=col)
        ax.set_xscale("log")
    ax.set_xlabel("NRMSE per set [%]")
    ax.set_ylabel("sets")
    ax.set_title("model error before / after diagnosis")
    ax.legend(fontsize=8)
    fig.tight_layout()
    figs["nrmse"] = "nrmse.png"
    fig.savefig(os.path.join(out_dir, figs["nrmse"]), dpi=90)
    plt.close(fig)

    day0 = min((d for d in (_day(r) for r in rows) if d), default=None)
    named = sorted({r["effect"] for r in rows if r.get("verdict") == "effect" and r.get("strength") is not None})
    trends = {}
    for eff in named:
        sel = [r for r in rows if r.get("effect") == eff and r.get("strength") is not None and _day(r)]
        d = np.array([(_day(r) - day0).days for r in sel], dtype=float)
        v = np.array([r["strength"] for r in sel])
        e = np.array([r["strength_stderr"] if r.get("strength_stderr") is not None else 0.0 for r in sel])
        a, b, rr = trend(d, v)
        fig, ax = plt.subplots(figsize=(7, 3.8))
        for rig in sorted({r.get("rig") or "?" for r in sel}):
            m = np.array([(r.get("rig") or "?") == rig for r in sel])
            ax.errorbar(d[m], v[m], yerr=e[m], fmt="o", ms=4, capsize=2, label=rig)
        if np.isfinite(b):
            xx = np.array([d.min(), d.max()])
            ax.plot(xx, a + b * xx, "k--", label=f"trend {b:+.3g} {sel[0]['strength_param']} per day (r = {rr:.2f})")
        ax.set_xlabel(f"days since {day0.isoformat()}")
        ax.set_ylabel(f"fitted {sel[0]['strength_param']}")
        ax.set_title(f"{eff}: fitted strength over production days")
        ax.legend(fontsize=8)
        fig.tight_layout()
        name = f"drift_{_safe(eff)}.png"
        fig.savefig(os.path.join(out_dir, name), dpi=90)
        plt.close(fig)
        figs[f"drift:{eff}"] = name
        trends[eff] = {"n": len(sel), "slope_per_day": b, "r": rr, "param": sel[0]["strength_param"]}
    figs["_trends"] = json.dumps(trends)
    return figs


def _set_page(row: dict[str, Any], sets_dir: str) -> str:
    """sets/<key>.html (+ <key>.json: the set's full diagnosis report); returns the html file name."""
    name = _safe(row["set_key"])
    rep = json.loads(row["report_json"]) if row.get("report_json") else None
    if rep is not None:
        with open(os.path.join(sets_dir, f"{name}.json"), "w", encoding="utf-8") as fh:
            json.dump(rep, fh, indent=1)
    e = html.escape
    items = "".join(f"<tr><th>{e(k)}</th><td>{e(str(row.get(k)))}</td></tr>" for k in (
        "set_key", "unit", "rig", "date", "tests", "verdict", "effect", "effect_params", "effect_params_stderr",
        "nrmse_before", "nrmse_calibrated", "nrmse_after", "noise_nrmse", "gain", "delta_bic", "flags", "runtime_s",
        "worker", "preset", "error"))
    logs = "".join(f"<li>{e(p)}</li>" for p in row.get("paths") or [])
    ranking = ""
    if rep is not None:
        ranking = "<h2>candidates</h2><table><tr><th>effect</th><th>NRMSE fit</th><th>NRMSE held out</th><th>dBIC</th>" \
                  "<th>parameters</th></tr>" + "".join(
                      f"<tr><td>{e(c['effect'])}</td><td>{_pct(c.get('nrmse_fit'))}</td>"
                      f"<td>{_pct(c.get('nrmse_validation'))}</td><td>{_num(c.get('delta_bic'))}</td>"
                      f"<td>{e(json.dumps(c.get('params')))}</td></tr>" for c in rep.get("ranking", []))
        ranking += f"</table><p><a href=\"{e(name)}.json\">full diagnosis report (JSON)</a></p>"
    page = (f"<!doctype html><html><head><meta charset=\"utf-8\"><title>{e(row['set_key'])}</title>{_STYLE}</head>"
            f"<body><p><a href=\"../index.html\">fleet summary</a></p><h1>set {e(row['set_key'])}</h1>"
            f"<p>{e(row.get('explanation') or row.get('error') or '')}</p><table>{items}</table>"
            f"<h2>logs</h2><ul>{logs}</ul>{ranking}</body></html>")
    with open(os.path.join(sets_dir, f"{name}.html"), "w", encoding="utf-8") as fh:
        fh.write(page)
    return f"{name}.html"


def _pct(v: float | None) -> str:
    return "-" if v is None else f"{100 * v:.2f} %"


def _num(v: float | None) -> str:
    return "-" if v is None else f"{v:.3g}"


_STYLE = ("<style>body{font-family:sans-serif;margin:1.5em;max-width:1300px}table{border-collapse:collapse;"
          "font-size:13px}td,th{border:1px solid #ccc;padding:3px 7px;text-align:left}img{max-width:100%}"
          ".cards span{display:inline-block;margin:0 1.5em 0.5em 0;font-size:18px}</style>")


def write_fleet_report(results_path: str, out_dir: str) -> list[str]:
    """Write out_dir/index.html, its PNGs and sets/<key>.html|json; returns the files written."""
    rows = read_results(results_path)
    os.makedirs(os.path.join(out_dir, "sets"), exist_ok=True)
    figs = _figures(rows, out_dir)
    trends = json.loads(figs.pop("_trends"))
    e = html.escape
    verdicts = Counter(r.get("verdict") for r in rows)
    effects = Counter(r.get("effect") for r in rows if r.get("verdict") == "effect")
    runtime = [r["runtime_s"] for r in rows if r.get("runtime_s")]
    cards = (f"<span><b>{len(rows)}</b> sets</span><span><b>{verdicts.get('effect', 0)}</b> with a named effect</span>"
             f"<span><b>{verdicts.get('none', 0)}</b> explained by the calibrated model</span>"
             f"<span><b>{verdicts.get('error', 0)}</b> errors</span>"
             f"<span>median {np.median(runtime) if runtime else 0:.1f} s per set</span>")
    eff_list = ", ".join(f"{e(k)} {v}" for k, v in effects.most_common()) or "none"
    trend_rows = "".join(
        f"<tr><td>{e(k)}</td><td>{t['n']}</td><td>{e(t['param'])}</td><td>{_num(t['slope_per_day'])}</td>"
        f"<td>{_num(t['r'])}</td></tr>" for k, t in trends.items())
    drift_imgs = "".join(f'<img src="{e(v)}" alt="{e(k)}">' for k, v in figs.items() if k.startswith("drift:"))
    files = [os.path.join(out_dir, v) for v in figs.values()]
    out_rows = []
    for r, why in outliers(rows):
        page = _set_page(r, os.path.join(out_dir, "sets"))
        files.append(os.path.join(out_dir, "sets", page))
        out_rows.append(f"<tr><td><a href=\"sets/{e(page)}\">{e(r['set_key'])}</a></td><td>{e(r.get('rig') or '')}</td>"
                        f"<td>{e(r.get('date') or '')}</td><td>{e(why)}</td><td>{_pct(r.get('nrmse_after'))}</td></tr>")
    page = (f"<!doctype html><html><head><meta charset=\"utf-8\"><title>fleet diagnosis</title>{_STYLE}</head><body>"
            f"<h1>Fleet diagnosis: {e(os.path.basename(results_path))}</h1><div class=\"cards\">{cards}</div>"
            f"<p>named effects: {eff_list}</p>"
            f"<h2>Named effects by rig and over the production days</h2><img src=\"{figs['effects']}\" alt=\"effects\">"
            f"<h2>Fitted strength over time</h2><table><tr><th>effect</th><th>sets</th><th>parameter</th>"
            f"<th>trend per day</th><th>r (day vs strength)</th></tr>{trend_rows}</table>{drift_imgs}"
            f"<h2>NRMSE before / after</h2><img src=\"{figs['nrmse']}\" alt=\"nrmse\">"
            f"<h2>Outliers ({len(out_rows)})</h2><table><tr><th>set</th><th>rig</th><th>date</th><th>why</th>"
            f"<th>NRMSE after</th></tr>{''.join(out_rows)}</table></body></html>")
    index = os.path.join(out_dir, "index.html")
    with open(index, "w", encoding="utf-8") as fh:
        fh.write(page)
    return [index] + files
