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
transforms), a `ParamValues`, or a float array of the plant's parameters in its declared order (a 2-D
array is a stack of sets). Failures raise `SimulationError` naming the job and the time, unless
`raise_on_failure=False`, in which case `status` says which jobs failed and their pressure is NaN-free zeros.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence, Union

import numpy as np

from ..errors import SimulationError
from . import integrator as I
from .params import ModelConfig, ParamValues, SolverSettings
from .plant import Inputs, Plant
from .protocol import PlantModel

__all__ = ["BatchResult", "simulate_batch", "run_jobs", "STATUS_TEXT"]

ParamSet = Union[ModelConfig, ParamValues, np.ndarray, Sequence[float]]

STATUS_TEXT = {I.OK: "ok", **I.STATUS_TEXT}


@dataclass
class BatchResult:
    """Per-job results; job j ran parameter set jobs[j][0] on log jobs[j][1]."""

    jobs: list[tuple[int, int]]
    p_clutch: list[np.ndarray]  # the first measured output per job (sensed: after sensor-side effects)
    x_spool: list[np.ndarray]  # the second selected output per job (the wet clutch's spool position)
    status: np.ndarray  # (n_jobs,) kernel status code, 0 = ok
    fail_time: np.ndarray  # (n_jobs,) time [s] of a failure, NaN when ok
    outputs: list[dict[str, np.ndarray]] = field(default_factory=list)  # every selected output by name

    @property
    def ok(self) -> np.ndarray:
        return self.status == I.OK

    def get(self, param_index: int, log_index: int) -> np.ndarray:
        """Clutch pressure of the job running parameter set `param_index` on log `log_index`."""
        try:
            return self.p_clutch[self.jobs.index((param_index, log_index))]
        except ValueError:
            raise KeyError(f"no job for parameter set {param_index} on log {log_index}") from None


def run_jobs(
    model: PlantModel,
    plants: Sequence[Plant | None],
    P_rows: np.ndarray,
    aug_rows: np.ndarray,
    logs: Sequence[Inputs],
    jobs: Sequence[tuple[int, int]],
    solver: SolverSettings,
    outputs: Sequence[str],
    params_for_defaults: ParamValues,
) -> tuple[list[dict[str, np.ndarray]], np.ndarray, np.ndarray]:
    """The one batch path: every (row, log) job through the compiled batch kernel in parallel.

    Row a is P_rows[a], aug_rows[a]; its `Plant` (or None: no effects) applies the input-side effects before
    and the sensor-side effects after the kernel, exactly as `Plant.simulate`. Returns per job the selected
    outputs by name (None entries for failed jobs are empty dicts), the status codes and the failing sample.
    """
    k = model.kernel
    oidx = model.output_index()
    sel = np.array([oidx[n] for n in outputs], dtype=np.int64)
    nj = len(jobs)
    nin = len(model.inputs)
    t_parts, u_parts = [], []
    offsets = np.zeros(nj + 1, dtype=np.int64)
    for j, (a, b) in enumerate(jobs):  # one log copy per job: input-side effects may differ per parameter set
        log = logs[b]
        U = log.matrix(model, params_for_defaults)
        plant = plants[a]
        t_parts.append(log.t)
        u_parts.append(plant.effective_inputs(log.t, U) if plant is not None else U)
        offsets[j + 1] = offsets[j] + log.t.size
    nmax = max(logs[b].t.size for _, b in jobs)
    out_sel = np.zeros((nj, sel.size, nmax))
    status = np.zeros(2 * nj, dtype=np.int64)
    Pb = np.ascontiguousarray([P_rows[a] for a, _ in jobs], dtype=np.float64)
    augb = np.ascontiguousarray([aug_rows[a] for a, _ in jobs], dtype=np.float64)
    U_all = np.ascontiguousarray(np.concatenate(u_parts).reshape(-1, nin))
    k.entries.simulate_batch_kernel(
        k.table,
        Pb,
        augb,
        np.concatenate(t_parts),
        U_all,
        offsets,
        np.arange(nj, dtype=np.int64),
        k.nx,
        k.nout,
        k.nd,
        k.nws,
        int(solver.substeps),
        int(solver.max_halvings),
        float(solver.newton_tol),
        int(solver.newton_max_iter),
        int(solver.jacobian_reuse),
        float(solver.local_error_tol),
        sel,
        out_sel,
        status,
    )
    res: list[dict[str, np.ndarray]] = []
    for j, (a, b) in enumerate(jobs):
        n = logs[b].t.size
        if status[2 * j] != I.OK:
            res.append({})
            continue
        row = {name: out_sel[j, s, :n].copy() for s, name in enumerate(outputs)}
        plant = plants[a]
        if plant is not None:
            for sig in model.measured_outputs():
                if sig.name in row:
                    row[sig.name] = plant.sense(sig, logs[b].t, row[sig.name])
        res.append(row)
    return res, status[0::2].copy(), status[1::2].copy()


def _param_rows(
    params: Sequence[ParamSet] | np.ndarray,
) -> tuple[PlantModel, list[Plant | None], np.ndarray, np.ndarray, ParamValues]:
    """The plant, (Plant-or-None, P, aug) per parameter set, and a parameter set for input defaults."""
    if isinstance(params, np.ndarray) and params.ndim == 2:
        params = list(params)
    model = next(
        (
            p.plant if isinstance(p, ModelConfig) else p.plant
            for p in params
            if isinstance(p, (ModelConfig, ParamValues))
        ),
        None,
    )
    if model is None:
        from .registry import get_plant

        model = get_plant()
    npar = len(model.params)
    naug = max(len(model.hooks), 1)
    plants: list[Plant | None] = []
    P_rows, aug_rows = [], []
    defaults = None
    for k, p in enumerate(params):
        if isinstance(p, ModelConfig):
            if p.plant_id != model.id:
                raise ValueError(f"parameter set {k}: plant {p.plant_id}, the batch is of plant {model.id}")
            plant = Plant(p)
            plants.append(plant)
            P_rows.append(plant.P)
            aug_rows.append(plant.aug)
            defaults = defaults or p.params
        elif isinstance(p, ParamValues):
            plants.append(None)
            P_rows.append(p.to_array())
            aug_rows.append(np.zeros(naug))
            defaults = defaults or p
        else:
            arr = np.asarray(p, dtype=np.float64)
            if arr.shape != (npar,):
                raise ValueError(
                    f"parameter set {k}: expected {npar} values (the {model.id} parameter order), got shape {arr.shape}"
                )
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"parameter set {k}: non-finite parameter value")
            plants.append(None)
            P_rows.append(arr)
            aug_rows.append(np.zeros(naug))
    if defaults is None:
        defaults = ParamValues(model, dict(zip(model.param_names(), P_rows[0])))
    return model, plants, np.array(P_rows), np.array(aug_rows), defaults


def simulate_batch(
    params: Sequence[ParamSet] | np.ndarray,
    inputs: Sequence[Inputs] | Inputs,
    *,
    jobs: Sequence[tuple[int, int]] | None = None,
    solver: SolverSettings | None = None,
    threads: int | None = None,
    raise_on_failure: bool = True,
    outputs: Sequence[str] | None = None,
) -> BatchResult:
    """Simulate parameter sets on input logs in parallel (see the module docstring).

    params:   parameter sets (ModelConfig / ParamValues / parameter array, or a 2-D array of sets) of one plant.
    inputs:   `Inputs` logs (one or a sequence); each job starts in steady state at its first sample.
    jobs:     (parameter-set index, log index) pairs; default all combinations, parameter-set major.
    solver:   integrator settings; default: the first ModelConfig's, else `SolverSettings()`.
    threads:  numba threads for this call (None: numba's current setting, normally all cores).
    outputs:  output names to keep (default: the measured outputs, then the wet clutch's spool position).
    """
    logs = [inputs] if isinstance(inputs, Inputs) else list(inputs)
    if not len(params) or not logs:
        raise ValueError("simulate_batch needs at least one parameter set and one log")
    model, plants, P_rows, aug_rows, defaults = _param_rows(params)
    if jobs is None:
        jobs = [(a, b) for a in range(len(plants)) for b in range(len(logs))]
    jobs = [(int(a), int(b)) for a, b in jobs]
    for a, b in jobs:
        if not (0 <= a < len(plants) and 0 <= b < len(logs)):
            raise ValueError(f"job ({a}, {b}) out of range: {len(plants)} parameter sets, {len(logs)} logs")
    if solver is None:
        solver = next(
            (p.solver for p in (params if not isinstance(params, np.ndarray) else []) if isinstance(p, ModelConfig)),
            SolverSettings(),
        )
    if outputs is None:
        outputs = [s.name for s in model.measured_outputs()]
        outputs += [n for n in ("x_spool",) if n in model.output_index() and n not in outputs]
    import numba

    old_threads = numba.get_num_threads()
    if threads is not None:
        numba.set_num_threads(max(1, min(int(threads), numba.config.NUMBA_NUM_THREADS)))
    try:
        rows, status, fail_idx = run_jobs(model, plants, P_rows, aug_rows, logs, jobs, solver, outputs, defaults)
    finally:
        if threads is not None:
            numba.set_num_threads(old_threads)
    fail_time = np.full(len(jobs), np.nan)
    first, second = outputs[0], outputs[1] if len(outputs) > 1 else outputs[0]
    p_list, x_list = [], []
    for j, (a, b) in enumerate(jobs):
        n = logs[b].t.size
        if status[j] != I.OK:
            fail_time[j] = float(logs[b].t[max(int(fail_idx[j]), 0)])
            if raise_on_failure:
                raise SimulationError(
                    f"batch job {j} (parameter set {a}, log {b}) failed at t = {fail_time[j]:.4f} s: "
                    f"{STATUS_TEXT.get(int(status[j]), status[j])}"
                )
            rows[j] = {name: np.zeros(n) for name in outputs}
        p_list.append(rows[j][first])
        x_list.append(rows[j][second])
    return BatchResult(jobs=jobs, p_clutch=p_list, x_spool=x_list, status=status, fail_time=fail_time, outputs=rows)
