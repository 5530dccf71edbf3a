"""fleet diagnose on a real LocalCluster: the drift found, resume, a bad log's row, Ctrl-C, a killed worker."""
from __future__ import annotations

import glob
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from clutch_sim_ros.fleet.results import read_results
from clutch_sim_ros.fleet.run import run_fleet
from clutch_sim_ros.fleet.task import warm_up_count

from .conftest import FLEET_UNITS

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def _cli(*args: str, **kw) -> subprocess.Popen:
    env = dict(os.environ, PYTHONPATH=REPO, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
    return subprocess.Popen([sys.executable, "-m", "clutch_sim_ros", "fleet", *args], env=env, text=True,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kw)


def test_drift_found(fleet_results, truth):
    rows = read_results(fleet_results)
    assert sorted(r["set_key"] for r in rows) == sorted(truth)
    assert not [r for r in rows if r["verdict"] == "error"]
    leaky = [r for r in rows if truth[r["unit"]]["effect"] == "leakage"]
    clean = [r for r in rows if truth[r["unit"]]["effect"] == "none"]
    assert len(leaky) >= 4
    named = [r for r in leaky if r["effect"] == "leakage"]
    assert len(named) >= 0.75 * len(leaky), [(r["unit"], r["effect"]) for r in leaky]
    assert sum(r["effect"] == "leakage" for r in clean) <= 1
    day = np.array([truth[r["unit"]]["day"] for r in named], dtype=float)
    g = np.array([r["strength"] for r in named])
    g_true = np.array([truth[r["unit"]]["candidate_equivalent"]["G_leak"] for r in named])
    assert all(r["strength_param"] == "G_leak" and r["strength_stderr"] > 0 for r in named)
    assert np.corrcoef(day, g)[0, 1] > 0.8            # the fitted leak grows with the production day
    assert 0.5 < np.median(g / g_true) < 2.0
    assert all(r["nrmse_after"] < r["nrmse_before"] for r in rows)


def test_resume_skips_done_sets_and_a_bad_log_gets_its_own_row(fleet, fleet_results, tmp_path):
    out = tmp_path / "results.parquet"
    table = pq.read_table(fleet_results)
    dropped = sorted(table.column("set_key").to_pylist())[:2]
    keep = pa.compute.invert(pa.compute.is_in(table.column("set_key"), pa.array(dropped)))
    pq.write_table(table.filter(keep), out)
    bad_dir = tmp_path / "bad"
    bad_dir.mkdir()
    src = min(glob.glob(os.path.join(fleet.log_dir, "*_t2_step.csv")))
    with open(src, encoding="utf-8") as fh:
        lines = fh.read().replace("SN", "BADSN", 1).splitlines()
    lines[20] = lines[20].replace(",", ",x", 1)
    (bad_dir / "BAD_t2_step.csv").write_text("\n".join(lines) + "\n")
    from distributed import LocalCluster

    # on an existing scheduler this time (one worker, where the shared run had two)
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        address = cluster.scheduler_address
        p = _cli("diagnose", fleet.log_dir, str(bad_dir), "--out", str(out), "--scheduler", address, "--quiet")
        stdout, stderr = p.communicate(timeout=900)
    assert p.returncode == 0, stderr
    assert address in stderr
    assert f"3 sets diagnosed (1 with errors), {FLEET_UNITS - 2} skipped" in stdout
    rows = {r["set_key"]: r for r in read_results(str(out))}
    assert len(rows) == FLEET_UNITS + 1
    bad = [r for r in rows.values() if r["verdict"] == "error"]
    assert len(bad) == 1 and bad[0]["unit"].startswith("BADSN")
    assert f"{bad_dir / 'BAD_t2_step.csv'}:21: column 'current_cmd_A': not a number" in bad[0]["error"]
    # the two sets diagnosed again, on one worker instead of two, give the same results
    before = {r["set_key"]: r for r in read_results(fleet_results)}
    for key in dropped:
        assert rows[key]["effect"] == before[key]["effect"]
        assert rows[key]["nrmse_after"] == pytest.approx(before[key]["nrmse_after"], rel=1e-9)
    # and a rerun has nothing left to do
    p = _cli("diagnose", fleet.log_dir, str(bad_dir), "--out", str(out), "--quiet")
    stdout, _ = p.communicate(timeout=300)
    assert p.returncode == 0 and f"0 sets diagnosed (0 with errors), {FLEET_UNITS + 1} skipped" in stdout


def _sigint_default() -> None:
    # Ctrl-C as from a terminal: a shell without job control starts background jobs with SIGINT ignored, and a
    # Python started so keeps ignoring it (CI or this suite launched with `&` would otherwise never see it)
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def test_sigint_leaves_a_valid_results_file(fleet, tmp_path):
    out = tmp_path / "results.parquet"
    p = _cli("diagnose", fleet.log_dir, "--out", str(out), "--workers", "1", preexec_fn=_sigint_default)
    t_end = time.monotonic() + 600
    n = 0
    while n < 1 and time.monotonic() < t_end and p.poll() is None:
        time.sleep(0.5)
        if out.exists():
            n = pq.read_table(out).num_rows   # never a partial file: written by rename
    assert n >= 1, "no row written in time"
    p.send_signal(signal.SIGINT)
    _, stderr = p.communicate(timeout=300)
    assert p.returncode == 130, stderr
    assert "interrupted" in stderr
    keys = pq.read_table(out).column("set_key").to_pylist()
    assert n <= len(keys) < FLEET_UNITS and len(set(keys)) == len(keys)
    assert not [f for f in os.listdir(tmp_path) if ".tmp" in f]


def test_killed_worker_tasks_are_retried_none_lost_or_duplicated(fleet, fleet_results, tmp_path):
    from distributed import Client, LocalCluster

    units = sorted({os.path.basename(f).split("_")[0] for f in os.listdir(fleet.log_dir)})[:4]
    inputs = [os.path.join(fleet.log_dir, f"{u}_*.csv") for u in units]
    out = str(tmp_path / "results.parquet")
    killed: dict[str, object] = {}
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None) as cluster, \
            Client(cluster) as client:

        def kill_a_busy_worker():
            t_end = time.monotonic() + 600
            while time.monotonic() < t_end:
                busy = {w: ts for w, ts in client.processing().items() if ts}
                if busy:
                    time.sleep(1.0)     # let the task get well into its diagnosis
                    worker = min(busy)
                    pids = client.run(os.getpid)
                    killed.update(worker=worker, pid=pids[worker], tasks=list(client.processing()[worker]))
                    os.kill(pids[worker], signal.SIGKILL)
                    return
                time.sleep(0.05)

        killer = threading.Thread(target=kill_a_busy_worker)
        killer.start()
        summary = run_fleet(inputs, out, client=client, progress=False, log=lambda msg: None)
        killer.join()
        warm = client.run(warm_up_count)
    assert killed.get("tasks"), "no worker was killed while running a task"
    rows = read_results(out)
    assert sorted(r["set_key"] for r in rows) == units and summary.n_done == 4
    assert not [r for r in rows if r["verdict"] == "error"]
    assert killed["pid"] not in {r["pid"] for r in rows}     # the killed worker's set was finished elsewhere
    assert set(warm.values()) == {1}                          # one kernel warm-up per (restarted) worker
    before = {r["set_key"]: r for r in read_results(fleet_results)}
    for r in rows:
        assert r["effect"] == before[r["set_key"]]["effect"]
        assert r["nrmse_after"] == pytest.approx(before[r["set_key"]]["nrmse_after"], rel=1e-9)
