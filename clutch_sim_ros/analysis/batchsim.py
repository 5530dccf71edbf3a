"""Many simulations at once: (candidate model, log) jobs through the compiled batch kernel, in parallel.

Fitting needs hundreds of simulations; one Python-level `Plant.simulate` per job would spend its time in
set-up, so every batch of candidate models x logs goes through the one batch path of the core
(`core.batch.run_jobs`: numba prange over jobs). Effects act exactly as in `Plant`: in-loop hooks into the
job's hook row, input transforms on the job's inputs, sensor transforms on the simulated outputs afterwards.
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Callable, Mapping, Sequence, TypeVar

import numpy as np

from ..core.batch import run_jobs
from ..core.params import ModelConfig
from ..core.plant import Plant
from .dataset import LogData

__all__ = ["Model", "BatchSimulator", "set_jobs", "map_fits"]

T = TypeVar("T")
R = TypeVar("R")


@dataclass(frozen=True)
class Model:
    """A candidate model: plant-parameter overrides of the base config plus effects {id: {param: value}}."""

    params: Mapping[str, float] = field(default_factory=dict)
    effects: Mapping[str, Mapping[str, float]] = field(default_factory=dict)


def set_jobs(jobs: int | None) -> int:
    """Use `jobs` numba threads (None: all cores); returns the number in use."""
    import numba

    if jobs is not None:
        numba.set_num_threads(max(1, min(int(jobs), numba.config.NUMBA_NUM_THREADS)))
    return numba.get_num_threads()


_in_pool = threading.local()  # set in map_fits' worker threads: a map inside them runs in the worker


def _launches_from_threads() -> bool:
    """numba's threading layer takes parallel launches from two threads at once (tbb, omp; not workqueue, and
    not known before the first launch)."""
    import numba

    try:
        return numba.threading_layer() in ("tbb", "omp")
    except ValueError:
        return False


def map_fits(fn: Callable[[T], R], items: Sequence[T], jobs: int | None) -> list[R]:
    """[fn(x) for x in items], with jobs >= 2 (None: all cores) on that many threads side by side, each running its
    simulations on one numba thread. One fit keeps two cores only partly busy: its single-model evaluations are
    a few jobs of unequal length and its optimiser steps are serial. Independent fits side by side keep both
    busy. Each fit runs exactly as it would alone (its own start, its own simulations, which do not depend on the
    thread count), so the results, returned in item order, are the same."""
    import numba

    workers = min(numba.config.NUMBA_NUM_THREADS if jobs is None else int(jobs), len(items))
    if workers < 2 or getattr(_in_pool, "active", False) or not _launches_from_threads():
        return [fn(x) for x in items]

    def one_thread() -> None:
        _in_pool.active = True
        numba.set_num_threads(1)  # (per thread)

    with ThreadPoolExecutor(max_workers=workers, initializer=one_thread) as pool:
        return list(pool.map(fn, items))


class BatchSimulator:
    """Simulates models on a fixed set of logs; failed jobs come back as None (the caller penalises them).

    What comes back per (model, log) is the output that log is judged on (`LogData.output`: by default the
    plant's first measured output the log carries, the wet clutch's clutch pressure), as the sensor reports it.
    """

    def __init__(self, config: ModelConfig, logs: Sequence[LogData]):
        self.config = config
        self.logs = list(logs)
        self._inputs = [lg.inputs() for lg in self.logs]
        self.outputs = [lg.output for lg in self.logs]  # the judged output of each log
        self.n_sims = 0  # (model, log) simulations run so far
        self._count = threading.Lock()  # (fits may run side by side: map_fits)

    def plant(self, model: Model) -> Plant:
        cfg = self.config.with_params(**{k: float(v) for k, v in model.params.items()})
        return Plant(cfg.with_effects(model.effects))

    def run(self, models: Sequence[Model], log_indices: Sequence[int] | None = None) -> list[list[np.ndarray | None]]:
        """Simulated (sensed) output for every model on every selected log: out[model][k]."""
        idx = list(range(len(self.logs))) if log_indices is None else list(log_indices)
        jobs = [(a, li) for a in range(len(models)) for li in idx]
        if not jobs:
            return [[] for _ in models]
        plants = [self.plant(m) for m in models]
        P_rows = np.array([p.P for p in plants])
        aug_rows = np.array([p.aug for p in plants])
        rows, _, _ = run_jobs(
            self.config.plant,
            plants,
            P_rows,
            aug_rows,
            self._inputs,
            jobs,
            self.config.solver,
            sorted(set(self.outputs)),
            self.config.params,
        )
        with self._count:
            self.n_sims += len(jobs)
        res: list[list[np.ndarray | None]] = []
        j = 0
        for _m in models:
            row: list[np.ndarray | None] = []
            for li in idx:
                y = rows[j].get(self.outputs[li])
                row.append(y if y is not None and np.all(np.isfinite(y)) else None)
                j += 1
            res.append(row)
        return res
