import numpy as np

from clutch_sim_ros.analysis.phases import PHASES, label_phases, segments
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import step_profile


def test_phases_of_a_simulated_630mA_step_follow_the_clutch_stages():
    cfg = load_config()
    t, i = step_profile(duration=1.6, t_on=0.1, t_off=0.8)
    res = Plant(cfg).simulate(Inputs.make(t, i, 1.0e6))
    lab = label_phases(t, i, res.p_clutch, cfg.params)
    segs = [(n, t[a], t[b - 1]) for n, a, b in segments(lab) if b - a >= 5]
    order = []
    for n, _, _ in segs:
        if not order or order[-1] != n:
            order.append(n)
    assert order == ["rest", "fill", "stroke", "engagement", "hold", "release", "rest"]
    start = {n: a for n, a, _ in reversed(segs)}
    assert abs(start["fill"] - 0.1) < 0.005          # fill starts with the command
    assert 0.13 < start["stroke"] < 0.2              # after ~50 ms of filling (plant reference §5c)
    assert abs(start["release"] - 0.8) < 0.01
    # the stage thresholds hold: stroke only between p_pre and p_con, hold at high pressure
    p = res.p_clutch
    assert np.all(p[lab == PHASES.index("stroke")] > cfg.params.p_pre - 2e3)
    assert np.all(p[lab == PHASES.index("hold")] > cfg.params.p_con)
    assert np.all(p[lab == PHASES.index("fill")] < cfg.params.p_pre)
