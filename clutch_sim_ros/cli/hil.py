"""`clutch-sim hil`: bring up the HIL node set as separate processes, run a scenario, summarise, shut down.

    clutch-sim hil --sim-time --duration 3 --scenario shift
    clutch-sim hil --scenario replay bags/step_630mA.csv --out hil_out
    clutch-sim hil --plant shift_hydraulics --sim-time --scenario profile upshift_123 --duration 3.5

The nodes are started as `python -m clutch_sim_ros.nodes.<node> --ros-args --params-file config/hil.yaml ...`
(the same parameter file `launch/clutch_hil.launch.py` uses); a monitor node in this process records the
clutch pressure. At the end, or on Ctrl-C, every child gets SIGINT, then SIGTERM, then SIGKILL (with
timeouts), so none outlives the command.
"""
from __future__ import annotations

import argparse
import contextlib
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from typing import Callable

from ..procs import stop_processes

__all__ = ["register", "run", "default_params_file"]

# the default start-up budget: a cold start (numba caches loaded or compiled, rclpy, DDS discovery) takes 5-10 s
# alone and has taken over 120 s beside a full test run on these 2 cores
START_TIMEOUT_S = 600.0
WAIT_NOTE_EVERY_S = 30.0  # while waiting for the first sample, a line every this many seconds


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("hil", help="bring up plant + TCU (+ replay) as ROS 2 processes and run a scenario",
                       description="Start valve_plant, tcu_controller and/or bench_replay as separate processes over "
                                   "DDS (loopback only), run a scenario, print a summary and shut everything down.")
    p.add_argument("--config", help="model YAML for the plant (default: bundled config/valve_clutch.yaml)")
    p.add_argument("--plant", help="plant id (default: the model YAML's, else valve_clutch); other plants than the "
                                   "wet clutch run the scenarios 'replay LOG' and 'profile NAME'")
    p.add_argument("--params", help="ROS parameter file (default: config/hil.yaml)")
    p.add_argument("--duration", type=float, default=3.0, help="scenario length [s] (sim or wall time; default 3)")
    p.add_argument("--sim-time", action="store_true",
                   help="sim time: the plant publishes /clock and lock-steps to its input (deterministic)")
    p.add_argument("--scenario", nargs="+", default=["shift"], metavar="NAME",
                   help="'shift' (TCU shift to --target-bar), 'can' (the same shift with the TCU on the CAN bus "
                        "--can-bus, through can_bridge; wall clock), 'replay LOG' (the log drives the plant) or "
                        "'profile NAME' (one of the plant's input programmes drives it, e.g. upshift_123)")
    p.add_argument("--can-bus", default="socketcan:vcan0", metavar="INTERFACE:CHANNEL",
                   help="scenario can: the python-can bus of the TCU and the bridge (default socketcan:vcan0; "
                        "udp_multicast:239.74.163.2 crosses processes without a CAN kernel, but sends multicast: "
                        "use it inside a network namespace)")
    p.add_argument("--target-bar", type=float, default=5.0, help="shift target [bar] (default 5)")
    p.add_argument("--shift-at", type=float, default=0.2, help="shift start after the first sample [s]")
    p.add_argument("--rate", type=float, default=1.0, help="replay speed (wall clock; default 1x)")
    p.add_argument("--realtime-priority", type=int, default=None, metavar="N",
                   help="wall clock: run the plant under SCHED_FIFO priority N and the TCU at N-1 (1-98; needs "
                        "CAP_SYS_NICE)")
    p.add_argument("--out", help="directory for hil_pressure.csv, summary.txt and the node logs")
    p.add_argument("--start-timeout", type=float, default=START_TIMEOUT_S, metavar="S",
                   help=f"fail when no first sample arrives within S seconds of the start (default {START_TIMEOUT_S:g}; "
                        f"a line every {WAIT_NOTE_EVERY_S:g} s says which node has not logged yet)")
    p.add_argument("--wait-subscribers", type=int, default=0, metavar="N",
                   help="N more subscribers of the plant's outputs (and, with a log or profile driving it, of the "
                        "commands) to wait for before the first step (e.g. 1 for a `recorder` started beside it: "
                        "samples sent before a reader matches are lost)")
    p.set_defaults(func=run)


def default_params_file() -> str:
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    cand = os.path.join(here, "config", "hil.yaml")
    if os.path.isfile(cand):
        return cand
    try:
        from ament_index_python.packages import get_package_share_directory

        return os.path.join(get_package_share_directory("clutch_sim_ros"), "config", "hil.yaml")
    except Exception:  # not installed as an ament package either
        return cand


def _child_env() -> dict[str, str]:
    env = dict(os.environ)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env["PYTHONUNBUFFERED"] = "1"
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    return env


class _Children:
    """The node processes; `stop()` escalates SIGINT -> SIGTERM -> SIGKILL."""

    def __init__(self, log_dir: str):
        self.log_dir = log_dir
        self.procs: dict[str, subprocess.Popen] = {}

    def start(self, module: str, node_name: str, params_file: str, params: dict[str, object]) -> subprocess.Popen:
        """Start a node with the parameter file and `params` on top of its section.

        rcl gives a --params-file precedence over -p, so the overrides are merged into a copy of the file.
        """
        import yaml

        from ..errors import ConfigError

        try:
            with open(params_file, encoding="utf-8") as fh:
                doc = yaml.safe_load(fh) or {}
        except yaml.YAMLError as exc:
            raise ConfigError(f"{params_file}: not valid YAML ({exc.__class__.__name__})") from None
        if not isinstance(doc, dict):
            raise ConfigError(f"{params_file}: expected a mapping of node names to ros__parameters")
        key = next((k for k in (node_name, "/" + node_name) if k in doc), node_name)
        section = doc.setdefault(key, {}).setdefault("ros__parameters", {})
        section.update(params)
        merged = os.path.join(self.log_dir, f"{node_name}.params.yaml")
        with open(merged, "w", encoding="utf-8") as fh:
            yaml.safe_dump(doc, fh, sort_keys=False)
        cmd = [sys.executable, "-m", f"clutch_sim_ros.nodes.{module}", "--ros-args", "--params-file", merged]
        log = open(os.path.join(self.log_dir, f"{module}.log"), "w")
        proc = subprocess.Popen(cmd, env=_child_env(), stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        log.close()
        self.procs[module] = proc
        return proc

    def failed(self) -> str | None:
        for name, p in self.procs.items():
            if p.poll() not in (None, 0):
                return f"{name} exited with code {p.returncode}: {self.tail(name)}"
        return None

    def tail(self, name: str) -> str:
        try:
            with open(os.path.join(self.log_dir, f"{name}.log")) as fh:
                lines = [ln.strip() for ln in fh if ln.strip()]
            return lines[-1] if lines else "(no output)"
        except OSError:
            return "(no log)"

    def silent_text(self) -> str:
        """Which running nodes have written nothing to their logs yet (still importing, loading numba caches)."""
        silent = [name for name in self.procs if self.tail(name) in ("(no output)", "(no log)")]
        return f"not logged yet: {', '.join(silent)}" if silent else "every node has logged"

    def stop(self) -> None:
        stop_processes(self.procs.values())


def run(args: argparse.Namespace) -> int:
    from ..core.params import load_config
    from ..errors import ConfigError

    if args.config and not os.path.isfile(args.config):
        raise ConfigError(f"{args.config}: model config not found")
    cfg = load_config(args.config, plant=args.plant)
    _start_timeout(args)  # a bad budget fails here, before anything starts
    if cfg.plant_id != "valve_clutch" or args.scenario[0] == "profile":
        return _run_any_plant(args, cfg)
    scen = args.scenario
    if scen[0] in ("shift", "can") and len(scen) == 1:
        log_path = None
        if scen[0] == "can":
            if args.sim_time:
                raise ConfigError("--scenario can runs in wall clock: the TCU and the bridge keep their own CAN "
                                  "cycles (drop --sim-time)")
            if ":" not in args.can_bus or not all(args.can_bus.split(":", 1)):
                raise ConfigError(f"--can-bus must be INTERFACE:CHANNEL, got {args.can_bus!r}")
    elif scen[0] == "replay" and len(scen) == 2:
        log_path = scen[1]
        from ..io.benchlog import read_log

        read_log(log_path)  # a bad log fails here, in one line, before anything starts
    else:
        raise ConfigError(f"--scenario must be 'shift', 'can' or 'replay LOG', got {' '.join(scen)!r}")
    if not (0.05 <= args.duration <= 3600):
        raise ConfigError(f"--duration must be within 0.05..3600 s, got {args.duration}")
    if not (0.0 < args.target_bar <= 25.0):
        raise ConfigError(f"--target-bar must be within (0, 25] bar, got {args.target_bar}")
    params_file = args.params or default_params_file()
    if not os.path.isfile(params_file):
        raise ConfigError(f"{params_file}: parameter file not found")
    if args.config and not os.path.isfile(args.config):
        raise ConfigError(f"{args.config}: model config not found")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

    return _with_node_processes(args, lambda children: _run_scenario(args, log_path, params_file, children))


def _with_node_processes(args: argparse.Namespace, scenario) -> int:
    """Run `scenario(children)` with Ctrl-C and SIGTERM as KeyboardInterrupt; every child is stopped after."""
    tmp = None
    if args.out:
        log_dir = os.path.join(args.out, "logs")
        os.makedirs(log_dir, exist_ok=True)
    else:
        tmp = tempfile.TemporaryDirectory(prefix="clutch_hil_")
        log_dir = tmp.name
    children = _Children(log_dir)

    def _terminate(signum, frame):  # SIGTERM: clean up like Ctrl-C
        raise KeyboardInterrupt

    # Ctrl-C must raise KeyboardInterrupt here: importing rclpy replaces the process's C-level SIGINT handler,
    # so import it first and then (re)install Python's handlers
    import rclpy  # noqa: F401

    old = {signal.SIGINT: signal.signal(signal.SIGINT, signal.default_int_handler),
           signal.SIGTERM: signal.signal(signal.SIGTERM, _terminate)}
    try:
        return scenario(children)
    finally:
        children.stop()
        for sig, handler in old.items():
            signal.signal(sig, handler)
        if tmp is not None:
            tmp.cleanup()


def _live_comparison(bench_t, bench_p, t, p, log_path: str, rate: float, sim: bool) -> str:
    """Plant vs bench NRMSE (plant reference §7) over the first pass of the log, the samples paired by the log's
    own time: each bench sample is stamped with the replay's start + t_log / rate, the plant's samples with
    their step time on the same clock, so a sample is compared with the plant at the same instant."""
    import numpy as np

    from ..analysis.metrics import nrmse
    from ..io.benchlog import read_log

    log = read_log(log_path)
    # by stamp, the first arrival of a stamp kept: a looping replay starts its next pass at the last sample's time
    bt, first = np.unique(bench_t, return_index=True)
    bp = bench_p[first]
    span = float(log.t[-1] - log.t[0]) / rate
    keep = (bt <= bt[0] + span + 1e-9) & (bt >= t[0] - 1e-9) & (bt <= t[-1] + 1e-9)
    if keep.sum() < 2 or np.ptp(bp[keep]) <= 0:
        return "live NRMSE: no bench samples within the plant's time"
    value = nrmse(bp[keep], np.interp(bt[keep], t, p))
    clock = "sim clock, lock-stepped" if sim else "wall clock (includes the DDS latency of the commands)"
    note = "" if sim or rate == 1.0 else f"; the log plays at {rate:g}x but the plant runs in real time"
    return (f"live NRMSE plant vs bench p_clutch {100 * value:.3f} % over {int(keep.sum())} of {log.t.size} samples "
            f"of the log's first pass; alignment: by log time (bench stamp = replay start + t_log / rate, {clock})"
            + note)


def _start_timeout(args: argparse.Namespace) -> float:
    from ..errors import ConfigError

    value = float(getattr(args, "start_timeout", START_TIMEOUT_S))
    if not (1.0 <= value <= 86400.0):
        raise ConfigError(f"--start-timeout must be within 1..86400 s, got {value:g}")
    return value


def _extra_subscribers(args: argparse.Namespace) -> int:
    from ..errors import ConfigError

    n = int(getattr(args, "wait_subscribers", 0) or 0)
    if not 0 <= n <= 50:
        raise ConfigError(f"--wait-subscribers must be 0..50, got {n}")
    return n


@contextlib.contextmanager
def _monitor(sim_clock: bool = False):
    """This command's own node on its own context and executor: (node, executor), torn down on exit. rclpy's
    signal handlers stay off: Ctrl-C is the watch loop's (`_watch`). `sim_clock`: the node's clock follows
    /clock (it stamps outputs without a header)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions

    ctx = rclpy.Context()
    rclpy.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("hil_monitor", context=ctx,
                             parameter_overrides=[Parameter("use_sim_time", Parameter.Type.BOOL, sim_clock)])
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    try:
        yield node, ex
    finally:
        ex.shutdown()
        node.destroy_node()
        rclpy.shutdown(context=ctx)


def _watch(ex, children: _Children, duration: float, sim: bool, first_seen: Callable[[], bool],
           last_stamp: Callable[[], float], each_spin: Callable[[float], None], what: str,
           start_timeout: float) -> tuple[str | None, bool]:
    """Spin the monitor until the scenario is over; returns (failure or None, interrupted).

    Over: in sim time when the plant has run `duration` of plant time (its last sample's stamp) or exited,
    then 0.5 s more for the last samples; in wall clock `duration` after the first sample. `each_spin(t)` runs
    after every spin (t: seconds since the start; it starts nodes that wait for others). A node that dies,
    or no first sample within `start_timeout`, is a failure; while it waits, a line every WAIT_NOTE_EVERY_S names
    the nodes that have not logged yet. Ctrl-C only sets a flag here: a
    KeyboardInterrupt raised inside rclpy's C++ take_message surfaces as a RuntimeError ("Unable to convert
    call argument"), not as an interrupt."""
    ctrl_c: list[bool] = []
    previous = signal.signal(signal.SIGINT, lambda *_: ctrl_c.append(True))
    failure = None
    try:
        t_start = time.monotonic()
        t_first = None
        next_note = WAIT_NOTE_EVERY_S
        while not ctrl_c:
            ex.spin_once(timeout_sec=0.02)
            failure = children.failed()
            if failure:
                break
            each_spin(time.monotonic() - t_start)
            if t_first is None:
                if first_seen():
                    t_first = time.monotonic()
                else:
                    waited = time.monotonic() - t_start
                    if waited > start_timeout:
                        failure = (f"no {what} within {start_timeout:g} s; {children.silent_text()} "
                                   f"(see {children.log_dir}; --start-timeout sets the budget)")
                        break
                    if waited >= next_note:
                        print(f"hil: waiting for the first {what}: {waited:.0f} s; {children.silent_text()}",
                              flush=True)
                        next_note += WAIT_NOTE_EVERY_S
                continue
            if sim:
                if children.procs["plant_node"].poll() is not None or last_stamp() >= duration - 1e-9:
                    t_end = time.monotonic() + 0.5
                    while time.monotonic() < t_end:
                        ex.spin_once(timeout_sec=0.02)
                    break
            elif time.monotonic() - t_first >= duration:
                break
    except KeyboardInterrupt:
        ctrl_c.append(True)
    finally:
        signal.signal(signal.SIGINT, previous)
    return failure, bool(ctrl_c)


def _run_scenario(args: argparse.Namespace, log_path: str | None, params_file: str, children: _Children) -> int:
    import numpy as np
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import FluidPressure

    from .. import topics
    from ..io.benchlog import write_csv
    from ..nodes._common import DIAG_QOS, level_of

    sim = bool(args.sim_time)
    target = args.target_bar * 1e5
    plant_params: dict[str, object] = {"use_sim_time": sim,
                                       "wait_for_subscribers": (1 if log_path else 2) + _extra_subscribers(args)}
    if args.config:
        plant_params["config_path"] = os.path.abspath(args.config)
    # the TCU one step below the plant: on a shared core the plant's tick must preempt the TCU's callback
    realtime = {} if args.realtime_priority is None else {"realtime_priority": max(int(args.realtime_priority) - 1, 0)}
    if args.realtime_priority is not None:
        plant_params["realtime_priority"] = int(args.realtime_priority)
    if sim:
        plant_params.update(lockstep=True, duration_s=float(args.duration))
    over_can = args.scenario[0] == "can"
    children.start("plant_node", "valve_plant", params_file, plant_params)
    if log_path is None:
        tcu = {"use_sim_time": sim, "auto_shift_target_Pa": target, "auto_shift_delay_s": float(args.shift_at),
               **realtime}
        if over_can:
            interface, channel = args.can_bus.split(":", 1)
            children.start("can_bridge_node", "can_bridge", params_file,
                           {"interface": interface, "channel": channel})
            tcu.update(transport="can", can_interface=interface, can_channel=channel, can_cycle_s=0.01)
        children.start("controller_node", "tcu_controller", params_file, tcu)
    replay_params = {"use_sim_time": sim, "log_path": os.path.abspath(log_path or ""), "drive_plant": True,
                     "rate": 1.0 if sim else float(args.rate), "loop": True,
                     "wait_for_bench_subscribers": 1}  # this command's monitor: it pairs plant and bench
    if log_path is not None and sim:
        children.start("replay_node", "bench_replay", params_file, replay_params)

    t_s: list[float] = []
    p_s: list[float] = []
    bench: list[float] = []
    bench_t: list[float] = []
    diag = {"watchdog_trips": 0, "deadline_misses": 0, "worst": 0}

    def on_p(msg: FluidPressure) -> None:
        t_s.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        p_s.append(msg.fluid_pressure)

    def on_bench(msg: FluidPressure) -> None:
        bench_t.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
        bench.append(msg.fluid_pressure)

    def on_diag(msg: DiagnosticArray) -> None:
        for st in msg.status:
            if st.name.endswith("plant"):
                vals = {kv.key: kv.value for kv in st.values}
                diag["watchdog_trips"] = int(vals.get("watchdog_trips", 0))
                diag["deadline_misses"] = int(vals.get("deadline_misses", 0))
                diag["worst"] = max(diag["worst"], level_of(st)) if vals.get("commands", "0") != "0" else diag["worst"]

    def start_replay(_t: float) -> None:
        if t_s and log_path is not None and not sim and "replay_node" not in children.procs:
            # wall clock: the log's first pass starts once the plant runs, so it can be compared
            children.start("replay_node", "bench_replay", params_file, replay_params)

    with _monitor() as (node, ex):
        deep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT)
        node.create_subscription(FluidPressure, topics.PRESSURE, on_p, deep)
        node.create_subscription(FluidPressure, topics.BENCH_PRESSURE, on_bench, deep)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diag, DIAG_QOS)
        print(f"hil: {'sim time (lockstep)' if sim else 'wall clock'}, scenario {' '.join(args.scenario)}, "
              f"{args.duration:g} s, ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}, logs {children.log_dir}",
              flush=True)
        failure, interrupted = _watch(
            ex, children, float(args.duration), sim,
            first_seen=lambda: bool(t_s) and (sim or log_path is None or bool(bench)),  # wall replay: its first
            last_stamp=lambda: t_s[-1], each_spin=start_replay, what="clutch pressure",
            start_timeout=_start_timeout(args))

    if failure:
        print(f"hil: error: {failure}", file=sys.stderr)
        return 1
    if not p_s:
        print("hil: interrupted before any sample" if interrupted else "hil: no samples received", file=sys.stderr)
        return 130 if interrupted else 1
    # sorted by stamp; a sample the lock-stepped plant re-sent (same stamp) counts once
    t, first = np.unique(np.asarray(t_s), return_index=True)
    p = np.asarray(p_s)[first]
    t_rel = t - t[0]
    lines = [f"samples received: {t.size} clutch pressure over {t_rel[-1]:.3f} s"
             f" ({(t.size - 1) / max(t_rel[-1], 1e-9):.0f} Hz); "
             f"p_clutch {p.min() / 1e5:.3f}..{p.max() / 1e5:.3f} bar, final {p[-1] / 1e5:.3f} bar"]
    ok = True
    if log_path is None:
        inside = np.abs(p - target) <= 0.02 * target
        outside = np.nonzero(~inside)[0]
        settled = t_rel[outside[-1] + 1] if outside.size and outside[-1] + 1 < t.size else (0.0 if not outside.size else math.nan)
        ok = bool(abs(p[-1] - target) <= 0.05 * target)
        lines.append(f"shift to {target / 1e5:.2f} bar at {args.shift_at:g} s: final error "
                     f"{(p[-1] - target) / 1e5:+.3f} bar, overshoot {(p.max() - target) / 1e5:+.3f} bar, "
                     + (f"within ±2 % from t = {settled:.3f} s" if math.isfinite(settled) else "not settled to ±2 %")
                     + (" — target reached" if ok else " — TARGET NOT REACHED"))
    else:
        lines.append(f"bench samples replayed (seen): {len(bench)} from {log_path}")
        if len(bench) > 10:
            lines.append(_live_comparison(np.asarray(bench_t), np.asarray(bench), t, p, log_path,
                                          1.0 if sim else float(args.rate), sim))
    lines.append(f"plant diagnostics: watchdog trips {diag['watchdog_trips']}, deadline misses "
                 f"{diag['deadline_misses']}" + (" (sim time)" if sim else ""))
    if interrupted:
        lines.append("interrupted (Ctrl-C): nodes shut down")
    for ln in lines:
        print(ln)
    if args.out:
        write_csv(os.path.join(args.out, "hil_pressure.csv"), {"time_s": t_rel, "p_clutch_Pa": p},
                  {"generator": "clutch-sim hil", "scenario": " ".join(args.scenario),
                   "clock": "sim" if sim else "wall"})
        with open(os.path.join(args.out, "summary.txt"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
        print(f"wrote {os.path.join(args.out, 'hil_pressure.csv')} and summary.txt")
    if interrupted:
        return 130
    return 0 if ok else 1


def _run_any_plant(args: argparse.Namespace, cfg) -> int:
    """Any plant: the plant node and a replay node that plays a log or a plant profile onto the plant's input
    topics; a monitor records every measured output. In sim time the trace is compared with `Plant.simulate`
    of the same inputs (lock-stepped, so they must agree)."""
    from ..errors import ConfigError

    model = cfg.plant
    scen = args.scenario
    if len(scen) != 2 or scen[0] not in ("replay", "profile"):
        raise ConfigError(f"plant {model.id}: --scenario must be 'replay LOG' or 'profile NAME' (the TCU controller "
                          f"and the CAN bridge serve the wet clutch only), got {' '.join(scen)!r}")
    if scen[0] == "profile" and scen[1] not in model.profiles:
        raise ConfigError(f"plant {model.id} has no profile {scen[1]!r} (profiles: {', '.join(model.profiles)})")
    if scen[0] == "replay":
        from ..analysis.dataset import load_logs

        load_logs([scen[1]], cfg)  # a bad log fails here, in one line, before anything starts
    if not (0.05 <= args.duration <= 3600):
        raise ConfigError(f"--duration must be within 0.05..3600 s, got {args.duration}")
    params_file = args.params or default_params_file()
    if not os.path.isfile(params_file):
        raise ConfigError(f"{params_file}: parameter file not found")
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    return _with_node_processes(args, lambda children: _any_plant_scenario(args, cfg, params_file, children))


def _any_plant_scenario(args: argparse.Namespace, cfg, params_file: str, children: _Children) -> int:
    import numpy as np
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import Float64

    from .. import topics
    from ..io.benchlog import write_csv

    model = cfg.plant
    sim = bool(args.sim_time)
    ns = topics.namespace_of(model)
    measured = [s for s in model.outputs if s.measured]
    plant_params: dict[str, object] = {"use_sim_time": sim, "plant": model.id,
                                       "wait_for_subscribers": 1 + _extra_subscribers(args)}
    if args.config:
        plant_params["config_path"] = os.path.abspath(args.config)
    if sim:
        plant_params.update(lockstep=True, duration_s=float(args.duration))
    replay = {"use_sim_time": sim, "plant": model.id, "drive_plant": True, "loop": True,
              "rate": 1.0 if sim else float(args.rate)}
    if _extra_subscribers(args):  # a recorder: it must have matched the commands too before the first one
        replay["wait_for_drive_subscribers"] = 1 + _extra_subscribers(args)
    if args.config:
        replay["config_path"] = os.path.abspath(args.config)
    if args.scenario[0] == "profile":
        replay["profile"] = args.scenario[1]
        t0, values = model.profiles[args.scenario[1]](None, 1000.0)
        u0 = {name: float(np.asarray(v, dtype=float).ravel()[0]) for name, v in values.items()}
    else:
        from ..io.benchlog import read_log
        from ..io.plant_log import log_inputs, required_columns

        replay["log_path"] = os.path.abspath(args.scenario[1])
        log = read_log(args.scenario[1], required=required_columns(model))
        u0 = {name: float(np.asarray(v, dtype=float).ravel()[0])
              for name, v in log_inputs(model, log, cfg.params, args.scenario[1]).items()}
    # the plant starts at rest for the programme's first inputs, as Plant.simulate does
    plant_params["initial_inputs"] = ",".join(f"{k}={v!r}" for k, v in u0.items())
    children.start("plant_node", "valve_plant", params_file, plant_params)

    traces: dict[str, tuple[list[float], list[float]]] = {s.name: ([], []) for s in measured}
    first = traces[measured[0].name]

    def start_replay(t: float) -> None:
        if "replay_node" not in children.procs and (
                sim or children.procs["plant_node"].poll() is None and t > 0.5):
            if sim or node.count_publishers(topics.plant_topic(ns, measured[0])) > 0:
                children.start("replay_node", "bench_replay", params_file, replay)

    # in sim time the monitor's clock follows /clock: it stamps the outputs that have no header (positions)
    with _monitor(sim_clock=sim) as (node, ex):
        deep = QoSProfile(depth=10000, reliability=ReliabilityPolicy.BEST_EFFORT)
        for sig in measured:
            ts, vs = traces[sig.name]
            if sig.unit == "Pa":
                def on_p(msg, ts=ts, vs=vs):
                    ts.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
                    vs.append(msg.fluid_pressure)
                node.create_subscription(FluidPressure, topics.plant_topic(ns, sig), on_p, deep)
            else:
                clock = node.get_clock()

                def on_v(msg, ts=ts, vs=vs, clock=clock):
                    ts.append(clock.now().nanoseconds * 1e-9)
                    vs.append(msg.data)
                node.create_subscription(Float64, topics.plant_topic(ns, sig), on_v, deep)
        print(f"hil: plant {model.id} under {ns}, {'sim time (lockstep)' if sim else 'wall clock'}, scenario "
              f"{' '.join(args.scenario)}, {args.duration:g} s, ROS_DOMAIN_ID={os.environ.get('ROS_DOMAIN_ID', '0')}",
              flush=True)
        failure, interrupted = _watch(ex, children, float(args.duration), sim, first_seen=lambda: bool(first[0]),
                                      last_stamp=lambda: first[0][-1], each_spin=start_replay, what=measured[0].name,
                                      start_timeout=_start_timeout(args))
    if failure:
        print(f"hil: error: {failure}", file=sys.stderr)
        return 1
    if not first[0]:
        print("hil: no samples received", file=sys.stderr)
        return 130 if interrupted else 1
    lines = []
    columns: dict[str, np.ndarray] = {}
    t_ref = None
    for sig in measured:
        ts, vs = traces[sig.name]
        if not ts:
            lines.append(f"{sig.name}: no samples")
            continue
        t, k = np.unique(np.asarray(ts), return_index=True)
        v = np.asarray(vs)[k]
        scale, unit = (1e-5, "bar") if sig.unit == "Pa" else (1.0, sig.unit)
        # Float64 outputs carry no stamp: counted as received, stamped with the monitor's (sim) clock on arrival
        count = t.size if sig.unit == "Pa" else len(vs)
        lines.append(f"{sig.name}: {count} samples over {t[-1] - t[0]:.3f} s, {v.min() * scale:.3f}..{v.max() * scale:.3f} "
                     f"{unit}, final {v[-1] * scale:.3f} {unit}")
        if t_ref is None:
            t_ref = t
        columns[sig.column] = np.interp(t_ref, t, v)
    if sim and args.scenario[0] == "profile" and t_ref is not None:
        lines.append(_offline_agreement(cfg, args.scenario[1], t_ref, traces, measured))
    if interrupted:
        lines.append("interrupted (Ctrl-C): nodes shut down")
    for ln in lines:
        print(ln)
    if args.out and t_ref is not None:
        write_csv(os.path.join(args.out, "hil_outputs.csv"), {"time_s": t_ref - t_ref[0], **columns},
                  {"generator": "clutch-sim hil", "plant": model.id, "scenario": " ".join(args.scenario),
                   "clock": "sim" if sim else "wall"})
        with open(os.path.join(args.out, "summary.txt"), "w") as fh:
            fh.write("\n".join(lines) + "\n")
        print(f"wrote {os.path.join(args.out, 'hil_outputs.csv')} and summary.txt")
    return 130 if interrupted else 0


def _offline_agreement(cfg, profile: str, t_live, traces, measured) -> str:
    """Sim time: the live trace of each measured pressure against Plant.simulate of the same profile."""
    import numpy as np

    from ..analysis.metrics import nrmse
    from ..core.plant import Inputs, Plant

    t, values = cfg.plant.profiles[profile](None, 1000.0)
    sim = Plant(cfg).simulate(Inputs.of(t, **values))
    worst = 0.0
    parts = []
    for sig in measured:
        ts, vs = traces[sig.name]
        if not ts or sig.unit != "Pa":
            continue
        tl, k = np.unique(np.asarray(ts), return_index=True)
        keep = tl <= t[-1] + 1e-9
        ref = np.interp(tl[keep], t - t[0], sim[sig.name])
        e = nrmse(ref, np.asarray(vs)[k][keep]) if np.ptp(ref) > 0 else float(np.max(np.abs(ref - np.asarray(vs)[k][keep])))
        worst = max(worst, e)
        parts.append(f"{sig.name} {100 * e:.4f} %")
    return f"live vs offline Plant.simulate of the profile (NRMSE): {', '.join(parts)}; worst {100 * worst:.4f} %"
