"""Many simulations at once: (parameter set, log) jobs through the compiled batch kernel, in parallel.

Fitting needs hundreds of simulations; one Python-level `Plant.simulate` per job would spend its time in
set-up, so every batch of candidate models x logs goes through `kernel.simulate_batch_kernel` (numba prange
over jobs). Effects act exactly as in `Plant`: in-loop hooks into the job's `aug` row, input transforms on
the job's current array, sensor transforms on the simulated pressure afterwards.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Mapping, Sequence

import numpy as np

from ..core import kernel as K
from ..core.effects import get_effect
from ..core.params import PARAM_INDEX, ModelConfig
from .dataset import LogData

__all__ = ["Model", "BatchSimulator", "set_jobs"]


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


class BatchSimulator:
    """Simulates models on a fixed set of logs; failed jobs come back as None (the caller penalises them)."""

    def __init__(self, config: ModelConfig, logs: Sequence[LogData]):
        self.config = config
        self.logs = list(logs)
        self.base = config.params.to_array()
        s = config.solver
        self._solver = (int(s.substeps), int(s.max_halvings), float(s.newton_tol), int(s.newton_max_iter))
        self.n_sims = 0  # (model, log) simulations run so far

    def _prepare(self, model: Model, log: LogData):
        P = self.base.copy()
        for name, val in model.params.items():
            P[PARAM_INDEX[name]] = float(val)
        aug = np.zeros(K.NAUG)
        u = log.current
        post = []
        for eid, vals in model.effects.items():
            eff = get_effect(eid)
            full = eff.defaults()
            full.update({k: float(v) for k, v in vals.items()})
            eff.apply_hooks(full, aug)
            u = eff.transform_input(full, log.t, u)
            post.append((eff, full))
        return P, aug, np.ascontiguousarray(u, dtype=np.float64), post

    def run(self, models: Sequence[Model], log_indices: Sequence[int] | None = None) -> list[list[np.ndarray | None]]:
        """Simulated (sensed) clutch pressure for every model on every selected log: out[model][k]."""
        idx = list(range(len(self.logs))) if log_indices is None else list(log_indices)
        jobs = [(m, li) for m in models for li in idx]
        if not jobs:
            return [[] for _ in models]
        nj = len(jobs)
        Pb = np.empty((nj, K.NPARAM))
        augb = np.zeros((nj, K.NAUG))
        t_parts, u_parts, ps_parts, posts = [], [], [], []
        offsets = np.zeros(nj + 1, dtype=np.int64)
        for j, (m, li) in enumerate(jobs):
            log = self.logs[li]
            P, aug, u, post = self._prepare(m, log)
            Pb[j] = P
            augb[j] = aug
            t_parts.append(log.t)
            u_parts.append(u)
            ps_parts.append(np.full(log.n, log.supply))
            posts.append(post)
            offsets[j + 1] = offsets[j] + log.n
        nmax = max(self.logs[li].n for li in idx)
        out_p = np.zeros((nj, 2, nmax))
        status = np.zeros((nj, 2), dtype=np.int64)
        nsub, mh, tol, maxit = self._solver
        K.simulate_batch_kernel(Pb, augb, np.concatenate(t_parts), np.concatenate(u_parts), np.concatenate(ps_parts),
                                offsets, np.arange(nj, dtype=np.int64), nsub, mh, tol, maxit, out_p, status)
        self.n_sims += nj
        res: list[list[np.ndarray | None]] = []
        j = 0
        for _m in models:
            row = []
            for li in idx:
                log = self.logs[li]
                if status[j, 0] != K.OK:
                    row.append(None)
                else:
                    p = out_p[j, 0, :log.n].copy()
                    for eff, full in posts[j]:
                        p = eff.transform_output(full, log.t, p)
                    p = np.asarray(p, dtype=np.float64)
                    row.append(p if np.all(np.isfinite(p)) else None)
                j += 1
            res.append(row)
        return res
