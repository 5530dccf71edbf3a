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

from clutch_sim_ros.byom import BaseModel, Dataset, Param, diagnose, rmse  # noqa: E402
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
    """Least-squares ARX(na, nb, nk) on the fit part, then simulated free (own past outputs) over all."""
    m = max(na, nb + nk - 1)
    rows = [np.r_[-y[k - 1::-1][:na] if k - na >= 0 else np.zeros(na), u[k - nk::-1][:nb]] for k in range(m, n_fit)]
    phi = np.array([np.r_[[-y[k - i] for i in range(1, na + 1)], [u[k - nk - j] for j in range(nb)]]
                    for k in range(m, n_fit)])
    del rows
    theta = np.linalg.lstsq(phi, y[m:n_fit], rcond=None)[0]
    ys = np.zeros_like(y)
    for k in range(m, y.size):
        ys[k] = np.r_[[-ys[k - i] for i in range(1, na + 1)], [u[k - nk - j] for j in range(nb)]] @ theta
    return ys


def baselines(u: np.ndarray, p: np.ndarray) -> dict[str, float]:
    """Validation RMSE of simple black-box baselines computed in the same run and protocol."""
    val = slice(N_FIT, None)
    return {"training-mean predictor": rmse(p[val], np.full(p.size - N_FIT, p[:N_FIT].mean())),
            "ARX(3,2,1) least squares, free run": rmse(p[val], arx_free_run(u, p)[val])}


def run(json_path: str | None = None, progress: bool = False, max_effects: int = 2):
    u, p = load()
    report = diagnose(base_model(), dataset(u, p), baselines=baselines(u, p), max_effects=max_effects, progress=progress)
    report.notes.append("published black-box results on this split are NOT verified here (source and "
                        "normalisation not checked); see docs/byom.md")
    if json_path:
        report.write_json(json_path)
    return report


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the JSON report here")
    ap.add_argument("--max-effects", type=int, default=2, help="effects adopted at most (greedy stages)")
    args = ap.parse_args(argv)
    report = run(args.json, progress=True, max_effects=args.max_effects)
    print(report.table())
    return 0


if __name__ == "__main__":
    sys.exit(main())
