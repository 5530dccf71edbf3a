"""Worked example 1: the hydraulic-actuator benchmark (valve opening u -> oil pressure p).

Data: examples/data/hydraulic-actuator/actuator.csv (Sjöberg et al.; see SOURCE.md there). No sample
period is given, so time is in samples. Protocol (the usual one for this benchmark): fit on samples
1-512, validate on 513-1024, FREE-RUN simulation of the whole record from sample 1, RMSE in the data's
raw (scaled) units.

Base model (physically motivated, deliberately simple): the valve meters a flow proportional to its
opening, the actuator chamber integrates it against a leak, i.e. a first-order valve -> pressure
response with static gain K, time constant tau and a transport delay d:

    tau * dp/dt + p = K * u(t - d)

Run:  python examples/actuator.py [--json REPORT.json]
"""
from __future__ import annotations

import argparse
import math
import os
import sys

import numpy as np
from scipy.signal import lfilter, lfilter_zi

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # run from a checkout without installing

from clutch_sim_ros.byom import BaseModel, Dataset, Param, catalogue, diagnose, plot_report, predict, rmse  # noqa: E402
from clutch_sim_ros.errors import CodecError  # noqa: E402

DATA = os.path.join(HERE, "data", "hydraulic-actuator", "actuator.csv")
N_FIT = 512


def load(path: str = DATA) -> tuple[np.ndarray, np.ndarray]:
    """u, p columns of actuator.csv (header u,p,x; x is undocumented and ignored)."""
    try:
        d = np.genfromtxt(path, delimiter=",", names=True, invalid_raise=True)
    except (OSError, ValueError) as exc:
        raise CodecError(f"{path}: cannot read ({exc})") from None
    if d.dtype.names is None or not {"u", "p"} <= set(d.dtype.names):
        raise CodecError(f"{path}: line 1: need columns u,p")
    u, p = np.asarray(d["u"], float), np.asarray(d["p"], float)
    if u.size != 1024 or not (np.all(np.isfinite(u)) and np.all(np.isfinite(p))):
        raise CodecError(f"{path}: expected 1024 finite rows, got {u.size}")
    return u, p


def simulate_first_order(params: dict, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """tau p' + p = K u(t - d), exact for a piecewise-linear input between samples, at rest initially."""
    shifted = np.interp(t - params["delay"], t, u, left=u[0])
    a = math.exp(-1.0 / params["tau"])
    b, den = np.array([params["K"] * (1 - a)]), np.array([1.0, -a])
    return lfilter(b, den, shifted, zi=lfilter_zi(b, den) * shifted[0] * params["K"])[0]


def base_model() -> BaseModel:
    return BaseModel(
        "valve_first_order",
        [Param("K", -1.0, -20.0, 20.0, "p/u", "static valve-opening -> pressure gain"),
         Param("tau", 2.0, 0.05, 200.0, "sample", "chamber time constant (compliance x leak resistance)",
               log_scale=True),
         Param("delay", 0.0, 0.0, 10.0, "sample", "transport delay valve -> pressure")],
        simulate=simulate_first_order, inputs=("valve_opening",), output_name="pressure",
        doc="first-order valve -> pressure with gain, time constant and input delay")


def dataset(u: np.ndarray, p: np.ndarray) -> Dataset:
    n = u.size
    k = np.arange(n)
    return Dataset(t=k.astype(float), u=u, y=p, fit=k < N_FIT, validate=k >= N_FIT, name="actuator.csv",
                   time_unit="sample", input_name="valve_opening", output_name="pressure",
                   output_unit="(scaled)",
                   protocol="fit samples 1-512, validate 513-1024, free-run simulation from sample 1, RMSE raw units")


def arx_free_run(u: np.ndarray, y: np.ndarray, na: int = 3, nb: int = 2, nk: int = 1, n_fit: int = N_FIT) -> np.ndarray:
    """Least-squares ARX(na, nb, nk) on the fit part, then simulated free (its own past outputs, zero
    initial state) over the whole record:  y(k) = -a1 y(k-1) - ... - a_na y(k-na) + b1 u(k-nk) + ..."""

    def regressor(yy: np.ndarray, k: int) -> np.ndarray:
        return np.r_[[-yy[k - i] for i in range(1, na + 1)], [u[k - nk - j] for j in range(nb)]]

    m = max(na, nb + nk - 1)
    phi = np.array([regressor(y, k) for k in range(m, n_fit)])
    theta = np.linalg.lstsq(phi, y[m:n_fit], rcond=None)[0]
    ys = np.zeros_like(y)
    for k in range(m, y.size):
        ys[k] = regressor(ys, k) @ theta
    return ys


def baselines(u: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """Validation RMSE of simple black-box baselines computed in the same run and protocol."""
    val = slice(N_FIT, None)
    return {"training-mean predictor": rmse(p[val], np.full(p.size - N_FIT, p[:N_FIT].mean())),
            "ARX(3,2,1) least squares, free run": rmse(p[val], arx_free_run(u, p)[val])}


def rgp_window_rmse(report, u: np.ndarray, p: np.ndarray) -> float:
    """The diagnosed model scored the way the RGP benchmark code (zhenwendai/RGP, autoreg/benchmark) scores
    this split: free run on the validation input ALONE (started at rest at sample 513, not carried over from
    the fit part), RMSE in raw units over samples 533-1024 (it drops win_in + win_out = 20 samples)."""
    ds = dataset(u, p)
    effects = catalogue(ds.scale, report.effects)
    values = [{k: v["value"] for k, v in report.fitted_params[e.id].items()} for e in effects]
    t = np.arange(u.size - N_FIT, dtype=float)
    y = predict(base_model(), effects, report.fitted_params["base"], values, t, u[N_FIT:])
    return rmse(p[N_FIT + 20:], y[20:])


def run(json_path: str | None = None, progress: bool = False, max_effects: int = 2):
    u, p = load()
    report = diagnose(base_model(), dataset(u, p), baselines=baselines(u, p), max_effects=max_effects,
                      progress=progress)
    key = "diagnosed model, RGP-code window (free run from 513, RMSE on 533-1024)"
    report.baselines[key] = rgp_window_rmse(report, u, p)
    report.notes.append("published GP / recurrent state-space figures on this split (reported ~0.4-0.8) are NOT "
                        "verified here: the benchmark code's protocol (raw units, free run on the validation input, "
                        "first 20 validation samples dropped) was checked, the papers' tables were not; docs/byom.md")
    if json_path:
        report.write_json(json_path)
    return report


def _data() -> Dataset:
    return dataset(*load())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the JSON report here")
    ap.add_argument("--plot", help="write a PNG: measured vs base vs diagnosed model, validation shaded")
    ap.add_argument("--max-effects", type=int, default=2, help="effects adopted at most (greedy stages)")
    args = ap.parse_args(argv)
    report = run(args.json, progress=True, max_effects=args.max_effects)
    print(report.table())
    if args.plot:
        plot_report(report, _data(), args.plot)
        print(f"plot -> {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
