"""The recorder as a separate process against a real publisher process over DDS (loopback only).

Counts published vs recorded (zero drops at 4 topics x 1 kHz + diagnostics), checks the file with both
independent readers, SIGTERM -> complete file, SIGKILL -> `recover` loses at most the last chunk.
"""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from clutch_sim_ros.io.mcap_recover import recover

from .helpers import REPO, cli, env, mcap_ros2_messages, rosbags_decoded

PUBLISHER = os.path.join(REPO, "test", "mcap", "load_publisher.py")


def _prefix() -> str:
    return f"/mcaptest{os.getpid()}_{time.monotonic_ns() % 100000}"


def _topics(prefix: str, n: int = 4) -> list[str]:
    return [f"{prefix}/p{k}" for k in range(n)] + [f"{prefix}/diagnostics"]


def _start(cmd: list[str]) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=REPO, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _check_contiguous(decoded: list[tuple[str, int, object]], topics: list[str], published: dict[str, int]) -> None:
    """Every published FluidPressure message is there once, in order (values are 1e6 + tick)."""
    for topic in topics[:-1]:
        vals = np.array([m.fluid_pressure for t, _, m in decoded if t == topic])
        assert vals.size == published[topic]
        assert np.array_equal(vals, 1e6 + np.arange(published[topic]))


@pytest.mark.parametrize("form", ["run.mcap", "rundir"])
def test_mcap_recorder_sigterm_zero_drops_4x1kHz(tmp_path, ros_domain, form):
    prefix = _prefix()
    topics = _topics(prefix)
    out = str(tmp_path / form)
    rec = _start([sys.executable, "-m", "clutch_sim_ros", "record", "--topics", *topics, "--out", out])
    try:
        pub = subprocess.run([sys.executable, PUBLISHER, "--prefix", prefix, "--seconds", "3"], cwd=REPO, env=env(),
                             capture_output=True, text=True, timeout=120)
        assert pub.returncode == 0, pub.stderr
        published = json.loads(pub.stdout.strip().splitlines()[-1])
        time.sleep(0.5)  # the last acknowledged samples are in the recorder's queue: let it take them
        rec.send_signal(signal.SIGTERM)
        rout, rerr = rec.communicate(timeout=60)
    finally:
        if rec.poll() is None:
            rec.kill()
    assert rec.returncode == 0, rerr
    assert published[topics[0]] == 3000 and published[topics[-1]] == 30
    assert f"recorded {sum(published.values())} messages on 5 topics" in rout
    rb = rosbags_decoded(out)
    mr = mcap_ros2_messages(out)
    for reader_msgs in (rb, mr):
        counts = {t: 0 for t in topics}
        for topic, _, _ in reader_msgs:
            counts[topic] += 1
        assert counts == published  # zero drops, both readers
        _check_contiguous(reader_msgs, topics, published)
    assert [t for _, t, _ in rb] == sorted(t for _, t, _ in mr)  # same messages, same log times
    diag = next(m for t, _, m in mr if t == topics[-1])
    assert diag.status[0].name == "load_publisher"
    if form == "rundir":
        assert sorted(os.listdir(out)) == ["metadata.yaml", "rundir_0.mcap"]


def test_mcap_recorder_sigkill_then_recover_loses_at_most_last_chunk(tmp_path, ros_domain):
    prefix = _prefix()
    topics = _topics(prefix, 2)
    out = str(tmp_path / "killed.mcap")
    topic_list = "[" + ",".join(f"'{t}'" for t in topics) + "]"
    # the `recorder` executable's form: everything from ROS parameters
    rec = _start([sys.executable, "-m", "clutch_sim_ros.nodes.recorder_node", "--ros-args",
                  "-p", f"out:={out}", "-p", f"topics:={topic_list}"])
    pub = _start([sys.executable, PUBLISHER, "--prefix", prefix, "--topics", "2", "--seconds", "2.5", "--hold", "1"])
    try:
        line = pub.stdout.readline()  # printed once 2.5 s worth of ticks are out; it keeps publishing
        assert "published_until_now" in line, pub.stderr.read() if pub.poll() is not None else line
        time.sleep(0.3)
        kill_ns = time.time_ns()
        rec.send_signal(signal.SIGKILL)
        rec.wait(timeout=30)
    finally:
        for p in (rec, pub):
            if p.poll() is None:
                p.kill()
                p.wait(timeout=30)
    size = os.path.getsize(out)
    r = cli("convert", out, str(tmp_path / "x.csv"))
    assert r.returncode == 2 and "truncated MCAP" in r.stderr  # the killed file is not silently accepted
    rep, fixed = recover(out)
    assert os.path.getsize(out) == size  # original untouched
    assert rep.messages > 0 and not rep.complete
    msgs = mcap_ros2_messages(fixed)
    assert len(rosbags_decoded(fixed)) == len(msgs) == rep.messages
    last_ns = max(t for _, t, _ in msgs)
    # everything up to at most one chunk (1 s by default) before the kill is in the recovered file
    # (0.5 s margin: on a shared 2-core machine the recorder may be descheduled right before the kill)
    assert kill_ns - last_ns <= 1.5e9, (kill_ns - last_ns) / 1e9
    per_topic = {t: sorted(m.fluid_pressure for tt, _, m in msgs if tt == t) for t in topics[:-1]}
    for vals in per_topic.values():  # contiguous from the first tick: nothing missing in between
        assert np.array_equal(np.array(vals), 1e6 + np.arange(len(vals)))
