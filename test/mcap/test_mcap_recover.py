"""`clutch-sim recover`: a cut-off MCAP becomes a valid file again; the original is left untouched."""
from __future__ import annotations

import hashlib
import os
import shutil

import numpy as np

from clutch_sim_ros.io.benchlog import read_log
from clutch_sim_ros.io.mcap_recover import recover, scan

from .helpers import REPO, cli, mcap_ros2_messages, rosbags_messages

STAIRCASE = os.path.join(REPO, "bags", "staircase_10bar.mcap")  # 3 s -> 4 chunks of <= 1 s


def _sha(path: str) -> str:
    return hashlib.sha256(open(path, "rb").read()).hexdigest()


def _chunks(path: str):
    from mcap.reader import make_reader

    with open(path, "rb") as fh:
        return make_reader(fh).get_summary().chunk_indexes


def test_mcap_recover_truncated_file_keeps_all_complete_chunks(tmp_path):
    chunks = _chunks(STAIRCASE)
    assert len(chunks) >= 3
    # cut in the middle of the third chunk, as a SIGKILL during its write would
    cut_at = chunks[2].chunk_start_offset + chunks[2].chunk_length // 2
    damaged = tmp_path / "killed.mcap"
    damaged.write_bytes(open(STAIRCASE, "rb").read()[:cut_at])
    sha = _sha(str(damaged))
    r = cli("recover", str(damaged))
    assert r.returncode == 0, r.stderr
    fixed = str(tmp_path / "killed.recovered.mcap")
    assert _sha(str(damaged)) == sha  # original untouched
    assert "lost:" in r.stdout and "partly written chunk covering" in r.stdout
    full = read_log(STAIRCASE)
    got = read_log(fixed)
    n_keep = int(np.sum(full.t * 1e9 <= chunks[1].message_end_time + 1))
    assert got.t.size == n_keep  # everything of the 2 complete chunks, nothing else
    for k in got.columns:
        assert np.array_equal(got.columns[k], full.columns[k][:n_keep])
    assert got.metadata == full.metadata  # metadata records came along
    lost_s = full.t[-1] - got.t[-1]
    assert 0 < lost_s <= 2.0  # the cut chunk (<= 1 s) and the one after it that was never written
    rb, mr = rosbags_messages(fixed), mcap_ros2_messages(fixed)
    assert len(rb) == len(mr) == 3 * n_keep


def test_mcap_recover_directory_bag_to_directory(tmp_path):
    bag = tmp_path / "run"
    r = cli("convert", os.path.join(REPO, "bags", "shift_10bar.csv"), str(bag))
    assert r.returncode == 0, r.stderr
    f = bag / "run_0.mcap"
    data = f.read_bytes()
    f.write_bytes(data[: len(data) - 3000])  # summary and footer gone
    os.unlink(bag / "metadata.yaml")          # a killed recorder never wrote it
    rep, out = recover(str(bag))
    assert out == str(bag) + "_recovered"
    assert sorted(os.listdir(out)) == ["metadata.yaml", "run_recovered_0.mcap"]
    n = len(rosbags_messages(out))
    assert n == rep.messages == len(mcap_ros2_messages(out)) > 0


def test_mcap_recover_complete_file_loses_nothing(tmp_path):
    src = tmp_path / "ok.mcap"
    shutil.copy(STAIRCASE, src)
    rep = scan(str(src))
    assert rep.complete and rep.lost_bytes == 0 and rep.chunks_bad == 0
    rep, out = recover(str(src), str(tmp_path / "copy.mcap"))
    assert "nothing lost" in rep.summary_line()
    a, b = read_log(STAIRCASE), read_log(out)
    for k in a.columns:
        assert np.array_equal(a.columns[k], b.columns[k])


def test_mcap_recover_refuses_to_overwrite_the_original(tmp_path):
    src = tmp_path / "x.mcap"
    shutil.copy(STAIRCASE, src)
    r = cli("recover", str(src), "--out", str(src))
    assert r.returncode == 2 and "damaged original" in r.stderr
    assert _sha(str(src)) == _sha(STAIRCASE)


def test_mcap_recover_garbage_is_one_line_error(tmp_path):
    bad = tmp_path / "g.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n" + os.urandom(100))
    r = cli("recover", str(bad))
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "g.mcap" in r.stderr
    assert sorted(os.listdir(tmp_path)) == ["g.mcap"]
