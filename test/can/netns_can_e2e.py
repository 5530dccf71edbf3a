"""Driver of the cross-process CAN test; runs *inside* the private network namespace the test creates.

    python test/can/netns_can_e2e.py INTERFACE CHANNEL LOG_DIR OUT_JSON

Starts, each as its own process with its default executor: valve_plant (wall clock), can_bridge and
tcu_controller (`transport: can`, a 5 bar shift) on the python-can bus INTERFACE/CHANNEL (udp_multicast over
the namespace's loopback), and records from a probe node: every /clutch/current_applied (DDS source timestamp),
every /diagnostics status of the bridge and the TCU, the clutch pressure. Once the loop is closed over CAN it
stops the TCU (SIGSTOP), lets test/can/can_fault_injector.py (a third process) play a corrupted CRC, a frozen
alive counter and a silent bus, resumes the TCU (SIGCONT) and records the recovery. Everything observed goes to
OUT_JSON (system-clock ns); the test makes the assertions.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
sys.path.insert(0, REPO)

from clutch_sim_ros.procs import stop_processes  # noqa: E402

START_TIMEOUT_S = 240.0
TARGET_PA = 5.0e5
PHASE_S = 1.5
RECOVERY_S = 3.0
CMD_TIMEOUT_CYCLES = 10


def spawn(module: str, params: dict[str, str], log_dir: str) -> subprocess.Popen:
    cmd = [sys.executable, "-m", f"clutch_sim_ros.nodes.{module}", "--ros-args"]
    for k, v in params.items():
        cmd += ["-p", f"{k}:={v}"]
    log = open(os.path.join(log_dir, f"{module}.log"), "w")
    return subprocess.Popen(cmd, cwd=REPO, stdout=log, stderr=subprocess.STDOUT)


def main(interface: str, channel: str, log_dir: str, out_json: str) -> int:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from std_msgs.msg import Float64

    from clutch_sim_ros import topics
    from clutch_sim_ros.nodes._common import DIAG_QOS, level_of

    # a loaded CI machine: a 100 ms command timeout (10 cycles) so that only the injected faults time out, and
    # 100 Hz measurements, which the TCU's 10 ms cycle and this probe can follow; the TCU has no integrator: the
    # SIGSTOP leaves a gap in its time that a PI would integrate (the bridge's reaction is under test, not the PI)
    procs = {
        "plant": spawn("plant_node", {"watchdog_timeout_s": "0.5", "publish_every": "10"}, log_dir),
        "bridge": spawn("can_bridge_node", {"interface": interface, "channel": channel,
                                            "cmd_timeout_cycles": str(CMD_TIMEOUT_CYCLES)}, log_dir),
        "tcu": spawn("controller_node", {"transport": "can", "can_interface": interface, "can_channel": channel,
                                         "can_cycle_s": "0.01", "auto_shift_target_Pa": repr(TARGET_PA),
                                         "auto_shift_delay_s": "0.2", "ki_A_per_Pa_s": "0.0"}, log_dir),
    }
    rclpy.init()
    node = rclpy.create_node("can_e2e_probe")
    ex = SingleThreadedExecutor()  # MessageInfo callbacks: fine with this executor
    ex.add_node(node)
    obs: dict[str, list] = {"applied": [], "bridge": [], "tcu": [], "phases": []}

    def on_applied(msg: Float64, info) -> None:
        obs["applied"].append((info["source_timestamp"], msg.data))

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            key = "bridge" if st.name.endswith("CAN bridge") else "tcu" if st.name.endswith("tcu") else None
            if key:
                stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                obs[key].append({"t": stamp, "level": level_of(st), "message": st.message,
                                 "values": {kv.key: kv.value for kv in st.values}})

    deep = QoSProfile(depth=5000, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(Float64, topics.CURRENT_APPLIED, on_applied, deep)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, DIAG_QOS)

    def spin_for(seconds: float) -> None:
        t_end = time.monotonic() + seconds
        while time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.005)

    def loop_closed() -> bool:
        return bool(obs["tcu"]) and float(obs["tcu"][-1]["values"]["pressure_Pa"]) > 0.9 * TARGET_PA

    injector = None
    try:
        t_end = time.monotonic() + START_TIMEOUT_S
        # the probe's own subscriptions match the plant's and the bridge's publishers independently of the loop
        # closing (DDS discovery: runs had the loop closed with no applied current, or no bridge diagnostics at
        # 1 Hz, seen by the end of the nominal phase): the phase starts once the probe sees all three
        while not (loop_closed() and obs["applied"] and obs["bridge"]):
            if time.monotonic() > t_end or any(p.poll() is not None for p in procs.values()):
                missing = [w for w, ok in (("the loop closing over CAN", loop_closed()),
                                           ("the applied current", obs["applied"]),
                                           ("the bridge's diagnostics", obs["bridge"])) if not ok]
                obs["error"] = "the probe never saw " + ", ".join(missing)
                return 0
            ex.spin_once(timeout_sec=0.01)
        spin_for(PHASE_S)
        obs["phases"].append(["nominal", obs["applied"][0][0], time.time_ns()])
        injector = subprocess.Popen([sys.executable, os.path.join(HERE, "can_fault_injector.py"), interface, channel,
                                     str(PHASE_S)], cwd=REPO, stdout=subprocess.PIPE, text=True)
        assert injector.stdout.readline().strip() == "captured", "fault injector saw no TCU frame"
        procs["tcu"].send_signal(signal.SIGSTOP)  # the TCU goes silent; the injector takes over the bus
        os.set_blocking(injector.stdout.fileno(), False)
        while injector.poll() is None:
            spin_for(0.05)
            for line in injector.stdout.readlines():
                name, start, end = line.split()[1:]
                obs["phases"].append([name, int(start), int(end)])
        for line in injector.stdout.readlines():
            name, start, end = line.split()[1:]
            obs["phases"].append([name, int(start), int(end)])
        procs["tcu"].send_signal(signal.SIGCONT)
        t_resume = time.time_ns()
        spin_for(RECOVERY_S)
        obs["phases"].append(["recovery", t_resume, time.time_ns()])
        # drain: this probe may lag behind the 100 Hz stream on a loaded machine
        t_drain = time.monotonic() + 30.0
        while obs["applied"][-1][0] < obs["phases"][-1][2] and time.monotonic() < t_drain:
            ex.spin_once(timeout_sec=0.01)
        spin_for(1.2)  # one more periodic /diagnostics of the bridge
        obs["injector_rc"] = injector.returncode
    finally:
        procs["tcu"].send_signal(signal.SIGCONT)
        stop_processes([*procs.values(), *([injector] if injector else [])])
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown()
        obs["returncodes"] = {k: p.returncode for k, p in procs.items()}
        with open(out_json, "w") as fh:
            json.dump(obs, fh)
    return 0


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:5]))
