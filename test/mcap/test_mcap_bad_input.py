"""Bad logs -> one clear line naming the place, exit code 2, no traceback, nothing written."""
from __future__ import annotations

import os
import shutil

import pytest

from clutch_sim_ros.cli import main as cli_main

from .helpers import REPO, cli


class _Result:
    def __init__(self, returncode: int, stdout: str, stderr: str):
        self.returncode, self.stdout, self.stderr = returncode, stdout, stderr


@pytest.fixture
def run(capsys):
    """`clutch-sim ARGS` in this process (same entry point as the console script; fast)."""

    def _run(*args: str) -> _Result:
        capsys.readouterr()
        rc = cli_main(list(args))
        out, err = capsys.readouterr()
        return _Result(rc, out, err)

    return _run

STEP_MCAP = os.path.join(REPO, "bags", "step_630mA_10bar.mcap")
STEP_CSV = os.path.join(REPO, "bags", "step_630mA_10bar.csv")


def _assert_one_line_error(r, *needles: str) -> None:
    assert r.returncode == 2, (r.returncode, r.stdout, r.stderr)
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for n in needles:
        assert n in lines[0], lines[0]


def _only(tmp_path, *names: str) -> None:
    assert sorted(os.listdir(tmp_path)) == sorted(names), os.listdir(tmp_path)


def _truncated(tmp_path) -> str:
    data = open(STEP_MCAP, "rb").read()
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[: len(data) * 2 // 3])
    return str(bad)


def _corrupt_chunk(tmp_path) -> str:
    from mcap.reader import make_reader

    with open(STEP_MCAP, "rb") as fh:
        ci = make_reader(fh).get_summary().chunk_indexes[0]
    data = bytearray(open(STEP_MCAP, "rb").read())
    mid = ci.chunk_start_offset + ci.chunk_length // 2
    data[mid:mid + 64] = bytes(64)
    bad = tmp_path / "corrupt.mcap"
    bad.write_bytes(bytes(data))
    return str(bad)


def _not_ros2(tmp_path) -> str:
    from mcap.writer import Writer

    path = tmp_path / "json.mcap"
    with open(path, "wb") as fh:
        w = Writer(fh)
        w.start(profile="", library="test")
        sid = w.register_schema("x", "jsonschema", b"{}")
        cid = w.register_channel("/bench/current_cmd", "json", sid)
        for k in range(10):
            w.add_message(cid, k * 1000000, b'{"data": 0.5}', k * 1000000)
        w.finish()
    return str(path)


def _not_mcap(tmp_path) -> str:
    path = tmp_path / "text.mcap"
    shutil.copy(STEP_CSV, path)
    return str(path)


@pytest.mark.parametrize("make,needles", [
    (_truncated, ("cut.mcap", "truncated MCAP", "clutch-sim recover")),
    (_corrupt_chunk, ("corrupt.mcap", "corrupt MCAP")),
    (_not_ros2, ("json.mcap", "profile", "'ros2'")),
    (_not_mcap, ("text.mcap", "not an MCAP file")),
])
@pytest.mark.parametrize("command", ["convert", "simulate"])
def test_mcap_bad_mcap_one_line_exit2_nothing_written(tmp_path, make, needles, command, run):
    bad = make(tmp_path)
    before = sorted(os.listdir(tmp_path))
    out = str(tmp_path / "out.csv")
    r = run("convert", bad, out) if command == "convert" else run("simulate", bad, "--out", out)
    _assert_one_line_error(r, *needles)
    _only(tmp_path, *before)


def test_mcap_bad_mcap_from_the_console_no_traceback(tmp_path):
    """The same through a real `python -m clutch_sim_ros` process (exit status and stderr as a user sees them)."""
    bad = _truncated(tmp_path)
    r = cli("simulate", bad, "--out", str(tmp_path / "o.csv"))
    _assert_one_line_error(r, "cut.mcap", "truncated MCAP")
    _only(tmp_path, "cut.mcap")


def _csv(tmp_path, name: str, text: str) -> str:
    p = tmp_path / name
    p.write_text(text)
    return str(p)


@pytest.mark.parametrize("name,text,needles", [
    ("missing.csv", "time_s,p_clutch_Pa\n0,1\n0.001,2\n", ("missing.csv:1", "current_cmd_A")),
    ("nan.csv", "# rig: x\ntime_s,current_cmd_A\n0,0.1\n0.001,nan\n", ("nan.csv:4", "current_cmd_A", "nan")),
    ("back.csv", "time_s,current_cmd_A\n0,0\n0.002,0\n0.001,0\n", ("back.csv:4", "time does not increase")),
    ("unit.csv", "time_s,current_cmd_A,p_clutch_atm\n0,0,1\n0.001,0,1\n", ("unit.csv:1", "p_clutch_atm", "unknown unit")),
])
@pytest.mark.parametrize("out_name", ["out.mcap", "outdir"])
def test_mcap_bad_csv_to_mcap_one_line_exit2_nothing_written(tmp_path, name, text, needles, out_name, run):
    src = _csv(tmp_path, name, text)
    r = run("convert", src, str(tmp_path / out_name))
    _assert_one_line_error(r, *needles)
    _only(tmp_path, name)


def test_mcap_nan_inside_mcap_names_topic_and_message(tmp_path, run):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float64

    from clutch_sim_ros.io.mcap_writer import BagWriter

    path = str(tmp_path / "nan.mcap")
    with BagWriter(path) as bag:
        c = bag.add_channel("/bench/current_cmd", "std_msgs/msg/Float64")
        for k in range(10):
            bag.write(c, serialize_message(Float64(data=float("nan") if k == 6 else 0.1)), k * 1_000_000)
    r = run("convert", path, str(tmp_path / "o.csv"))
    _assert_one_line_error(r, "nan.mcap", "/bench/current_cmd", "message 6", "nan")
    _only(tmp_path, "nan.mcap")


def test_mcap_missing_required_topic_lists_what_is_there(tmp_path, run):
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import FluidPressure

    from clutch_sim_ros.io.mcap_writer import BagWriter

    path = str(tmp_path / "nocur.mcap")
    with BagWriter(path) as bag:
        c = bag.add_channel("/bench/pressure", "sensor_msgs/msg/FluidPressure")
        for k in range(10):
            bag.write(c, serialize_message(FluidPressure(fluid_pressure=1.0)), k * 1_000_000)
    r = run("simulate", path, "--out", str(tmp_path / "o.csv"))
    _assert_one_line_error(r, "nocur.mcap", "current_cmd_A", "/bench/current_cmd", "topics present: /bench/pressure")


def test_mcap_existing_output_is_refused_and_kept(tmp_path, run):
    out = tmp_path / "o.mcap"
    out.write_bytes(b"keep")
    r = run("convert", STEP_CSV, str(out))
    _assert_one_line_error(r, "o.mcap", "exists")
    assert out.read_bytes() == b"keep"


def test_mcap_empty_directory_is_not_a_bag(tmp_path, run):
    (tmp_path / "empty").mkdir()
    r = run("convert", str(tmp_path / "empty"), str(tmp_path / "o.csv"))
    _assert_one_line_error(r, "empty", "expected one .mcap file")
