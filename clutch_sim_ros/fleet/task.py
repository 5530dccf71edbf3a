"""One diagnosis set -> one result row. Runs on a Dask worker; never raises for a bad set (the row says why).

`warm_up()` loads the compiled kernel once per worker process (the KernelWarmup worker plugin calls it at
worker start); tasks then find numba's dispatchers already loaded.
"""
from __future__ import annotations

import functools
import json
import math
import os
import time
import traceback
from typing import Any

import numpy as np

from ..errors import ClutchSimError
from .presets import preset
from .sets import LogSet

__all__ = ["diagnose_set", "error_row", "warm_up", "warm_up_count"]

_WARM_UPS = 0


def warm_up() -> float:
    """Compile / load the plant kernel in this process (one short simulation); returns the seconds it took."""
    global _WARM_UPS
    t0 = time.perf_counter()
    from ..analysis.batchsim import BatchSimulator, Model, set_jobs
    from ..analysis.dataset import log_data
    from ..core.params import load_config
    from ..core.plant import Inputs, Plant
    from ..plants.valve_clutch.profiles import step_profile

    set_jobs(1)
    cfg = load_config()
    t, cmd = step_profile(duration=0.2)
    p = Plant(cfg).simulate(Inputs.make(t, cmd, 1.0e6)).p_clutch
    # the diagnosis' batch path too (its own compiled loop), on the plant's own output as a "log"
    BatchSimulator(cfg, [log_data("warm-up", t, cmd, 1.0e6, p)]).run([Model()])
    _WARM_UPS += 1
    return time.perf_counter() - t0


def warm_up_count() -> int:
    """How often warm_up ran in this process (a worker: once)."""
    return _WARM_UPS


@functools.lru_cache(maxsize=4)
def _config(path: str | None):
    from ..core.params import load_config

    return load_config(path)


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except (ImportError, ValueError):
        return f"pid {os.getpid()}"


def _base_row(s: LogSet, group_by: str, preset_name: str) -> dict[str, Any]:
    return {"set_key": s.key, "group_by": group_by, "unit": s.meta.get("unit"), "rig": s.meta.get("rig"),
            "date": s.meta.get("date"), "tests": s.meta.get("test"), "n_logs": len(s.paths),
            "logs": [os.path.basename(p) for p in s.paths], "paths": list(s.paths), "preset": preset_name,
            "worker": _worker_name(), "pid": os.getpid()}


def error_row(s: LogSet, group_by: str, preset_name: str, error: str, runtime_s: float = 0.0) -> dict[str, Any]:
    row = _base_row(s, group_by, preset_name)
    row.update({"verdict": "error", "error": error, "runtime_s": runtime_s})
    return row


def _corr_length(r: np.ndarray) -> float:
    """Samples until the residual's autocorrelation falls below 1/e (>= 1): independent samples = n / this."""
    r = r - r.mean()
    den = float(r @ r)
    if den <= 0:
        return 1.0
    for lag in range(1, min(r.size // 4, 400)):
        if float(r[:-lag] @ r[lag:]) / den < math.exp(-1.0):
            return float(lag)
    return float(min(r.size // 4, 400))


#: the diagnosis' answers that name no catalogue effect
NO_EFFECT = ("none", "unexplained")


def effect_stderr(config, logs, d, uncertain) -> dict[str, float]:
    """Gauss-Newton standard errors of the named effect's fitted parameters on all logs of the set, with
    the uncertain parameters free too; inflated by the residual correlation length (1 kHz residuals are not
    independent). One Jacobian: (parameters + 1) simulations per log."""
    from ..analysis.batchsim import BatchSimulator
    from ..analysis.calibrate import FitProblem, effect_fit_params, uncertain_fit_params

    if d.effect in NO_EFFECT:
        return {}
    params = effect_fit_params(d.effect) + uncertain_fit_params(config, uncertain)
    values = {**d.final_model.params, **d.final_model.effects[d.effect]}
    params = [p for p in params if p.name in values]
    z = np.array([p.to_unit(values[p.name]) for p in params])
    prob = FitProblem(BatchSimulator(config, logs), params, d.final_model, list(range(len(logs))))
    r = prob.fun(z)
    J = prob.jac(z)
    s2 = float(r @ r) / max(r.size - z.size, 1) * _corr_length(r)
    cov = s2 * np.linalg.pinv(J.T @ J)
    out = {}
    for k, p in enumerate(params):
        if p.effect is None:
            continue
        h = 1e-6 if z[k] + 1e-6 <= 1.0 else -1e-6
        dv_dz = (p.from_unit(z[k] + h) - p.from_unit(z[k])) / h
        out[p.name] = float(math.sqrt(max(cov[k, k], 0.0)) * abs(dv_dz))
    return out


def diagnose_set(s: LogSet, group_by: str = "unit", preset_name: str = "fleet-fast",
                 config_path: str | None = None) -> dict[str, Any]:
    """Diagnose one set with the named preset; a bad log or a failed fit is the row's `error`."""
    from ..analysis.dataset import load_logs
    from ..analysis.diagnose import diagnose
    from ..analysis.report import report_dict

    t0 = time.perf_counter()
    if s.error:
        return error_row(s, group_by, preset_name, s.error)
    try:
        cfg = _config(config_path)
        opt = preset(preset_name)
        logs = load_logs(list(s.paths), cfg.params.p_s_nominal)
        d = diagnose(cfg, logs, opt)
        stderr = effect_stderr(cfg, logs, d, opt.uncertain)
        rep = report_dict(d, cfg, runtime_s=time.perf_counter() - t0)
    except (ClutchSimError, OSError, ValueError) as exc:
        return error_row(s, group_by, preset_name, str(exc), time.perf_counter() - t0)
    except Exception as exc:  # noqa: BLE001 - a bug must cost one row, not the run; the row keeps where it happened
        where = traceback.extract_tb(exc.__traceback__)[-1]
        return error_row(s, group_by, preset_name, f"internal error {type(exc).__name__}: {exc} "
                         f"({os.path.basename(where.filename)}:{where.lineno})", time.perf_counter() - t0)
    params = dict(d.final_model.effects.get(d.effect, {})) if d.effect not in NO_EFFECT else {}
    strength_name = next(iter(stderr), None)
    runner = next((c.effect for c in d.ranking if c.effect != d.effect), None)
    row = _base_row(s, group_by, preset_name)
    row.update({
        "verdict": "effect" if d.effect not in NO_EFFECT else d.effect, "effect": d.effect, "runner_up": runner,
        "explanation": d.explanation, "effect_params": json.dumps(params),
        "effect_params_stderr": json.dumps(stderr), "strength_param": strength_name,
        "strength": params.get(strength_name) if strength_name else None,
        "strength_stderr": stderr.get(strength_name) if strength_name else None,
        "nrmse_before": d.nrmse_before, "nrmse_calibrated": d.nrmse_calibrated, "nrmse_after": d.nrmse_after,
        "noise_nrmse": d.decision.get("noise_nrmse"), "gain": d.decision.get("gain"),
        "delta_bic": d.decision.get("delta_bic"),
        "flags": [f"{f['parameter']} at its {f['bound']} ({f['stage']})" for f in d.flags],
        "calibrated": json.dumps(d.calibrated), "n_simulations": int(d.n_simulations),
        "runtime_s": time.perf_counter() - t0, "error": None, "report_json": json.dumps(rep, allow_nan=False),
    })
    return row
