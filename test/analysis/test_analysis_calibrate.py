from types import SimpleNamespace

import numpy as np
import pytest

from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model
from clutch_sim_ros.analysis.calibrate import (FitParam, FitProblem, bound_flags, calibrate, effect_fit_params,
                                                uncertain_fit_params)
from clutch_sim_ros.analysis.dataset import load_logs
from clutch_sim_ros.analysis.metrics import noise_floor
from clutch_sim_ros.core.params import load_config

from .helpers_analysis import make_logs, perturbed

TRUE = {"k_a": 0.8, "F_0": 0.25, "C_d": 0.7, "c_v": 0.5, "V_dead": 0.3, "k_pack": 0.6}


def test_batch_simulation_matches_plant_simulate(tmp_path):
    from clutch_sim_ros.core.plant import Plant

    cfg = load_config()
    paths = make_logs(cfg, str(tmp_path), noise_Pa=0.0)
    logs = load_logs(paths, 1e6)
    sim = BatchSimulator(cfg, logs)
    out = sim.run([Model({}, {}), Model({"F_0": 1.7}, {})])
    for k, lg in enumerate(logs):
        ref = Plant(cfg).simulate(lg.inputs()).p_clutch
        assert np.max(np.abs(out[0][k] - ref)) < 1e-6
        assert np.max(np.abs(out[1][k] - ref)) > 1e3  # the override acts


def test_calibration_recovers_perturbed_uncertain_parameters(tmp_path):
    cfg = load_config()
    truth = perturbed(cfg, TRUE)
    paths = make_logs(truth, str(tmp_path), noise_Pa=1500.0, seed=4)
    logs = load_logs(paths, cfg.params.p_s_nominal)
    sim = BatchSimulator(cfg, logs)
    params = uncertain_fit_params(cfg)
    nominal = Model({p.name: getattr(cfg.params, p.name) for p in params}, {})
    start_cost = sum(x ** 2 for x in calibrate(sim, params, nominal, [0, 1, 2], max_nfev=1).nrmse)
    res = calibrate(sim, params, nominal, [0, 1, 2], max_nfev=30)
    # fitted to the noise floor ...
    for lg, e in zip(logs, res.nrmse):
        assert e < 1.25 * noise_floor(lg.p_meas) / lg.span
    assert res.cost < 0.2 * start_cost
    # ... with the identifiable parameters back where the rig has them (fraction of their range)
    for name in ("k_a", "F_0", "k_pack"):
        r = cfg.uncertain[name]
        err = abs(res.values[name] - getattr(truth.params, name)) / (r.max - r.min)
        assert err < 0.15, (name, res.values[name], getattr(truth.params, name))
    assert not [f for f in bound_flags(res) if f["parameter"] in ("k_a", "F_0")]


def test_fit_param_scales_round_trip():
    for sc, lo in (("lin", 0.0), ("sq", 0.0), ("log", 1e-16)):
        p = FitParam("x", lo, lo, 1e-12 if sc == "log" else 2.0, scale=sc)
        for z in (0.0, 0.3, 1.0):
            assert p.to_unit(p.from_unit(z)) == pytest.approx(z, abs=1e-9)


def test_fd_differences_drop_sample_crossings_of_sharp_edges_but_keep_smooth_changes():
    n = 400
    prob = FitProblem(SimpleNamespace(logs=[SimpleNamespace(n=n)]), [], Model({}, {}), [0])
    change = np.zeros(n)                                     # per sample, in units of the log's range
    change[50:150] = 0.03 * np.sin(np.linspace(0, np.pi, 100))  # a smooth shift of a fast rise: kept
    change[200] = 0.2                                        # the fill-end jump crossed one sample instant
    change[260:262] = -0.15                                  # ... or two
    change[300:306] = 0.12                                   # an edge moved by six samples: a secant, kept
    out = prob._drop_edge_crossings(change / np.sqrt(n)) * np.sqrt(n)
    assert np.allclose(out[50:150], change[50:150])
    assert out[200] == 0.0 and not np.any(out[260:262])
    assert np.allclose(out[300:306], change[300:306])


def test_dead_time_fit_leaves_the_delay_absorbing_base_calibration(tmp_path):
    # sharp fill edges + a dead time the base calibration has absorbed into the fill timing (seed 2
    # case_022): the joint fit must reach the noise, not stall where the point-sampled edges lock it
    cfg = load_config()
    truth = perturbed(cfg, {"k_a": 0.35, "F_0": 0.2, "C_d": 0.9, "c_v": 0.6, "V_dead": 0.25, "k_pack": 0.3})
    truth = truth.with_effects({"dead_time": {"delay_s": 0.0045}})
    logs = load_logs(make_logs(truth, str(tmp_path), noise_Pa=1000.0, seed=3), cfg.params.p_s_nominal)
    sim = BatchSimulator(cfg, logs)
    unc = uncertain_fit_params(cfg)
    base = calibrate(sim, unc, Model({p.name: getattr(cfg.params, p.name) for p in unc}, {}), [0, 1, 2], max_nfev=30)
    fps = effect_fit_params("dead_time")
    start = Model(dict(base.model.params), {"dead_time": {"delay_s": 0.008}})
    res = calibrate(sim, fps + unc, start, [0, 1, 2], z0=np.array([fps[0].to_unit(0.008)] + list(base.z)),
                    max_nfev=17)
    assert res.mean_nrmse < 0.4 * base.mean_nrmse
    assert res.mean_nrmse < 0.005
    assert res.values["dead_time.delay_s"] == pytest.approx(0.0045, abs=0.0005)


def test_fits_side_by_side_give_the_results_of_fits_one_after_the_other(tmp_path):
    """map_fits runs independent fits on threads (one numba thread each): the same results in item order as a
    plain loop, the same simulation count, a map inside a worker runs there, and a failing fit raises."""
    import numba

    from clutch_sim_ros.analysis.batchsim import map_fits

    cfg = load_config()
    logs = load_logs(make_logs(perturbed(cfg, TRUE), str(tmp_path), noise_Pa=500.0, seed=2), 1e6)
    unc = uncertain_fit_params(cfg)
    nominal = Model({p.name: getattr(cfg.params, p.name) for p in unc}, {})
    starts = [np.full(len(unc), v) for v in (0.2, 0.5, 0.8)]
    counts, results = [], []
    for jobs in (1, 2):
        sim = BatchSimulator(cfg, logs)
        sim.run([nominal])  # (a parallel launch first: numba's threading layer is known after it)
        results.append(map_fits(lambda z0: calibrate(sim, unc, nominal, [0, 1], z0=z0, max_nfev=6), starts, jobs))
        counts.append(sim.n_sims)
    assert counts[0] == counts[1]
    for a, b in zip(*results):
        np.testing.assert_array_equal(a.z, b.z)
        assert a.cost == b.cost
    assert len({r.cost for r in results[0]}) == 3  # (three fits, not one thrice)

    def inner(x):  # in a worker: one numba thread, and a nested map runs in that worker
        return numba.get_num_threads(), map_fits(lambda y: y * x, [1, 2], 2)

    assert map_fits(inner, [3, 4], 2) == [(1, [3, 6]), (1, [4, 8])]
    with pytest.raises(ZeroDivisionError):
        map_fits(lambda x: 1 // x, [1, 0], 2)
