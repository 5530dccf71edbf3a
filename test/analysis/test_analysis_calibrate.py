import numpy as np
import pytest

from clutch_sim_ros.analysis.batchsim import BatchSimulator, Model
from clutch_sim_ros.analysis.calibrate import FitParam, bound_flags, calibrate, uncertain_fit_params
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
        p = FitParam("x", lo, 1e-12 if sc == "log" else 2.0, scale=sc)
        for z in (0.0, 0.3, 1.0):
            assert p.unit_coord(p.value(z)) == pytest.approx(z, abs=1e-9)
