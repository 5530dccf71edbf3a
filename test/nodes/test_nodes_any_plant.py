"""The node set for plants other than the wet clutch: topics from the plant's signals under its namespace, the
inputs played by the replay node, lock-stepped in sim time so that the live trace *is* Plant.simulate's."""
from __future__ import annotations

import re
import subprocess
import sys

import pytest

from ._nodes_support import REPO, START_TIMEOUT_S, node_env


def _hil(ros_domain, tmp_path, *args):
    return subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", *args, "--out", str(tmp_path / "hil")],
                          cwd=REPO, env=node_env(ros_domain), capture_output=True, text=True,
                          timeout=START_TIMEOUT_S + 180)


@pytest.mark.parametrize("plant, profile, duration, outputs", [
    ("amt_actuator", "engage", "0.6", ["p_cyl", "x_piston"]),
    ("shift_hydraulics", "upshift_123", "1.2", ["p_LR", "p_2ND", "p_UD", "p_OD", "p_line"]),
])
def test_sim_time_node_set_of_another_plant_equals_the_offline_simulation(ros_domain, tmp_path, plant, profile,
                                                                          duration, outputs):
    res = _hil(ros_domain, tmp_path, "--plant", plant, "--sim-time", "--scenario", "profile", profile,
               "--duration", duration)
    assert res.returncode == 0, res.stdout + res.stderr
    n_expected = int(round(float(duration) * 1000)) + 1
    for name in outputs:
        m = re.search(rf"^{name}: (\d+) samples", res.stdout, re.M)
        assert m and int(m.group(1)) >= n_expected, res.stdout
    m = re.search(r"worst ([0-9.]+) %", res.stdout)
    assert m, res.stdout
    assert float(m.group(1)) < 0.01, res.stdout  # NRMSE live vs offline, percent
    header = (tmp_path / "hil" / "hil_outputs.csv").read_text().splitlines()
    cols = next(ln for ln in header if not ln.startswith("#")).split(",")
    assert cols[0] == "time_s" and all(any(c.startswith(name + "_") for c in cols) for name in outputs)


def test_other_plants_refuse_the_wet_clutch_scenarios_in_one_line(ros_domain, tmp_path):
    res = _hil(ros_domain, tmp_path, "--plant", "amt_actuator", "--scenario", "shift")
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stderr
    err = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(err) == 1 and "amt_actuator" in err[0] and "profile NAME" in err[0], res.stderr
    res = _hil(ros_domain, tmp_path, "--plant", "shift_hydraulics", "--scenario", "profile", "nope")
    assert res.returncode == 2 and "upshift_123" in res.stderr and "Traceback" not in res.stderr, res.stderr


def test_the_can_bridge_refuses_a_plant_without_frames(ros_domain, tmp_path):
    cfg = tmp_path / "amt.yaml"
    cfg.write_text("plant: amt_actuator\n")
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros.nodes.can_bridge_node", "--ros-args", "-p",
                          f"config_path:={cfg}", "-p", "interface:=virtual", "-p", "channel:=t"], cwd=REPO,
                         env=node_env(ros_domain), capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr, res.stdout + res.stderr
    assert "wet clutch only" in res.stdout + res.stderr and "amt_actuator" in res.stdout + res.stderr


def test_the_recorder_records_another_plants_node_set_by_plant_id(ros_domain, tmp_path):
    """`recorder` with plant:=shift_hydraulics subscribes that plant's topics; rosbags reads the file back."""
    import signal
    import time
    from pathlib import Path

    from rosbags.highlevel import AnyReader

    out = tmp_path / "shift.mcap"
    rec = subprocess.Popen([sys.executable, "-m", "clutch_sim_ros.nodes.recorder_node", "--ros-args", "-p",
                            f"out:={out}", "-p", "plant:=shift_hydraulics"], cwd=REPO, env=node_env(ros_domain),
                           stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        time.sleep(2.0)
        # the plant waits for the recorder's readers too: best-effort samples before they match would be lost
        res = _hil(ros_domain, tmp_path, "--plant", "shift_hydraulics", "--sim-time", "--scenario", "profile",
                   "upshift_123", "--duration", "1.0", "--wait-subscribers", "1")
        assert res.returncode == 0, res.stdout + res.stderr
        time.sleep(1.0)
    finally:
        rec.send_signal(signal.SIGINT)
        _, err = rec.communicate(timeout=60)
    assert rec.returncode == 0, err
    counts: dict[str, int] = {}
    with AnyReader([Path(out)]) as reader:
        for conn, _, raw in reader.messages():
            counts[conn.topic] = counts.get(conn.topic, 0) + 1
            if conn.topic == "/shift/clutch_2nd/pressure":
                assert reader.deserialize(raw, conn.msgtype).fluid_pressure >= 0.0
    for topic in ("/shift/clutch_lr/pressure", "/shift/clutch_2nd/pressure", "/shift/line_pressure",
                  "/shift/clutch_ud/duty"):
        assert counts.get(topic, 0) >= 900, counts
    # the driver holds its first command until the recorder matched its topics too (--wait-subscribers): the
    # commands are as complete as the plant's outputs (before: 675 duty commands against 990 pressures)
    for c in ("lr", "2nd", "ud", "od"):
        assert counts.get(f"/shift/clutch_{c}/duty", 0) >= 0.97 * counts["/shift/clutch_2nd/pressure"], counts
