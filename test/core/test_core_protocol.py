"""The plant protocol is open: a toy third plant, declared in a few lines here, registers and runs through
simulate (CLI too), the stepper, the batch path and compare, with effects addressed by name."""
from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from clutch_sim_ros.core import integrator as I
from clutch_sim_ros.core.params import config_from_dict
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.core.protocol import HookSpec, ParamSpec, PlantKernel, PlantModel, Signal, StateSpec
from clutch_sim_ros.core.registry import get_plant, register_plant
from clutch_sim_ros.errors import ConfigError

S = I.SIGS


# a first-order hydraulic capacitor filled through a valve: C dp/dt = K u - G_leak p   (one state)
@njit(S["derive"], cache=False, _nrt=False)
def _derive(P, aug, D):
    D[0] = 1.0 / P[0]


@njit(S["rhs"], cache=False, _nrt=False)
def _rhs(P, D, aug, t, y, u, f, J, want_jac, ws):
    f[0] = (P[1] * u[0] - (P[2] + aug[0]) * y[0]) * D[0]
    if want_jac:
        J[0, 0] = -(P[2] + aug[0]) * D[0]


@njit(S["outputs"], cache=False, _nrt=False)
def _outputs(P, D, aug, t, y, u, out, k, ws):
    out[0, k] = y[0]


@njit(S["scales"], cache=False, _nrt=False)
def _scales(P, D, aug, y, isc, ws):
    isc[0] = 1.0


@njit(S["active"], cache=False, _nrt=False)
def _active(P, aug, act):
    act[0] = 0
    return 1


@njit(S["rest"], cache=False, _nrt=False)
def _rest(P, D, aug, u, y, ws):
    y[0] = 0.0


@njit(S["check"], cache=False, _nrt=False)
def _check(P, D, aug, y):
    return I.OK if math.isfinite(y[0]) else I.ERR_NONFINITE


class Capacitor(PlantModel):
    id = "toy_capacitor"
    title = "hydraulic capacitor behind a valve (test plant)"
    params = (ParamSpec("C", 1e-10, "m^3/Pa", "compliance"), ParamSpec("K", 1e-4, "m^3/(s A)", "valve gain"),
              ParamSpec("G", 1e-10, "m^3/(s Pa)", "orifice to tank", range=(0.8e-10, 1.2e-10)))
    states = (StateSpec("p", "Pa", 1.0),)
    inputs = (Signal("current_cmd", "A"),)
    outputs = (Signal("p_cap", "Pa", measured=True),)
    hooks = (HookSpec("G_leak", "m^3/(s Pa)"),)
    profiles = {"step": lambda duration=None, rate=1000.0: (np.arange(int(1000 * (duration or 0.5)) + 1) / rate,
                                                             {"current_cmd": np.r_[0.0, np.full(int(1000 * (duration or 0.5)), 0.5)]})}

    def _load_kernel(self):
        return PlantKernel(1, 1, 1, 1, _derive, _rhs, _outputs, _scales, _active, _rest, _check)


@pytest.fixture(scope="module")
def toy():
    register_plant(Capacitor)
    return get_plant("toy_capacitor")


def test_toy_plant_simulates_its_exact_solution(toy):
    cfg = config_from_dict({"plant": "toy_capacitor"})
    t, inp = toy.profiles["step"]()
    res = Plant(cfg).simulate(Inputs.of(t, **inp))
    tau = 1e-10 / 1e-10
    p_inf = 1e-4 * 0.5 / 1e-10
    exact = p_inf * (1.0 - np.exp(-(t - t[0]) / tau))
    assert np.max(np.abs(res.p_cap - exact)) / p_inf < 2e-3     # SDIRK2 at 1 ms on a 1 s time constant
    assert list(res.columns()) == ["time_s", "p_cap_Pa"]


def test_toy_plant_effects_by_name_stepper_and_batch(toy):
    from clutch_sim_ros.core.batch import simulate_batch
    from clutch_sim_ros.core.effects import effects_for

    assert "leakage" in effects_for(toy) and "dead_time" in effects_for(toy)
    assert "supply_sag" not in effects_for(toy)       # needs hooks the toy does not have
    cfg = config_from_dict({"plant": "toy_capacitor", "effects": {"leakage": {"G_leak": 1e-10}}})
    t, inp = toy.profiles["step"]()
    res = Plant(cfg).simulate(Inputs.of(t, **inp))
    assert res.p_cap[-1] < 0.6 * 1e-4 * 0.5 / 1e-10     # the leak lowers the end pressure
    stp = Plant(cfg).stepper({"current_cmd": 0.0})
    for k in range(1, t.size):
        stp.step([inp["current_cmd"][k]], 1e-3)
    assert abs(stp.value("p_cap") - res.p_cap[-1]) < 1e-6 * res.p_cap[-1]
    batch = simulate_batch([cfg, cfg.with_params(G=1.1e-10)], Inputs.of(t, **inp))
    assert np.allclose(batch.outputs[0]["p_cap"], res.p_cap) and batch.outputs[1]["p_cap"][-1] < res.p_cap[-1]
    with pytest.raises(ConfigError, match="supply_sag.*does not apply"):
        config_from_dict({"plant": "toy_capacitor", "effects": {"supply_sag": {"R_sup": 1e9}}})


def test_toy_plant_through_compare(toy, tmp_path):
    from clutch_sim_ros.analysis.compare import compare_logs
    from clutch_sim_ros.analysis.dataset import load_logs
    from clutch_sim_ros.io.benchlog import write_csv

    cfg = config_from_dict({"plant": "toy_capacitor"})
    t, inp = toy.profiles["step"]()
    res = Plant(cfg.with_params(G=1.15e-10)).simulate(Inputs.of(t, **inp))
    rng = np.random.default_rng(1)
    path = str(tmp_path / "toy.csv")
    write_csv(path, {"time_s": t, "current_cmd_A": inp["current_cmd"],
                     "p_cap_Pa": res.p_cap + rng.normal(0, 1e3, t.size)})
    logs = load_logs([path], cfg)
    out = compare_logs(cfg, logs)
    assert 0.01 < out["nrmse_mean"] < 0.2       # the nominal G differs from the rig's
    assert out["logs"][0]["per_phase"]          # the plant's one default phase


def test_toy_plant_yaml_rejects_unknown_parameter(toy):
    with pytest.raises(ConfigError, match="unknown key 'parameters.k_a'"):
        config_from_dict({"plant": "toy_capacitor", "parameters": {"C": 1e-10, "K": 1e-4, "G": 1e-10, "k_a": 1.0}})
    with pytest.raises(ConfigError, match="unknown plant 'nope'"):
        config_from_dict({"plant": "nope"})
