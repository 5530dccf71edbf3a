"""`clutch-sim hil`: a short sim-time shift end to end (separate processes), clean shutdown, bad input."""
from __future__ import annotations

import os
import subprocess
import sys

from clutch_sim_ros.io.benchlog import read_bench_csv

from ._nodes_support import REPO, START_TIMEOUT_S, node_env


def _children_of(marker: str) -> list[str]:
    """Command lines of live processes that mention `marker` (the node processes get their params file there)."""
    found = []
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/cmdline", "rb") as fh:
                cmd = fh.read().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        if marker in cmd and "clutch_sim_ros.nodes" in cmd:
            found.append(cmd)
    return found


def test_hil_sim_time_shift_summary_output_and_no_orphans(ros_domain, tmp_path):
    out = tmp_path / "hil"
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", "--sim-time", "--duration", "1.0",
                          "--scenario", "shift", "--target-bar", "4", "--out", str(out)], cwd=REPO,
                         env=node_env(ros_domain), capture_output=True, text=True, timeout=START_TIMEOUT_S + 60)
    assert res.returncode == 0, res.stdout + res.stderr
    assert "target reached" in res.stdout and "samples received" in res.stdout
    trace = read_bench_csv(str(out / "hil_pressure.csv"), required=("time_s", "p_clutch_Pa"))
    assert trace.t.size > 800 and abs(trace.p_clutch[-1] - 4.0e5) < 0.02 * 4.0e5
    assert (out / "summary.txt").read_text().startswith("samples received")
    assert sorted(os.listdir(out / "logs")) == ["controller_node.log", "plant_node.log", "tcu_controller.params.yaml",
                                                "valve_plant.params.yaml"]
    assert _children_of(str(out)) == [], "node processes outlived clutch-sim hil"


def test_hil_bad_scenario_is_one_line_exit_2(ros_domain):
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", "--scenario", "drift"], cwd=REPO,
                         env=node_env(ros_domain), capture_output=True, text=True, timeout=120)
    assert res.returncode == 2
    assert res.stderr.count("\n") == 1 and "--scenario" in res.stderr


def test_hil_start_timeout_is_one_line_naming_the_silent_nodes_and_leaves_no_orphans(ros_domain, tmp_path):
    """No first sample within --start-timeout (1 s: the plant's imports alone take longer): exit 1, one line that
    says which nodes have not logged yet, and every node stopped."""
    out = tmp_path / "hil"
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", "--sim-time", "--duration", "1.0",
                          "--start-timeout", "1", "--out", str(out)], cwd=REPO,
                         env=node_env(ros_domain), capture_output=True, text=True, timeout=START_TIMEOUT_S + 60)
    assert res.returncode == 1, res.stdout + res.stderr
    assert res.stderr.count("\n") == 1 and "no clutch pressure within 1 s" in res.stderr, res.stderr
    assert "not logged yet: plant_node" in res.stderr or "every node has logged" in res.stderr, res.stderr
    assert "--start-timeout" in res.stderr
    assert _children_of(str(out)) == [], "node processes outlived clutch-sim hil"


def test_hil_bad_start_timeout_fails_before_starting_nodes(ros_domain, tmp_path):
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", "--start-timeout", "0", "--out",
                          str(tmp_path / "hil")], cwd=REPO, env=node_env(ros_domain), capture_output=True, text=True,
                         timeout=120)
    assert res.returncode == 2 and "--start-timeout" in res.stderr and res.stderr.count("\n") == 1, res.stderr
    assert not (tmp_path / "hil").exists()


def test_hil_bad_replay_log_fails_before_starting_nodes(ros_domain, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("time_s,current_cmd_A\n0.0,0.1\n")
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", "--scenario", "replay", str(bad)], cwd=REPO,
                         env=node_env(ros_domain), capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and str(bad) in res.stderr and res.stderr.count("\n") == 1, res.stderr


def test_hil_ctrl_c_stops_every_node(ros_domain, tmp_path):
    """SIGINT (Ctrl-C) during a wall-clock run: summary, exit 130, and no node process left behind."""
    import signal
    import time

    out = tmp_path / "hil"
    proc = subprocess.Popen([sys.executable, "-m", "clutch_sim_ros", "hil", "--duration", "300", "--scenario", "shift",
                             "--out", str(out)], cwd=REPO, env=node_env(ros_domain), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    try:
        plant_log = out / "logs" / "plant_node.log"
        t_end = time.monotonic() + START_TIMEOUT_S
        while time.monotonic() < t_end and proc.poll() is None:
            if plant_log.exists() and "commands back" in plant_log.read_text():
                break  # plant and TCU are in the loop
            time.sleep(0.2)
        assert proc.poll() is None, "hil ended early"
        assert _children_of(str(out)), "no node processes running"
        proc.send_signal(signal.SIGINT)
        stdout, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, stdout
    assert "interrupted (Ctrl-C)" in stdout
    assert _children_of(str(out)) == [], "node processes outlived clutch-sim hil"


def test_hil_sim_time_replay_live_nrmse_equals_the_offline_simulation(ros_domain, tmp_path):
    """Paired by the log's own time, the live plant-vs-bench NRMSE is the offline one (plant reference §7)."""
    import re

    import numpy as np

    from clutch_sim_ros.analysis.metrics import nrmse
    from clutch_sim_ros.core.params import load_config
    from clutch_sim_ros.core.plant import Inputs, Plant
    from clutch_sim_ros.io.benchlog import read_log

    log_path = os.path.join(REPO, "bags", "step_630mA_10bar.csv")
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", "--sim-time", "--duration", "2.05",
                          "--scenario", "replay", log_path, "--out", str(tmp_path / "hil")], cwd=REPO,
                         env=node_env(ros_domain), capture_output=True, text=True, timeout=START_TIMEOUT_S + 120)
    assert res.returncode == 0, res.stdout + res.stderr
    m = re.search(r"live NRMSE plant vs bench p_clutch ([0-9.]+) % over (\d+) of (\d+) samples", res.stdout)
    assert m, res.stdout
    live, paired, total = float(m.group(1)) / 100, int(m.group(2)), int(m.group(3))
    assert "alignment: by log time" in res.stdout
    log = read_log(log_path)
    assert total == log.t.size and paired >= 0.95 * total, res.stdout
    cfg = load_config()
    sim = Plant(cfg).simulate(Inputs.make(log.t, log.current_cmd, log.supply_setpoint(cfg.params.p_s_nominal)))
    offline = nrmse(log.p_clutch, sim.p_clutch)
    assert abs(live - offline) < 0.0005, f"live {100 * live:.3f} % vs offline {100 * offline:.3f} %"
    assert np.isfinite(offline) and offline < 0.01  # the bundled nominal log: sensor noise only
