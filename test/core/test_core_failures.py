"""Numerical failures raise SimulationError naming time and state; NaN never reaches an output."""
from __future__ import annotations

import math
import re

import numpy as np
import pytest

from clutch_sim_ros.core import integrator
from clutch_sim_ros.plants.valve_clutch import kernel as K
from clutch_sim_ros.core.params import load_config
from clutch_sim_ros.core.plant import Inputs, Plant
from clutch_sim_ros.plants.valve_clutch.profiles import step_profile
from clutch_sim_ros.errors import SimulationError


def _assert_names_time_and_state(msg: str) -> None:
    assert re.search(r"t = \d+\.\d+ s", msg), msg
    for name in ("i_f=", "x=", "p_c=", "V_cl="):
        assert name in msg, msg


def test_nan_current_in_stepper_raises_and_keeps_outputs_finite():
    stp = Plant(load_config()).stepper(0.0, 1e6)
    for _ in range(20):
        stp.step(0.63, 1e6, 1e-3)
    p_before = stp.p_clutch
    with pytest.raises(SimulationError) as exc:
        stp.step(float("nan"), 1e6, 1e-3)
    _assert_names_time_and_state(str(exc.value))
    assert "0.0200 s" in str(exc.value)
    assert stp.p_clutch == p_before and math.isfinite(stp.p_clutch)
    assert np.all(np.isfinite(stp.out))


def test_inf_supply_in_stepper_raises():
    stp = Plant(load_config()).stepper(0.63, 1e6)
    with pytest.raises(SimulationError):
        stp.step(0.63, float("inf"), 1e-3)


@pytest.mark.parametrize("changes", [{"beta": -1.6e9}, {"M_v": -25e-3}, {"tau_f": -3e-3}, {"G_C": -3.9e-12}])
def test_absurd_parameters_raise_simulation_error(changes):
    """Unstable (negative stiffness/mass) plants blow up; the error names where and what, no NaN output."""
    cfg = load_config()
    plant = Plant(cfg.with_params(**changes))
    t, i = step_profile(duration=0.5)
    with pytest.raises(SimulationError) as exc:
        plant.simulate(Inputs.make(t, i, 1e6))
    msg = str(exc.value)
    _assert_names_time_and_state(msg)
    assert "nan" not in msg.split("state")[0].lower()


def test_status_codes_from_kernel_are_never_ok_with_nan():
    """Kernel level: a NaN in the inputs comes back as a status code, not as NaN samples."""
    plant = Plant(load_config())
    t = np.arange(200) / 1000.0
    U = np.column_stack([np.full(t.size, 0.63), np.full(t.size, 1e6)])
    U[100, 0] = np.nan
    out = np.zeros((K.NOUT, t.size))
    yf = np.zeros(K.NX)
    st, idx = integrator.simulate_kernel(plant.fns, plant.P, plant.aug, t, U, 1, 8, 1e-3, 10, 0, 0.0, out, yf,
                                         np.zeros(K.ND), np.zeros(K.NWS))
    assert st != integrator.OK
    assert idx == 99
    assert np.all(np.isfinite(out[:, :idx + 1]))


def test_inputs_with_nan_are_rejected_up_front():
    with pytest.raises(ValueError, match="finite"):
        Inputs.make([0.0, 1e-3], [0.0, float("nan")], 1e6)
