#!/usr/bin/env python3
"""Record the wet clutch's outputs on the standard profiles BEFORE the plant-protocol port (issue 12).

Run once on commit 41ab96e (the last commit with the monolithic core/kernel.py); the file it writes,
preport_valve_clutch.npz, is the regression reference of test/core/test_core_port_regression.py: the
ported plant must reproduce every trace within 1 Pa (pressures) on the same profiles and effects.
"""
from __future__ import annotations

import os
import sys

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.dirname(os.path.dirname(HERE)))

from clutch_sim_ros.core.params import load_config  # noqa: E402
from clutch_sim_ros.core.plant import Inputs, Plant  # noqa: E402
from clutch_sim_ros.core.profiles import make_profile  # noqa: E402
from clutch_sim_ros.core.effects import get_effect, effect_ids  # noqa: E402

SUPPLY = 1.0e6


def main() -> None:
    cfg = load_config()
    out: dict[str, np.ndarray] = {}
    for prof in ("step", "staircase", "shift"):
        t, cur = make_profile(prof)
        inp = Inputs.make(t, cur, SUPPLY)
        res = Plant(cfg).simulate(inp)
        out[f"{prof}/t"] = t
        out[f"{prof}/current_cmd"] = cur
        for name in ("p_clutch", "p_reduced", "x_spool", "x_piston", "q_valve", "current", "v_spool", "p_supply"):
            out[f"{prof}/none/{name}"] = getattr(res, name)
        for eid in effect_ids():
            vals = dict(get_effect(eid).typical)
            res = Plant(cfg, effects={eid: vals}).simulate(inp)
            out[f"{prof}/{eid}/p_clutch"] = res.p_clutch
            out[f"{prof}/{eid}/x_spool"] = res.x_spool
    # a stepper trace: 1 kHz steps of the shift profile, as the nodes call it
    t, cur = make_profile("shift")
    stp = Plant(cfg).stepper(float(cur[0]), SUPPLY)
    p = np.empty(t.size)
    p[0] = stp.p_clutch
    for k in range(1, t.size):
        stp.step(float(cur[k]), SUPPLY, float(t[k] - t[k - 1]))
        p[k] = stp.p_clutch
    out["stepper/shift/p_clutch"] = p
    np.savez_compressed(os.path.join(HERE, "preport_valve_clutch.npz"), **out)
    print(f"wrote {len(out)} arrays")


if __name__ == "__main__":
    main()
