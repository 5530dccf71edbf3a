"""DBC + E2E codec: round trips against the DBC, profile-2 CRC/counter check cases, bad DBC files."""
from __future__ import annotations

import cantools
import cantools.autosar
import crccheck
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from clutch_sim_ros.errors import CodecError, ConfigError
from clutch_sim_ros.io.can_codec import (MSG_CMD, MSG_DRIVER, MSG_PRESSURE, MSG_STATUS, E2EReceiver, E2ESender,
                                         TcuBus, check_frame, classify_error_frame, counter_delta)

BUS = TcuBus()


def cmd_frame(counter: int, current_A: float = 0.63, enable: int = 1, mode: int = 1) -> bytes:
    return BUS.encode(MSG_CMD, {"VC_CurrentSetpoint": current_A, "VC_DriverEnable": enable, "VC_DriverMode": mode},
                      counter)


def test_dbc_content_cycle_times_and_e2e_attributes():
    db = cantools.database.load_file(BUS.path)
    assert {m.name for m in db.messages} == {MSG_CMD, MSG_PRESSURE, MSG_STATUS, MSG_DRIVER}
    assert BUS.cycle_s(MSG_CMD) == pytest.approx(0.010)
    assert BUS.cycle_s(MSG_PRESSURE) == pytest.approx(0.010)
    assert BUS.cycle_s(MSG_STATUS) == pytest.approx(0.020)
    assert BUS.cycle_s(MSG_DRIVER) == pytest.approx(0.050)
    for name, e2e in BUS.e2e.items():
        assert len(e2e.data_ids) == 16 and len(set(e2e.data_ids)) == 16, name
        assert BUS.by_name[name].autosar.e2e.data_ids == list(e2e.data_ids)  # handed to cantools' helpers
    # resolutions demanded by the issue: 1 mA set-point, <= 0.01 bar pressures
    sig = {s.name: s for m in db.messages for s in m.signals}
    assert sig["VC_CurrentSetpoint"].scale == pytest.approx(0.001) and sig["VC_CurrentSetpoint"].unit == "A"
    for p in ("PR_ClutchPressure", "PR_ReducedPressure", "PR_SupplyPressure"):
        assert sig[p].scale <= 0.01 and sig[p].unit == "bar"


def test_profile2_crc_is_autosar_crc8h2f_over_payload_and_data_id():
    """Independent of cantools: CRC-8 poly 0x2F (crccheck's Crc8Autosar) over bytes 1..7 + DataIDList[counter]."""
    for counter in range(16):
        data = cmd_frame(counter, 0.5)
        data_id = BUS.e2e[MSG_CMD].data_ids[counter]
        expected = crccheck.crc.Crc8Autosar().calc(bytearray(data[1:]) + bytes([data_id]))
        assert data[0] == expected
        assert data[1] & 0xF == counter
    # the check value of CRC8H2F from the AUTOSAR CRC spec: "123456789" -> 0xDF
    assert crccheck.crc.Crc8Autosar().calc(b"123456789") == 0xDF


@settings(max_examples=200, deadline=None)
@given(current=st.integers(0, 2500), enable=st.integers(0, 1), mode=st.sampled_from([0, 1, 2]),
       counter=st.integers(0, 15))
def test_command_round_trip(current, enable, mode, counter):
    data = cmd_frame(counter, current / 1000.0, enable, mode)
    assert len(data) == 8
    v = BUS.decode(MSG_CMD, data)
    assert v["VC_CurrentSetpoint"] == pytest.approx(current / 1000.0, abs=1e-9)  # exact on the 1 mA grid
    assert (v["VC_DriverEnable"], v["VC_DriverMode"], v["VC_AliveCounter"]) == (enable, mode, counter)
    assert BUS.crc_ok(MSG_CMD, data)


@settings(max_examples=200, deadline=None)
@given(p=st.tuples(*[st.floats(-9e5, 3.1e7) for _ in range(3)]), counter=st.integers(0, 15))
def test_pressure_round_trip_within_half_lsb(p, counter):
    data = BUS.encode(MSG_PRESSURE, {"PR_ClutchPressure": p[0], "PR_ReducedPressure": p[1],
                                     "PR_SupplyPressure": p[2]}, counter)
    v = BUS.decode(MSG_PRESSURE, data)
    for got, want in zip((v["PR_ClutchPressure"], v["PR_ReducedPressure"], v["PR_SupplyPressure"]), p):
        assert abs(got - want) <= 500.0 + 1e-6  # 0.01 bar = 1000 Pa LSB, rounded


def test_status_and_driver_round_trip():
    data = BUS.encode(MSG_STATUS, {"ST_SpoolPosition": -0.00098, "ST_PistonPosition": 0.0021,
                                   "ST_CoilCurrent": 0.631, "ST_SpoolStatus": 2, "ST_PistonStatus": 2}, 5)
    v = BUS.decode(MSG_STATUS, data)
    assert v["ST_SpoolPosition"] == pytest.approx(-0.00098, abs=1e-8)
    assert v["ST_PistonPosition"] == pytest.approx(0.0021, abs=1e-7)
    assert v["ST_CoilCurrent"] == pytest.approx(0.631, abs=1e-9)
    d = BUS.encode(MSG_DRIVER, {"DS_DriverState": 2, "DS_FltCmdTimeout": 1, "DS_RxDropCount": 1234}, 0)
    w = BUS.decode(MSG_DRIVER, d)
    assert (w["DS_DriverState"], w["DS_FltCmdTimeout"], w["DS_RxDropCount"], w["DS_FltCmdE2E"]) == (2, 1, 1234, 0)


def test_encode_rejects_out_of_range_unless_saturating():
    with pytest.raises(CodecError, match="VC_CurrentSetpoint"):
        cmd_frame(0, 3.0)
    with pytest.raises(CodecError, match="not finite"):
        cmd_frame(0, float("nan"))
    data = BUS.encode(MSG_PRESSURE, {"PR_ClutchPressure": 1e9}, 0, saturate=True)
    assert BUS.decode(MSG_PRESSURE, data)["PR_ClutchPressure"] == pytest.approx(320e5)


def test_receive_checks_each_reason():
    rx = E2EReceiver(BUS, [MSG_CMD])
    assert rx.check(0xA0, cmd_frame(3)).accepted                      # first frame: accepted, reference set
    assert rx.check(0xA0, cmd_frame(3)).reason == "counter_repeat"    # same counter again
    assert rx.check(0xA0, cmd_frame(4)).accepted
    assert rx.check(0xA0, cmd_frame(7)).reason == "counter_jump"      # 4 -> 7: jump, dropped, re-synchronised
    assert rx.check(0xA0, cmd_frame(8)).accepted                      # next in sequence after the jump
    bad = bytearray(cmd_frame(9))
    bad[2] ^= 0x01                                                     # one payload bit flipped
    assert rx.check(0xA0, bytes(bad)).reason == "crc"
    assert rx.check(0xA0, cmd_frame(9)).accepted                      # a CRC error does not move the counter
    assert rx.check(0xA0, cmd_frame(10)[:7]).reason == "wrong_dlc"
    assert rx.check(0xA0, cmd_frame(10) + b"\0").reason == "wrong_dlc"
    assert rx.check(0x123, cmd_frame(10)).reason == "unknown_id"
    assert rx.check(0xA0, cmd_frame(10), is_extended_id=True).reason == "unknown_id"
    assert rx.check(0xB0, BUS.encode(MSG_PRESSURE, {}, 0)).reason == "not_rx"
    assert rx.check(0xA0, cmd_frame(10), is_remote_frame=True).reason == "remote_frame"
    assert rx.check(0xA0, cmd_frame(10), is_error_frame=True).reason == "error_frame"
    # a frame with a valid CRC but a set-point above the DBC range (raw 3000 mA) or an undefined mode
    msg = BUS.by_name[MSG_CMD]
    raw = bytearray(msg.encode({"VC_CRC": 0, "VC_AliveCounter": 10, "VC_DriverMode": 1, "VC_DriverEnable": 1,
                                "VC_CurrentSetpoint": 2.5}, strict=False))
    raw[2:4] = (3000).to_bytes(2, "little")
    hot = bytes(cantools.autosar.apply_profile2_crc(bytes(raw), msg))
    assert rx.check(0xA0, hot).reason == "out_of_range"
    undefined_mode = bytes(cantools.autosar.apply_profile2_crc(
        msg.encode({"VC_CRC": 0, "VC_AliveCounter": 11, "VC_DriverMode": 5, "VC_DriverEnable": 1,
                    "VC_CurrentSetpoint": 0.5}, strict=False), msg))
    assert rx.check(0xA0, undefined_mode).reason == "out_of_range"
    counts = {k: v for k, v in rx.dropped.items() if v}
    assert counts == {"counter_repeat": 1, "counter_jump": 1, "crc": 1, "wrong_dlc": 2, "unknown_id": 2,
                      "not_rx": 1, "remote_frame": 1, "error_frame": 1, "out_of_range": 2}
    assert rx.accepted == 4


def test_counter_wraps_and_max_delta_allows_lost_frames():
    assert counter_delta(0, 15) == 1 and counter_delta(15, 0) == 15
    res, last = check_frame(BUS, 0xA0, cmd_frame(0), 15, accept=[MSG_CMD])
    assert res.accepted and last == 0
    res, last = check_frame(BUS, 0xA0, cmd_frame(3), 0, accept=[MSG_CMD], max_delta_counter=3)
    assert res.accepted and res.lost == 2
    res, last = check_frame(BUS, 0xA0, cmd_frame(8), 3, accept=[MSG_CMD], max_delta_counter=3)
    assert res.reason == "counter_jump" and last == 8


def test_sender_counts_0_to_15_and_wraps():
    s = E2ESender(BUS, MSG_CMD)
    counters = [s.frame({"VC_CurrentSetpoint": 0.1})[1] & 0xF for _ in range(20)]
    assert counters == list(range(16)) + [0, 1, 2, 3]


def test_error_frame_classification():
    assert classify_error_frame(0x040, b"") == {"bus_off"}
    assert "error_passive" in classify_error_frame(0x004, bytes([0, 0x10, 0, 0, 0, 0, 0, 0]))
    assert "error_warning" in classify_error_frame(0x004, bytes([0, 0x08]))
    assert classify_error_frame(0x080, b"") == {"bus_error"}


def test_bad_dbc_is_one_clear_config_error(tmp_path):
    missing = tmp_path / "nope.dbc"
    with pytest.raises(ConfigError, match="nope.dbc"):
        TcuBus(str(missing))
    garbage = tmp_path / "garbage.dbc"
    garbage.write_text("BO_ this is not a dbc\n")
    with pytest.raises(ConfigError, match="garbage.dbc"):
        TcuBus(str(garbage))
    text = open(BUS.path).read()
    no_ids = tmp_path / "short_ids.dbc"
    no_ids.write_text(text.replace('BA_ "E2EDataIDList" BO_ 160 "', 'BA_ "E2EDataIDList" BO_ 160 "1,2,3;'))
    with pytest.raises(ConfigError, match="TCU_ValveCmd.*E2EDataIDList"):
        TcuBus(str(no_ids))
