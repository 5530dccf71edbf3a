"""CSV <-> MCAP bench logs: lossless round trips, rosbag2 layout read by rosbags and mcap-ros2-support."""
from __future__ import annotations

import os

import numpy as np
import pytest
import yaml

from clutch_sim_ros import topics as T
from clutch_sim_ros.io.benchlog import read_bench_csv, read_log, write_csv
from clutch_sim_ros.io.mcap_log import load_mapping, read_bench_mcap, write_bench_mcap
from clutch_sim_ros.io.ros2msg import msg_definition, type_hash

from .helpers import cli, mcap_ros2_messages, rosbags_decoded, rosbags_messages


@pytest.fixture
def csv_log(tmp_path) -> str:
    """A bench CSV with odd units (bar, mA), full-precision noise and an extra column."""
    rng = np.random.default_rng(7)
    n = 1500
    t_s = np.arange(n) / 1000.0
    path = str(tmp_path / "run.csv")
    write_csv(path, {"time_s": t_s, "current_cmd_mA": np.where(t_s > 0.1, 630.0, 0.0),
                     "p_supply_bar": 10 + rng.normal(0, 0.02, n), "p_clutch_Pa": rng.normal(4e5, 2e3, n),
                     "oil_temp_degC": 60 + rng.normal(0, 0.1, n)},
              {"rig": "bench-A", "test": "step_630mA", "note": "a: b, c"},
              formats={"time_s": "%.3f", "current_cmd_mA": "%.0f", "p_supply_bar": "%.17g",
                       "p_clutch_Pa": "%.17g", "oil_temp_degC": "%.17g"})
    return path


def assert_same_log(a, b) -> None:
    assert list(a.columns) == list(b.columns)
    for k in a.columns:
        assert a.columns[k].dtype == b.columns[k].dtype == np.float64
        assert np.array_equal(a.columns[k], b.columns[k]), k  # bit for bit (no tolerance)
    assert a.metadata == b.metadata


@pytest.mark.parametrize("form", ["file.mcap", "bagdir"])
def test_mcap_convert_csv_mcap_csv_is_bit_exact(csv_log, tmp_path, form):
    out = str(tmp_path / form)
    r = cli("convert", csv_log, out)
    assert r.returncode == 0, r.stderr
    assert "6000 messages on 4 topics" in r.stdout
    src = read_bench_csv(csv_log)
    via_mcap = read_log(out)
    assert_same_log(src, via_mcap)
    back = str(tmp_path / "back.csv")
    r = cli("convert", out, back)
    assert r.returncode == 0, r.stderr
    assert_same_log(src, read_bench_csv(back))
    assert open(back).read().startswith("# rig: bench-A\n# test: step_630mA\n# note: a: b, c\ntime_s,")


@pytest.mark.parametrize("form", ["file.mcap", "bagdir"])
def test_mcap_convert_output_read_by_rosbags_and_mcap_ros2(csv_log, tmp_path, form):
    out = str(tmp_path / form)
    log = read_bench_csv(csv_log)
    counts = write_bench_mcap(log, out)
    assert counts == {T.BENCH_CURRENT_CMD: 1500, T.BENCH_SUPPLY_PRESSURE: 1500, T.BENCH_PRESSURE: 1500,
                      "/bench/column/oil_temp_C": 1500}
    rb = rosbags_decoded(out)
    mr = mcap_ros2_messages(out)
    assert len(rb) == len(mr) == 6000  # rosbags yields 0 if metadata.yaml QoS does not match the channels
    by_topic_rb: dict[str, list] = {}
    for topic, t, msg in rb:
        by_topic_rb.setdefault(topic, []).append((t, msg))
    by_topic_mr: dict[str, list] = {}
    for topic, t, msg in mr:
        by_topic_mr.setdefault(topic, []).append((t, msg))
    for topic in counts:
        assert [t for t, _ in by_topic_rb[topic]] == [t for t, _ in by_topic_mr[topic]]
    p_rb = np.array([m.fluid_pressure for _, m in by_topic_rb[T.BENCH_PRESSURE]])
    p_mr = np.array([m.fluid_pressure for _, m in by_topic_mr[T.BENCH_PRESSURE]])
    assert np.array_equal(p_rb, log.columns["p_clutch_Pa"]) and np.array_equal(p_mr, p_rb)
    # FluidPressure is stamped with the sample time, log_time too
    t0, m0 = by_topic_rb[T.BENCH_PRESSURE][700]
    assert m0.header.stamp.sec * 10**9 + m0.header.stamp.nanosec == t0 == 700_000_000
    cur = np.array([m.data for _, m in by_topic_mr[T.BENCH_CURRENT_CMD]])
    assert np.array_equal(cur, log.columns["current_cmd_A"])


def test_mcap_file_is_ros2_profile_chunked_zstd_indexed(csv_log, tmp_path):
    from mcap.reader import make_reader

    out = str(tmp_path / "x.mcap")
    write_bench_mcap(read_bench_csv(csv_log), out)
    with open(out, "rb") as fh:
        reader = make_reader(fh)
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.chunk_indexes and all(c.compression == "zstd" for c in summary.chunk_indexes)
        assert all(c.message_index_offsets for c in summary.chunk_indexes)
        # 1.5 s of data, chunks closed after 1 s of log time
        assert len(summary.chunk_indexes) >= 2
        assert all(c.message_end_time - c.message_start_time < 1_000_000_000 for c in summary.chunk_indexes)
        schemas = {s.name: s for s in summary.schemas.values()}
        assert set(schemas) == {"std_msgs/msg/Float64", "sensor_msgs/msg/FluidPressure"}
        fp = schemas["sensor_msgs/msg/FluidPressure"]
        assert fp.encoding == "ros2msg"
        text = fp.data.decode()
        assert "\n" + "=" * 80 + "\nMSG: std_msgs/Header\n" in text
        assert "\n" + "=" * 80 + "\nMSG: builtin_interfaces/Time\n" in text
        assert text.startswith(open(os.path.join(os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)[0], "share",
                                                 "sensor_msgs", "msg", "FluidPressure.msg")).read().rstrip("\n"))
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            qos = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert isinstance(qos, list) and qos[0]["history"] == "keep_last"
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
        metas = {m.name: m.metadata for m in reader.iter_metadata()}
        assert metas["bench_log"] == {"rig": "bench-A", "test": "step_630mA", "note": "a: b, c"}
        assert "rosbag2" in metas and "serialized_metadata" in metas["rosbag2"]


def test_mcap_dir_metadata_yaml_matches_channels(csv_log, tmp_path):
    out = str(tmp_path / "bag")
    write_bench_mcap(read_bench_csv(csv_log), out)
    assert sorted(os.listdir(out)) == ["bag_0.mcap", "metadata.yaml"]
    info = yaml.safe_load(open(os.path.join(out, "metadata.yaml")))["rosbag2_bagfile_information"]
    assert info["storage_identifier"] == "mcap" and info["relative_file_paths"] == ["bag_0.mcap"]
    assert info["message_count"] == 6000
    tm = {x["topic_metadata"]["name"]: x for x in info["topics_with_message_count"]}
    assert tm[T.BENCH_PRESSURE]["message_count"] == 1500
    assert tm[T.BENCH_PRESSURE]["topic_metadata"]["type_description_hash"] == type_hash("sensor_msgs/msg/FluidPressure")
    assert len(rosbags_messages(out)) == 6000
    from pathlib import Path

    from rosbags.rosbag2 import Reader

    with Reader(Path(out)) as reader:  # rosbags' rosbag2 reader itself, on metadata.yaml
        assert reader.message_count == 6000
        assert {c.topic: c.msgcount for c in reader.connections}[T.BENCH_PRESSURE] == 1500
        assert sum(1 for _ in reader.messages()) == 6000


def test_mcap_msg_definition_has_all_dependencies_once():
    text = msg_definition("diagnostic_msgs/msg/DiagnosticArray")
    deps = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
    assert deps == ["std_msgs/Header", "builtin_interfaces/Time", "diagnostic_msgs/DiagnosticStatus",
                    "diagnostic_msgs/KeyValue"]
    assert msg_definition("std_msgs/Float64").strip().endswith("float64 data")


def test_mcap_mapping_matches_topics_module():
    mp = load_mapping()
    assert mp.columns["current_cmd_A"].topics[0] == T.BENCH_CURRENT_CMD
    assert mp.columns["p_clutch_Pa"].topics == (T.BENCH_PRESSURE, T.PRESSURE)
    assert mp.columns["p_supply_Pa"].topics[0] == T.BENCH_SUPPLY_PRESSURE
    for k, name in enumerate(T.STATE_FIELDS):
        assert mp.columns[name].topics == (T.STATE,) and mp.columns[name].index == k


def test_mcap_mapping_bad_key_is_config_error(tmp_path):
    from clutch_sim_ros.errors import ConfigError

    bad = tmp_path / "m.yaml"
    bad.write_text("columns:\n  current_cmd_A: {topics: [/bench/current_cmd], type: std_msgs/msg/Float64, feild: data}\n")
    with pytest.raises(ConfigError, match=r"columns.current_cmd_A: unknown key 'feild'"):
        load_mapping(str(bad))


def test_mcap_recorded_style_bag_is_resampled_onto_current_grid(tmp_path):
    """A live recording (topics at their own receive times, no bench-log info record) reads as a BenchLog."""
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import FluidPressure
    from std_msgs.msg import Float64

    from clutch_sim_ros.io.mcap_writer import BagWriter

    out = str(tmp_path / "live.mcap")
    t0 = 1_700_000_000_000_000_000
    with BagWriter(out) as bag:
        c = bag.add_channel(T.CURRENT_CMD, "std_msgs/msg/Float64")
        p = bag.add_channel(T.PRESSURE, "sensor_msgs/msg/FluidPressure")
        for k in range(100):
            bag.write(c, serialize_message(Float64(data=0.5)), t0 + k * 1_000_000)
            bag.write(p, serialize_message(FluidPressure(fluid_pressure=1000.0 * k)), t0 + k * 1_000_000 + 500_000)
    log = read_bench_mcap(out)
    assert log.metadata["time_origin_ns"] == str(t0)
    assert log.t[0] == 0.0 and abs(log.t[-1] - 0.099) < 1e-12
    # pressure received 0.5 ms after each current sample: interpolated back onto the current grid
    assert np.allclose(log.p_clutch[1:], 1000.0 * (np.arange(1, 100) - 0.5))



def test_mcap_time_in_other_units_survives_to_the_nanosecond(tmp_path):
    """MCAP carries time as integer ns: a time_ms column (scaled on reading) comes back within 0.5 ns."""
    path = str(tmp_path / "ms.csv")
    t_ms = np.arange(500) * 1.0 + 0.25
    write_csv(path, {"time_ms": t_ms, "current_cmd_A": np.zeros(500)}, formats={"time_ms": "%.2f"})
    out = str(tmp_path / "ms.mcap")
    assert cli("convert", path, out).returncode == 0
    a, b = read_bench_csv(path), read_log(out)
    assert np.max(np.abs(a.t - b.t)) < 0.5e-9
    assert np.array_equal(np.rint(a.t * 1e9), np.rint(b.t * 1e9))
    assert np.array_equal(a.current_cmd, b.current_cmd)


def test_mcap_round_trip_any_finite_doubles(tmp_path_factory):
    """Property: BenchLog -> MCAP -> BenchLog -> exact CSV -> BenchLog keeps every finite double's bits."""
    from hypothesis import HealthCheck, given, settings
    from hypothesis import strategies as st

    from clutch_sim_ros.io.benchlog import BenchLog
    from clutch_sim_ros.io.mcap_log import write_csv_exact

    finite = st.floats(allow_nan=False, allow_infinity=False, width=64)

    @settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
    @given(st.lists(st.tuples(finite, finite, finite), min_size=2, max_size=40),
           st.integers(min_value=1, max_value=10**9), st.dictionaries(
               st.text("abcdefgh_", min_size=1, max_size=8), st.text("xyz 0123:.,", max_size=12), max_size=3))
    def check(rows, step_ns, meta):
        d = tmp_path_factory.mktemp("prop")
        n = len(rows)
        t = (np.arange(n, dtype=np.int64) * step_ns) / 1e9
        cols = np.array(rows, dtype=np.float64)
        meta = {k: v.strip() for k, v in meta.items()}
        log = BenchLog(str(d / "src.csv"), {"time_s": t, "current_cmd_A": cols[:, 0], "p_clutch_Pa": cols[:, 1],
                                           "x_piston_m": cols[:, 2]}, meta)
        write_bench_mcap(log, str(d / "a.mcap"))
        back = read_bench_mcap(str(d / "a.mcap"))
        write_csv_exact(str(d / "b.csv"), back)
        again = read_bench_csv(str(d / "b.csv"))
        for other in (back, again):
            assert list(other.columns) == list(log.columns)
            for k in log.columns:
                assert np.array_equal(other.columns[k], log.columns[k]), k
            assert other.metadata == log.metadata

    check()


def test_mcap_convert_shift_plant_bench_log_round_trips_through_every_form(tmp_path):
    """Another plant's bench log (seed 002's shift plant: one duty and one pressure column per clutch, psi at
    the edge) through `clutch-sim convert` CSV -> MCAP -> CSV and CSV -> Parquet -> CSV, bit for bit, and the
    MCAP read by rosbags with one topic per column."""
    rng = np.random.default_rng(11)
    n = 800
    t_s = np.arange(n) / 1000.0
    cols = {"time_s": t_s}
    for c in ("LR", "2ND", "UD", "OD"):
        cols[f"duty_{c}_1"] = np.where(t_s > 0.2, 0.35, 1.0) if c == "2ND" else np.ones(n)
        cols[f"p_{c}_psi"] = 40.0 + rng.normal(0.0, 0.3, n)
    cols["p_line_psi"] = 90.0 + rng.normal(0.0, 0.5, n)
    src_path = str(tmp_path / "shift_2nd.csv")
    write_csv(src_path, cols, {"plant": "shift_hydraulics", "rig": "shift-bench-2"},
              formats={k: "%.17g" for k in cols})
    src = read_log(src_path, required=("time_s",))
    assert "p_2ND_Pa" in src.columns and "duty_2ND_1" in src.columns  # psi converted to SI on reading
    bag = str(tmp_path / "shift_2nd.mcap")
    r = cli("convert", src_path, bag, "--require", "time_s,duty_2ND_1,p_2ND_Pa")
    assert r.returncode == 0, r.stderr
    assert f"{n * 9} messages on 9 topics" in r.stdout
    rb = rosbags_decoded(bag)
    assert len(rb) == n * 9 and len({topic for topic, _, _ in rb}) == 9
    for out in ("back.csv", "shift.parquet"):
        r = cli("convert", bag if out.endswith(".csv") else src_path, str(tmp_path / out), "--require", "time_s")
        assert r.returncode == 0, r.stderr
        assert_same_log(src, read_log(str(tmp_path / out), required=("time_s",)))
    # the shift plant reads the converted log as its own bench log
    from clutch_sim_ros.core.params import load_config
    from clutch_sim_ros.io.plant_log import measured_outputs

    cfg = load_config(None, plant="shift_hydraulics")
    meas = measured_outputs(cfg.plant, read_log(str(tmp_path / "back.csv"), required=("time_s",)))
    assert sorted(meas) == ["p_2ND", "p_LR", "p_OD", "p_UD", "p_line"]
    assert np.array_equal(meas["p_2ND"], src.columns["p_2ND_Pa"])
