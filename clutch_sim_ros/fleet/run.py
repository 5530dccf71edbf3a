"""The fleet driver: diagnosis sets as Dask tasks on a LocalCluster (default) or an existing scheduler.

    summary = run_fleet(["fleet/logs"], "results.parquet", workers=2)

One task per set (Client.submit with a key derived from the set, consumed with as_completed). A worker
that dies mid-task loses nothing: the scheduler reruns its tasks elsewhere (distributed's allowed-failures),
and the result store keeps one row per set key. Rows are written by the driver alone, atomically.
"""
from __future__ import annotations

import hashlib
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ..errors import ConfigError
from .presets import preset
from .results import ResultStore
from .sets import LogSet, expand_inputs, group_logs
from .task import diagnose_set, error_row

__all__ = ["PLUGIN_NAME", "RunSummary", "kernel_warmup_plugin", "run_fleet", "task_key"]

PLUGIN_NAME = "clutch-sim-kernel-warmup"


@dataclass
class RunSummary:
    n_sets: int
    n_skipped: int
    n_done: int
    n_errors: int
    seconds: float
    dashboard: str | None


def task_key(group_by: str, s: LogSet, preset_name: str) -> str:
    digest = hashlib.sha1("\0".join((group_by, s.key, preset_name) + s.paths).encode()).hexdigest()[:16]
    return f"diagnose-set-{digest}"


def kernel_warmup_plugin():
    from distributed.diagnostics.plugin import WorkerPlugin

    class KernelWarmup(WorkerPlugin):
        """Load the compiled plant kernel when a worker starts (again after a restart), not per task."""

        def setup(self, worker):
            from .task import warm_up

            worker.log_event("clutch-sim", {"warm_up_s": warm_up()})

    return KernelWarmup()



def _dashboard_available() -> bool:
    try:
        import bokeh  # noqa: F401  (distributed serves its dashboard with bokeh)
    except ImportError:
        return False
    return True


def _start(scheduler: str | None, workers: int):
    from distributed import Client, LocalCluster

    if scheduler:
        return Client(scheduler, timeout="20s"), None
    # processes, one thread each: the kernel is numba code (holds the GIL between batches); loopback only
    cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                           dashboard_address="127.0.0.1:0" if _dashboard_available() else None,
                           silence_logs=40)
    return Client(cluster), cluster


def run_fleet(inputs: Sequence[str], out: str, group_by: str = "unit", scheduler: str | None = None,
              workers: int = 2, preset_name: str = "fleet-fast", config_path: str | None = None,
              retry_errors: bool = False, progress: bool = True, log: Callable[[str], None] | None = None,
              client=None) -> RunSummary:
    """Diagnose every set not yet in `out`; returns counts. `client`: an existing distributed.Client."""
    say = log or (lambda msg: print(msg, file=sys.stderr, flush=True))
    if workers < 1:
        raise ConfigError(f"--workers must be >= 1, got {workers}")
    preset(preset_name)  # unknown preset: one-line error before any cluster starts
    t0 = time.perf_counter()
    sets = group_logs(expand_inputs(inputs), group_by)
    store = ResultStore(out)
    done = store.done_keys(include_errors=not retry_errors)
    todo = [s for s in sets if s.key not in done]
    n_logs = sum(len(s.paths) for s in sets)
    say(f"fleet diagnose: {len(sets)} sets ({n_logs} logs) by '{group_by}', {len(sets) - len(todo)} already in "
        f"{out}, {len(todo)} to diagnose (preset {preset_name})")
    summary = RunSummary(len(sets), len(sets) - len(todo), 0, 0, 0.0, None)
    if not todo:
        return summary
    own_client = client is None
    cluster = None
    if own_client:
        client, cluster = _start(scheduler, workers)
    try:
        summary.dashboard = client.dashboard_link if _dashboard_available() else None
        where = scheduler or f"LocalCluster, {workers} worker process(es) x 1 thread"
        say(f"scheduler {client.scheduler.address} ({where}); dashboard: "
            f"{summary.dashboard or 'unavailable (bokeh not installed)'}")
        client.register_plugin(kernel_warmup_plugin(), name=PLUGIN_NAME)
        _consume(client, todo, store, group_by, preset_name, config_path, progress, summary)
    except KeyboardInterrupt:
        store.flush()
        say(f"interrupted: {len(store.rows)} finished rows kept in {out}; rerun to diagnose the rest")
        raise
    finally:
        store.flush()
        summary.seconds = time.perf_counter() - t0
        if own_client:
            client.close()
            if cluster is not None:
                cluster.close()
    return summary


def _consume(client, todo: list[LogSet], store: ResultStore, group_by: str, preset_name: str,
             config_path: str | None, progress: bool, summary: RunSummary) -> None:
    from distributed import as_completed
    from tqdm import tqdm

    by_key = {}
    futures = []
    for s in todo:
        key = task_key(group_by, s, preset_name)
        by_key[key] = s
        futures.append(client.submit(diagnose_set, s, group_by, preset_name, config_path, key=key, pure=False))
    bar = tqdm(total=len(futures), unit="set", file=sys.stderr, disable=not progress, dynamic_ncols=True,
               desc="diagnosed", smoothing=0.1)
    try:
        for fut in as_completed(futures):
            s = by_key[fut.key]
            try:
                row = fut.result()
            except Exception as exc:  # noqa: BLE001 - the task failed outright (e.g. its workers kept dying): the set's row says so
                row = error_row(s, group_by, preset_name, f"task failed: {type(exc).__name__}: {exc}")
            if store.add(row):
                summary.n_done += 1
                summary.n_errors += row.get("verdict") == "error"
            store.flush(force=False)
            bar.update(1)
            bar.set_postfix(errors=summary.n_errors, refresh=False)
            fut.release()
    finally:
        bar.close()
