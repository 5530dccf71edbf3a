"""The TCU bus across processes: valve_plant, can_bridge and tcu_controller (`transport: can`) each as its own
process with its default executor, on a python-can `udp_multicast` bus inside a private network namespace
(loopback only), with E2E faults from a third process (test/can/can_fault_injector.py): a corrupted CRC, a frozen
alive counter, a silent TCU. Checked on /diagnostics and on the plant's applied current. The processes are run
by test/can/netns_can_e2e.py inside the namespace; this test makes the assertions on what it recorded."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from clutch_sim_ros.io.benchlog import read_bench_csv

from .can_fault_injector import INJECTED_SETPOINT_A

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
# loopback up with multicast, and the IPv4 multicast range routed to it: the bus never leaves the namespace
NETNS_SETUP = "ip link set lo up multicast on && ip route add 224.0.0.0/4 dev lo"
CHANNEL = "239.74.163.2"
SAFE_STATE_SETTLE_S = 0.5  # command timeout (0.1 s) + bridge tick + plant step, with room for a loaded machine


def _namespace_problem() -> str | None:
    for tool in ("unshare", "ip"):
        if shutil.which(tool) is None:
            return f"'{tool}' not found"
    res = subprocess.run(["unshare", "-rn", "sh", "-c", NETNS_SETUP], capture_output=True, text=True)
    if res.returncode != 0:
        return f"no private network namespace here (unshare -rn: {res.stderr.strip() or res.returncode})"
    return None


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    problem = _namespace_problem()
    if problem:
        pytest.skip(problem)
    out = tmp_path_factory.mktemp("can_e2e")
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", PYTHONUNBUFFERED="1",
               PYTHONPATH=REPO + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else ""))
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    cmd = f"{NETNS_SETUP} && exec {sys.executable} {os.path.join(HERE, 'netns_can_e2e.py')} udp_multicast " \
          f"{CHANNEL} {out} {out / 'observed.json'}"
    res = subprocess.run(["unshare", "-rn", "sh", "-c", cmd], cwd=REPO, env=env, capture_output=True, text=True,
                         timeout=900)
    logs = "".join(f"\n--- {name}\n" + (out / name).read_text()[-3000:] for name in sorted(os.listdir(out))
                   if name.endswith(".log"))
    assert res.returncode == 0, res.stdout + res.stderr + logs
    obs = json.loads((out / "observed.json").read_text())
    assert "error" not in obs, obs["error"] + logs
    obs["logs"] = logs
    obs["phase"] = {name: (start, end) for name, start, end in obs["phases"]}
    return obs


def _applied(obs, start: int, end: int) -> list[float]:
    return [v for t, v in obs["applied"] if start <= t <= end]


def _bridge_before(obs, t: int) -> dict:
    before = [d for d in obs["bridge"] if d["t"] <= t]
    return before[-1]["values"] if before else {}


def _bridge_after(obs, t: int) -> dict:
    after = [d for d in obs["bridge"] if d["t"] >= t]
    assert after, "no bridge diagnostics after the phase"
    return after[0]["values"]


def test_loop_closes_over_the_cross_process_bus(run):
    start, end = run["phase"]["nominal"]
    tcu = [d for d in run["tcu"] if d["t"] <= end]
    assert tcu and float(tcu[-1]["values"]["pressure_Pa"]) > 4.5e5, "the TCU got VALID pressure feedback over CAN"
    assert int(_bridge_before(run, end)["commands_accepted"]) > 0
    assert any(v > 0.3 for v in _applied(run, start, end)), "the plant applied the TCU's current"
    assert run["returncodes"] == {"plant": 0, "bridge": 0, "tcu": 0}, run["logs"]
    assert run["injector_rc"] == 0


def test_no_faulty_frame_ever_reaches_the_plant(run):
    assert all(abs(v - INJECTED_SETPOINT_A) > 1e-6 for _, v in run["applied"])


@pytest.mark.parametrize("phase, counter", [("crc", "dropped_crc"), ("frozen", "dropped_counter_repeat"),
                                            ("silent", None)])
def test_fault_puts_the_plant_in_the_safe_state(run, phase, counter):
    start, end = run["phase"][phase]
    if counter:
        assert int(_bridge_after(run, end)[counter]) > int(_bridge_before(run, start).get(counter, 0)), \
            f"{counter} counted during the {phase} phase"
    settled = _applied(run, start + int(SAFE_STATE_SETTLE_S * 1e9), end)
    assert all(v == 0.0 for v in settled), f"{phase}: applied current {sorted(set(settled))} (safe state 0 A)"
    timed_out = [d for d in run["bridge"] if start <= d["t"] <= end + 1_000_000_000]
    assert any(d["level"] == 2 and "timeout" in d["message"] and d["values"]["driver_state"] == "SAFE_STATE"
               for d in timed_out), [d["message"] for d in timed_out]


def test_every_fault_window_saw_the_plant(run):
    """The safe-state checks above are not vacuous: applied-current samples inside the settled fault windows."""
    n = sum(len(_applied(run, s + int(SAFE_STATE_SETTLE_S * 1e9), e)) for s, e in
            (run["phase"][p] for p in ("crc", "frozen", "silent")))
    assert n >= 3, n


def test_valid_commands_return_after_the_faults(run):
    start, end = run["phase"]["recovery"]
    silent_end = run["phase"]["silent"][1]
    later = [d for d in run["bridge"] if d["t"] >= start]
    assert any(d["values"]["driver_state"] == "ACTIVE" for d in later), [d["message"] for d in later]
    assert int(later[-1]["values"]["commands_accepted"]) > int(_bridge_before(run, silent_end)["commands_accepted"])
    assert any(v > 0.3 for v in _applied(run, start, end)), "the TCU's current applied again"


def test_hil_scenario_can_shift_over_the_cross_process_bus(tmp_path):
    """`clutch-sim hil --scenario can`: plant, can_bridge and the TCU on the bus as separate processes."""
    problem = _namespace_problem()
    if problem:
        pytest.skip(problem)
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST",
               PYTHONPATH=REPO + (os.pathsep + os.environ["PYTHONPATH"] if os.environ.get("PYTHONPATH") else ""))
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    import yaml

    # the shipped parameter file with the loaded-CI margins of the test above: a 100 ms bridge timeout and the
    # plant's second-line watchdog at 0.5 s, so that only a stopped process, not a busy machine, times out
    params = yaml.safe_load(open(os.path.join(REPO, "config", "hil.yaml"), encoding="utf-8"))
    params["valve_plant"]["ros__parameters"]["watchdog_timeout_s"] = 0.5
    params["can_bridge"] = {"ros__parameters": {"cmd_timeout_cycles": 10}}
    # and a P + feed-forward TCU: the PI integrates a starved TCU cycle as one long step and winds up (seen
    # here: 0 -> 10 bar -> 0); without it the map's offset stays (seen: 5.9 bar for 5 bar), inside the band below
    params["tcu_controller"]["ros__parameters"]["ki_A_per_Pa_s"] = 0.0
    (tmp_path / "hil.yaml").write_text(yaml.safe_dump(params))
    out = tmp_path / "hil"
    cmd = f"{NETNS_SETUP} && exec {sys.executable} -m clutch_sim_ros hil --scenario can --can-bus " \
          f"udp_multicast:{CHANNEL} --duration 5 --target-bar 5 --params {tmp_path / 'hil.yaml'} --out {out}"
    res = subprocess.run(["unshare", "-rn", "sh", "-c", cmd], cwd=REPO, env=env, capture_output=True, text=True,
                         timeout=900)
    # exit 1 is hil's ±5 % check at the end (the P-only offset, or a host loaded enough to starve a process for
    # 0.5 s, seen here at load 19 on 2 vCPUs); what is under test is that the loop closes over the
    # cross-process bus: 0.2 s or more of the trace within ±25 % of the target
    assert res.returncode in (0, 1) and "hil: error" not in res.stderr, res.stdout + res.stderr
    trace = read_bench_csv(str(out / "hil_pressure.csv"), required=("time_s", "p_clutch_Pa"))
    near = np.abs(trace.p_clutch - 5.0e5) < 0.25 * 5.0e5
    assert np.sum(np.diff(trace.t)[near[1:]]) >= 0.2, res.stdout
    assert sorted(n for n in os.listdir(out / "logs") if n.endswith(".log")) == [
        "can_bridge_node.log", "controller_node.log", "plant_node.log"]
    assert "transport can" in (out / "logs" / "controller_node.log").read_text()


def test_hil_scenario_can_rejects_sim_time_in_one_line():
    res = subprocess.run([sys.executable, "-m", "clutch_sim_ros", "hil", "--scenario", "can", "--sim-time"], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "--sim-time" in res.stderr, res.stderr
