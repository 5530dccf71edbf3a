"""Bring-your-own base model: run the missing-physics diagnosis on a rig that is not our clutch plant.

    from clutch_sim_ros.byom import Param, BaseModel, Dataset, diagnose
    model = BaseModel("valve_first_order", [Param("K", 1, -10, 10), ...], simulate=my_simulate)
    report = diagnose(model, Dataset(t, u, y, fit=mask_fit, validate=mask_val))
    print(report.table()); report.write_json("report.json")

See docs/byom.md for the interface, the effect catalogue and the protocol.
"""
from __future__ import annotations

from .diagnose import DiagnosisReport, diagnose, plot_report
from .effects import (
                      Effect,
                      SignalScale,
                      catalogue,
                      deadzone,
                      get_effect,
                      play_operator,
                      register_effect,
                      registered_ids,
)
from .fit import NRMSE_SOURCE, Dataset, FitResult, fit, noise_floor, nrmse, predict, rmse
from .model import BaseModel, Param

__all__ = ["Param", "BaseModel", "Effect", "SignalScale", "register_effect", "registered_ids", "catalogue",
           "get_effect", "play_operator", "deadzone", "Dataset", "FitResult", "fit", "predict", "rmse", "nrmse",
           "noise_floor", "NRMSE_SOURCE", "DiagnosisReport", "diagnose", "plot_report"]
