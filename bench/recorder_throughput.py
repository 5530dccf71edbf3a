#!/usr/bin/env python3
"""Recorder benchmark: write throughput vs a bare `mcap` writer, live zero-drop run, `recover` time.

Three figures, printed as they are measured (nothing is asserted; the tests do the correctness):

1. write path: FluidPressure CDR messages on N topics at a 1 kHz time pattern through our
   `BagWriter.write` (what the recorder's callback calls) and, in the same run, through a bare
   `mcap.writer.Writer.add_message` loop with the same chunk size and zstd: messages/s, MB/s of
   payload, and the ratio (= our overhead on top of the mcap library);
2. live: the recorder process (`clutch-sim record`) against a publisher process (N x FluidPressure at
   1 kHz + 10 Hz diagnostics, reliable) for D seconds over loopback DDS: published vs recorded, drops,
   the recorder's CPU time and its share of one core;
3. recover: a killed-recording copy of a ~100 MB MCAP (cut inside its last chunk), time for
   `recover()` to rebuild it, and MB/s.

    python bench/recorder_throughput.py                      # 4 topics, 60 s live, 100 MB recover
    python bench/recorder_throughput.py --live-seconds 10 --recover-mb 20 --topics 1 4 8

Environment: loopback-only DDS (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and a ROS_DOMAIN_ID of its own.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, REPO)
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

import numpy as np  # noqa: E402

PUBLISHER = os.path.join(REPO, "test", "mcap", "load_publisher.py")


def _payloads(n: int, seed: int = 0) -> list[bytes]:
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import FluidPressure

    rng = np.random.default_rng(seed)
    out = []
    for k in range(n):
        m = FluidPressure()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(k * 1_000_000, 1_000_000_000)
        m.fluid_pressure = float(1e6 + rng.normal(0, 2e3))
        out.append(serialize_message(m))
    return out


def bench_write(n_topics: int, seconds: float, tmp: str) -> dict[str, float]:
    """Same messages through BagWriter and a bare mcap Writer; returns rates."""
    from mcap.writer import CompressionType, Writer

    from clutch_sim_ros.io.mcap_writer import SENSOR_QOS, BagWriter

    n = int(seconds * 1000)
    pay = _payloads(n)
    nbytes = sum(len(p) for p in pay) * n_topics
    total = n * n_topics
    # ours
    path = os.path.join(tmp, f"ours_{n_topics}.mcap")
    t0 = time.perf_counter()
    bag = BagWriter(path, fsync=True)
    chans = [bag.add_channel(f"/bench/p{k}", "sensor_msgs/msg/FluidPressure", [SENSOR_QOS]) for k in range(n_topics)]
    base = time.time_ns()
    for i, p in enumerate(pay):
        t = base + i * 1_000_000
        for c in chans:
            bag.write(c, p, t)
    bag.close()
    ours = time.perf_counter() - t0
    size_ours = os.path.getsize(path)
    # bare mcap
    path2 = os.path.join(tmp, f"bare_{n_topics}.mcap")
    t0 = time.perf_counter()
    with open(path2, "wb") as fh:
        w = Writer(fh, chunk_size=1 << 20, compression=CompressionType.ZSTD)
        w.start(profile="ros2", library="bare")
        sid = w.register_schema("sensor_msgs/msg/FluidPressure", "ros2msg", b"")
        cids = [w.register_channel(f"/bench/p{k}", "cdr", sid) for k in range(n_topics)]
        for i, p in enumerate(pay):
            t = base + i * 1_000_000
            for c in cids:
                w.add_message(c, t, p, t)
        w.finish()
    bare = time.perf_counter() - t0
    os.unlink(path2)
    os.unlink(path)
    return {"messages": total, "ours_s": ours, "bare_s": bare, "ours_msg_s": total / ours, "bare_msg_s": total / bare,
            "ours_MB_s": nbytes / ours / 1e6, "bare_MB_s": nbytes / bare / 1e6, "ratio": ours / bare,
            "file_MB": size_ours / 1e6}


def bench_live(n_topics: int, seconds: float, tmp: str, domain: str) -> dict[str, object]:
    env = dict(os.environ, ROS_DOMAIN_ID=domain, PYTHONPATH=REPO + os.pathsep + os.environ.get("PYTHONPATH", ""))
    prefix = f"/rbench{os.getpid()}"
    topics = [f"{prefix}/p{k}" for k in range(n_topics)] + [f"{prefix}/diagnostics"]
    out = os.path.join(tmp, "live.mcap")
    rec = subprocess.Popen([sys.executable, "-m", "clutch_sim_ros", "record", "--topics", *topics, "--out", out],
                           cwd=REPO, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        t0 = time.perf_counter()
        pub = subprocess.run([sys.executable, PUBLISHER, "--prefix", prefix, "--topics", str(n_topics),
                              "--seconds", str(seconds), "--wait-subs", "90"], cwd=REPO, env=env, capture_output=True, text=True,
                             timeout=seconds + 120)
        wall = time.perf_counter() - t0
        time.sleep(0.5)
        rec.send_signal(signal.SIGTERM)
        rout, rerr = rec.communicate(timeout=120)
    finally:
        if rec.poll() is None:
            rec.kill()
    if pub.returncode != 0:
        raise SystemExit(f"publisher failed (rc {pub.returncode}): {pub.stdout.strip()[-300:]} {pub.stderr.strip()[-500:]}"
                         f" | recorder: {rerr.strip()[-500:]}")
    published = json.loads(pub.stdout.strip().splitlines()[-1])
    from clutch_sim_ros.io.mcap_log import open_checked
    from mcap.reader import make_reader

    with open_checked(out) as fh:
        stats = make_reader(fh).get_summary().statistics
    recorded = int(stats.message_count)
    missing = _missing_ticks(out, topics[:-1], published)
    m = re.search(r"cpu ([0-9.]+) s", rout)
    cpu = float(m.group(1)) if m else float("nan")
    size = os.path.getsize(out)
    os.unlink(out)
    return {"published": sum(published.values()), "recorded": recorded, "dropped": sum(published.values()) - recorded,
            "publish_wall_s": wall, "recorder_cpu_s": cpu, "cpu_share": cpu / seconds, "file_MB": size / 1e6,
            "missing": missing}


def _missing_ticks(path: str, topics: list[str], published: dict[str, int]) -> str:
    """Where the drops are (the publisher's FluidPressure value is 1e6 + tick): '' when none."""
    import struct

    from mcap.reader import make_reader

    seen: dict[str, set[int]] = {t: set() for t in topics}
    with open(path, "rb") as fh:
        for _, channel, message in make_reader(fh).iter_messages(topics=topics, log_time_order=False):
            # CDR: 4-byte encapsulation, stamp (8), frame_id '' (4 + 1), pad to 8 -> fluid_pressure at byte 20
            seen[channel.topic].add(int(struct.unpack_from("<d", message.data, 20)[0] - 1e6))
    parts = []
    for t in topics:
        miss = sorted(set(range(published[t])) - seen[t])
        if miss:
            parts.append(f"{t}: {len(miss)} missing, ticks {miss[0]}..{miss[-1]} of {published[t]}")
    return "; ".join(parts)


def bench_recover(target_mb: float, tmp: str) -> dict[str, float]:
    from clutch_sim_ros.io.mcap_recover import recover
    from clutch_sim_ros.io.mcap_writer import SENSOR_QOS

    path = os.path.join(tmp, "big.mcap")
    pay = _payloads(1000, seed=1)
    # generated with the bare mcap writer (3x faster than BagWriter, same layout): ros2 profile, real schema,
    # rosbag2 channel metadata, zstd chunks of ~1 s of 4 x 1 kHz data
    from mcap.writer import CompressionType, Writer

    from clutch_sim_ros.io.mcap_writer import qos_yaml
    from clutch_sim_ros.io.ros2msg import msg_definition

    rng = np.random.default_rng(2)
    noise = [bytes(rng.integers(0, 256, 8, dtype=np.uint8)) for _ in range(997)]
    t = time.time_ns()
    k = 0
    t0 = time.perf_counter()
    fh = open(path, "wb")
    w = Writer(fh, chunk_size=4000 * 72, compression=CompressionType.ZSTD)
    w.start(profile="ros2", library="recorder_throughput")
    sid = w.register_schema("sensor_msgs/msg/FluidPressure", "ros2msg",
                            msg_definition("sensor_msgs/msg/FluidPressure").encode())
    chans = [w.register_channel(f"/bench/p{j}", "cdr", sid, {"offered_qos_profiles": qos_yaml([SENSOR_QOS])})
             for j in range(4)]
    while True:
        p = pay[k % 1000]
        data = p[:-16] + noise[k % 997] + p[-8:]  # noisy pressure value: realistic compression
        for c in chans:
            w.add_message(c, t, data, t)
        k += 1
        t += 1_000_000
        if k % 20000 == 0 and fh.tell() >= min(target_mb, 10.0) * 1e6:
            break
    w.finish()
    fh.close()
    if target_mb > 10.0:  # repeat the data section of this ~10 MB recording up to the target size
        from mcap.reader import make_reader

        with open(path, "rb") as fh:
            summ = make_reader(fh).get_summary()
            first = min(c.chunk_start_offset for c in summ.chunk_indexes)
            last = max(c.chunk_start_offset + c.chunk_length + c.message_index_length for c in summ.chunk_indexes)
            fh.seek(0)
            head = fh.read(first)
            body = fh.read(last - first)
            lc = max(summ.chunk_indexes, key=lambda c: c.chunk_start_offset)
        reps = int(np.ceil(target_mb * 1e6 / len(body)))
        with open(path, "wb") as fh:
            fh.write(head)
            for _ in range(reps):
                fh.write(body)
        note = f"; input = the data section of a {len(body) / 1e6:.1f} MB recording repeated {reps}x"
        cut_rep = len(head) + (reps - 1) * len(body) + (lc.chunk_start_offset - first) + lc.chunk_length // 2
    else:
        note = ""
    gen = time.perf_counter() - t0
    size = os.path.getsize(path)
    # a killed recorder: no summary, cut inside the last chunk
    if not note:
        from mcap.reader import make_reader

        with open(path, "rb") as fh:
            last = make_reader(fh).get_summary().chunk_indexes[-1]
        cut = last.chunk_start_offset + last.chunk_length // 2
    else:
        cut = cut_rep  # inside the last chunk of the last repetition
    os.truncate(path, cut)
    t0 = time.perf_counter()
    rep, out = recover(path, os.path.join(tmp, "big.recovered.mcap"))
    dt = time.perf_counter() - t0
    out_size = os.path.getsize(out)
    os.unlink(out)
    os.unlink(path)
    return {"file_MB": cut / 1e6, "messages": rep.messages, "recover_s": dt, "MB_s": cut / dt / 1e6,
            "msg_s": rep.messages / dt, "generate_s": gen, "out_MB": out_size / 1e6, "full_MB": size / 1e6,
            "summary": rep.summary_line() + note}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--topics", type=int, nargs="+", default=[1, 4, 8], help="N topics for the write-path figure")
    ap.add_argument("--write-seconds", type=float, default=20.0, help="simulated seconds of 1 kHz data per write run")
    ap.add_argument("--repeat", type=int, default=3, help="write-path runs per N (best of, both writers)")
    ap.add_argument("--live-topics", type=int, default=4)
    ap.add_argument("--live-seconds", type=float, default=60.0, help="0 skips the live run")
    ap.add_argument("--recover-mb", type=float, default=100.0, help="0 skips the recover run")
    ap.add_argument("--domain", default=str(80 + os.getpid() % 20), help="ROS_DOMAIN_ID for the live run")
    a = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="recbench") as tmp:
        print(f"== write path: FluidPressure, 1 kHz x N topics, {a.write_seconds:g} s of data, zstd, 1 MiB / 1 s chunks, "
              f"best of {a.repeat}")
        print(f"{'N':>3} {'msgs':>8} {'ours msg/s':>11} {'ours MB/s':>10} {'bare msg/s':>11} {'bare MB/s':>10} "
              f"{'ratio':>6} {'x real time':>11}")
        for n in a.topics:
            runs = [bench_write(n, a.write_seconds, tmp) for _ in range(a.repeat)]
            r = dict(min(runs, key=lambda x: x["ours_s"]))  # best of: the machine is shared
            best_bare = min(runs, key=lambda x: x["bare_s"])
            for key in ("bare_s", "bare_msg_s", "bare_MB_s"):
                r[key] = best_bare[key]
            r["ratio"] = r["ours_s"] / r["bare_s"]
            print(f"{n:>3} {r['messages']:>8} {r['ours_msg_s']:>11.0f} {r['ours_MB_s']:>10.2f} {r['bare_msg_s']:>11.0f} "
                  f"{r['bare_MB_s']:>10.2f} {r['ratio']:>6.2f} {r['ours_msg_s'] / (1000 * n):>11.1f}", flush=True)
        if a.live_seconds > 0:
            print(f"== live: recorder process vs publisher process, {a.live_topics} x FluidPressure @ 1 kHz "
                  f"+ diagnostics @ 10 Hz, {a.live_seconds:g} s, reliable QoS, loopback DDS")
            r = bench_live(a.live_topics, a.live_seconds, tmp, a.domain)
            print(f"published {r['published']}, recorded {r['recorded']}, dropped {r['dropped']}; "
                  f"recorder cpu {r['recorder_cpu_s']:.2f} s for {a.live_seconds:g} s "
                  f"({100 * r['cpu_share']:.1f} % of one core, incl. start-up); file {r['file_MB']:.2f} MB", flush=True)
            if r["missing"]:
                print(f"   drops: {r['missing']}")
        if a.recover_mb > 0:
            print(f"== recover: killed-recording copy of a ~{a.recover_mb:g} MB MCAP (4 x FluidPressure, last chunk cut)")
            r = bench_recover(a.recover_mb, tmp)
            print(f"input {r['file_MB']:.1f} MB, {r['messages']} messages recovered in {r['recover_s']:.1f} s "
                  f"({r['MB_s']:.1f} MB/s, {r['msg_s']:.0f} msg/s); output {r['out_MB']:.1f} MB "
                  f"(generating the input took {r['generate_s']:.1f} s)")
            print(f"   {r['summary']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
