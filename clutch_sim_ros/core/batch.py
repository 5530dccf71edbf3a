"""Batched simulation: many (parameter set, input log) jobs through the compiled kernel in parallel.

Calibration and Monte-Carlo studies need hundreds of simulations; calling `Plant.simulate` per job
spends its time in Python set-up, so this front packs every job into the arrays of
`kernel.simulate_batch_kernel` (numba `prange` over jobs, one thread per core) and unpacks the result.

    from clutch_sim_ros.core.batch import simulate_batch
    res = simulate_batch([cfg_a, cfg_b.params, P_array], [inputs_step, inputs_shift])
    res.p_clutch[j]          # clutch pressure [Pa] of job j at its log's time stamps
    res.get(1, 0)            # the same, by (parameter-set index, log index)

Jobs default to every parameter set on every log, parameter-set major (job j = (j // n_logs, j % n_logs)).
A parameter set is a `ModelConfig` (its effects act exactly as in `Plant`: in-loop hooks, input and sensor
transforms), a `PlantParams`, or a float array of `kernel.NPARAM` values in `params.PARAM_NAMES` order (a 2-D
array is a stack of sets). Failures raise `SimulationError` naming the job and the time, unless
`raise_on_failure=False`, in which case `status` says which jobs failed and their pressure is NaN-free zeros.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Union

import numpy as np

from ..errors import SimulationError
from . import kernel as K
from .params import ModelConfig, PlantParams, SolverSettings
from .plant import Inputs, Plant

__all__ = ["BatchResult", "simulate_batch", "STATUS_TEXT"]

ParamSet = Union[ModelConfig, PlantParams, np.ndarray, Sequence[float]]

STATUS_TEXT = {
    K.OK: "ok",
    K.ERR_NEWTON: "Newton iteration failed after the maximum number of step halvings (step-size collapse)",
    K.ERR_NONFINITE: "state became NaN/inf",
    K.ERR_DIVERGED: "state diverged out of the physical envelope",
}


@dataclass
class BatchResult:
    """Per-job results; job j ran parameter set jobs[j][0] on log jobs[j][1]."""

    jobs: list[tuple[int, int]]
    p_clutch: list[np.ndarray]      # sensed clutch pressure [Pa] per job (after sensor-side effects)
    x_spool: list[np.ndarray]       # spool position [m] per job
    status: np.ndarray              # (n_jobs,) kernel status code, 0 = ok
    fail_time: np.ndarray           # (n_jobs,) time [s] of a failure, NaN when ok

    @property
    def ok(self) -> np.ndarray:
        return self.status == K.OK

    def get(self, param_index: int, log_index: int) -> np.ndarray:
        """Clutch pressure of the job running parameter set `param_index` on log `log_index`."""
        try:
            return self.p_clutch[self.jobs.index((param_index, log_index))]
        except ValueError:
            raise KeyError(f"no job for parameter set {param_index} on log {log_index}") from None


def _param_rows(params: Sequence[ParamSet] | np.ndarray) -> list[tuple[np.ndarray, np.ndarray, Plant | None]]:
    """(P, aug, plant-or-None) per parameter set."""
    if isinstance(params, np.ndarray) and params.ndim == 2:
        params = list(params)
    rows = []
    for k, p in enumerate(params):
        if isinstance(p, ModelConfig):
            plant = Plant(p)
            rows.append((plant.P, plant.aug, plant))
        elif isinstance(p, PlantParams):
            rows.append((p.to_array(), np.zeros(K.NAUG), None))
        else:
            arr = np.asarray(p, dtype=np.float64)
            if arr.shape != (K.NPARAM,):
                raise ValueError(f"parameter set {k}: expected {K.NPARAM} values (params.PARAM_NAMES order), "
                                 f"got shape {arr.shape}")
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"parameter set {k}: non-finite parameter value")
            rows.append((arr, np.zeros(K.NAUG), None))
    return rows


def simulate_batch(params: Sequence[ParamSet] | np.ndarray, inputs: Sequence[Inputs] | Inputs, *,
                   jobs: Sequence[tuple[int, int]] | None = None, solver: SolverSettings | None = None,
                   threads: int | None = None, raise_on_failure: bool = True) -> BatchResult:
    """Simulate parameter sets on input logs in parallel (see the module docstring).

    params:   parameter sets (ModelConfig / PlantParams / NPARAM-array, or a 2-D array of sets).
    inputs:   `Inputs` logs (one or a sequence); each job starts in steady state at its first sample.
    jobs:     (parameter-set index, log index) pairs; default all combinations, parameter-set major.
    solver:   integrator settings; default: the first ModelConfig's, else `SolverSettings()`.
    threads:  numba threads for this call (None: numba's current setting, normally all cores).
    """
    logs = [inputs] if isinstance(inputs, Inputs) else list(inputs)
    rows = _param_rows(params)
    if not rows or not logs:
        raise ValueError("simulate_batch needs at least one parameter set and one log")
    if jobs is None:
        jobs = [(a, b) for a in range(len(rows)) for b in range(len(logs))]
    jobs = [(int(a), int(b)) for a, b in jobs]
    for a, b in jobs:
        if not (0 <= a < len(rows) and 0 <= b < len(logs)):
            raise ValueError(f"job ({a}, {b}) out of range: {len(rows)} parameter sets, {len(logs)} logs")
    if solver is None:
        solver = next((p.solver for p in (params if not isinstance(params, np.ndarray) else [])
                       if isinstance(p, ModelConfig)), SolverSettings())
    nj = len(jobs)
    Pb = np.empty((nj, K.NPARAM))
    augb = np.zeros((nj, K.NAUG))
    t_parts, u_parts, ps_parts = [], [], []
    offsets = np.zeros(nj + 1, dtype=np.int64)
    for j, (a, b) in enumerate(jobs):  # one log copy per job: input-side effects may differ per parameter set
        P, aug, plant = rows[a]
        log = logs[b]
        Pb[j] = P
        augb[j] = aug
        t_parts.append(log.t)
        u_parts.append(plant.effective_current(log.t, log.current) if plant is not None else log.current)
        ps_parts.append(log.supply)
        offsets[j + 1] = offsets[j] + log.t.size
    nmax = max(logs[b].t.size for _, b in jobs)
    out_p = np.zeros((nj, 2, nmax))
    status = np.zeros((nj, 2), dtype=np.int64)
    import numba

    old_threads = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        K.simulate_batch_kernel(Pb, augb, np.concatenate(t_parts), np.concatenate(u_parts), np.concatenate(ps_parts),
                                offsets, np.arange(nj, dtype=np.int64), int(solver.substeps), int(solver.max_halvings),
                                float(solver.newton_tol), int(solver.newton_max_iter), out_p, status)
    finally:
        if threads is not None:
            numba.set_num_threads(old_threads)
    p_list, x_list = [], []
    fail_time = np.full(nj, np.nan)
    for j, (a, b) in enumerate(jobs):
        log = logs[b]
        n = log.t.size
        code = int(status[j, 0])
        if code != K.OK:
            fail_time[j] = float(log.t[max(int(status[j, 1]), 0)])
            if raise_on_failure:
                raise SimulationError(f"batch job {j} (parameter set {a}, log {b}) failed at t = {fail_time[j]:.4f} s: "
                                      f"{STATUS_TEXT.get(code, code)}")
            p_list.append(np.zeros(n))
            x_list.append(np.zeros(n))
            continue
        p = out_p[j, 0, :n].copy()
        plant = rows[a][2]
        if plant is not None:
            p = np.asarray(plant.sensed_pressure(log.t, p), dtype=np.float64)
        p_list.append(p)
        x_list.append(out_p[j, 1, :n].copy())
    return BatchResult(jobs=jobs, p_clutch=p_list, x_spool=x_list, status=status[:, 0].copy(), fail_time=fail_time)
