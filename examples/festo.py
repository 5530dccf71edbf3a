"""Worked example 2: the Festo hydraulic training bench, valve current staircase -> hydraulic motor speed.

Data: examples/data/festo-bench/MotorRotation.csv (MIT, see SOURCE.md there): 50 Hz, columns time [s],
valve current command (0..7, unit not stated: "command unit"), motor speed signal (unit not stated).
The command is a staircase 0,1,...,7 up and back down, 15 plateaus of ~20 s.

Base model: a static gain from current to speed plus the sensor's zero offset,  speed = K * i + y0.

Protocol (documented in docs/byom.md): the whole record is simulated free from t = 0; plateaus are
numbered 0..14 in time order; the EVEN plateaus (levels 0,2,4,6 up and 6,4,2,0 down) are fitted, the ODD
ones (levels 1,3,5,7 up and 5,3,1 down) are held out. Both directions are in the fit part — without that a
direction-dependent (hysteresis) parameter could not be identified — and every validation level is one
the fit never saw.

Run:  python examples/festo.py [--json REPORT.json]
"""
from __future__ import annotations

import argparse
import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(HERE))  # run from a checkout without installing

from clutch_sim_ros.byom import BaseModel, Dataset, Param, diagnose, plot_report  # noqa: E402
from clutch_sim_ros.errors import CodecError  # noqa: E402

DATA = os.path.join(HERE, "data", "festo-bench", "MotorRotation.csv")


def load(path: str = DATA) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """time [s], current command, speed signal (no header, three numeric columns)."""
    try:
        d = np.loadtxt(path, delimiter=",", ndmin=2)
    except (OSError, ValueError) as exc:
        raise CodecError(f"{path}: cannot read ({exc})") from None
    if d.shape[1] != 3 or d.shape[0] < 100:
        raise CodecError(f"{path}: expected >= 100 rows of time,current,speed; got shape {d.shape}")
    return d[:, 0], d[:, 1], d[:, 2]


def plateau_index(current: np.ndarray) -> np.ndarray:
    """Plateau number of every sample: counts the changes of the rounded command level (the ramps
    between levels take 3-4 samples and belong to the plateau they round to)."""
    level = np.round(current)
    return np.r_[0, np.cumsum(np.diff(level) != 0)]


def static_gain(params: dict, t: np.ndarray, u: np.ndarray) -> np.ndarray:
    return params["K"] * u + params["offset"]


def base_model() -> BaseModel:
    return BaseModel(
        "static_gain",
        [Param("K", 0.5, 0.0, 5.0, "speed/command", "static current -> speed gain"),
         Param("offset", 0.0, -0.5, 0.5, "speed unit", "zero offset of the speed signal")],
        simulate=static_gain, inputs=("valve_current",), output_name="motor_speed",
        doc="static gain current -> motor speed with a sensor zero offset")


def dataset(t: np.ndarray, i: np.ndarray, w: np.ndarray) -> Dataset:
    plateau = plateau_index(i)
    return Dataset(t=t, u=i, y=w, fit=plateau % 2 == 0, validate=plateau % 2 == 1, name="MotorRotation.csv",
                   time_unit="s", input_name="valve_current", output_name="motor_speed",
                   output_unit="speed unit",
                   protocol=f"{plateau.max() + 1} plateaus; fit on the even ones (levels 0,2,4,6 up and down), "
                            "validate on the odd ones (levels 1,3,5,7); free run from t=0; RMSE in the raw signal unit")


def run(json_path: str | None = None, progress: bool = False, max_effects: int = 3):
    t, i, w = load()
    report = diagnose(base_model(), dataset(t, i, w), max_effects=max_effects, progress=progress)
    if json_path:
        report.write_json(json_path)
    return report


def _data() -> Dataset:
    return dataset(*load())


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", help="write the JSON report here")
    ap.add_argument("--plot", help="write a PNG: measured vs base vs diagnosed model, validation shaded")
    ap.add_argument("--max-effects", type=int, default=3, help="effects adopted at most (greedy stages)")
    args = ap.parse_args(argv)
    report = run(args.json, progress=True, max_effects=args.max_effects)
    print(report.table())
    if args.plot:
        plot_report(report, _data(), args.plot)
        print(f"plot -> {args.plot}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
