"""core.batch.simulate_batch: the parallel kernel gives exactly what Plant.simulate gives per job."""
from __future__ import annotations

import numpy as np
import pytest

from clutch_sim_ros.plants.valve_clutch import kernel as K
from clutch_sim_ros.core.batch import simulate_batch
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.plants.valve_clutch import PARAM_INDEX
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import shift_profile, step_profile
from clutch_sim_ros.errors import SimulationError


@pytest.fixture(scope="module")
def cfg():
    return load_config()


@pytest.fixture(scope="module")
def logs():
    t1, i1 = step_profile(duration=0.4, t_off=0.3)
    t2, i2 = shift_profile(duration=0.5)
    return [Inputs.make(t1, i1, 1e6), Inputs.make(t2, i2, 8e5)]


def test_batch_matches_plant_simulate(cfg, logs):
    rng = np.random.default_rng(7)
    sets = [cfg, cfg.params]
    P = cfg.params.to_array()
    for name, r in cfg.uncertain.items():
        P[PARAM_INDEX[name]] = rng.uniform(r.min, r.max)
    sets.append(P)
    res = simulate_batch(sets, logs, threads=2)
    assert res.jobs == [(a, b) for a in range(3) for b in range(2)]
    assert res.ok.all() and np.isnan(res.fail_time).all()
    plants = [Plant(cfg), Plant(cfg), Plant(cfg.with_params(**{n: P[PARAM_INDEX[n]] for n in cfg.uncertain}))]
    for j, (a, b) in enumerate(res.jobs):
        ref = plants[a].simulate(logs[b])
        np.testing.assert_allclose(res.p_clutch[j], ref.p_clutch, rtol=1e-10, atol=1e-6)
        np.testing.assert_allclose(res.x_spool[j], ref.x_spool, rtol=1e-10, atol=1e-15)
        assert res.p_clutch[j].shape == logs[b].t.shape
    np.testing.assert_array_equal(res.get(2, 1), res.p_clutch[5])
    # the random set differs from nominal
    assert np.max(np.abs(res.get(2, 0) - res.get(0, 0))) > 1e3


def test_batch_explicit_jobs_and_2d_array(cfg, logs):
    Pb = np.tile(cfg.params.to_array(), (2, 1))
    Pb[1, PARAM_INDEX["F_0"]] *= 1.05
    res = simulate_batch(Pb, logs, jobs=[(1, 0), (0, 0)], threads=1)
    assert res.jobs == [(1, 0), (0, 0)]
    assert res.p_clutch[0][-150] < res.p_clutch[1][-150]  # more preload -> lower pressure while on
    with pytest.raises(KeyError):
        res.get(1, 1)


def test_batch_failure_names_job_and_time(cfg, logs):
    bad = cfg.params.to_array()
    bad[K.BETA] = -1.6e9
    with pytest.raises(SimulationError, match=r"batch job 1 \(parameter set 1, log 0\) failed at t = 0\.\d{4} s"):
        simulate_batch([cfg.params, bad], logs[:1])
    res = simulate_batch([cfg.params, bad], logs[:1], raise_on_failure=False)
    assert list(res.ok) == [True, False]
    assert np.isfinite(res.fail_time[1]) and np.all(np.isfinite(res.p_clutch[1]))


def test_batch_rejects_bad_parameter_vectors(logs):
    with pytest.raises(ValueError, match="parameter set 0: expected"):
        simulate_batch([np.zeros(3)], logs)
    with pytest.raises(ValueError, match="out of range"):
        simulate_batch([load_config().params], logs, jobs=[(0, 5)])
