"""Property-based fuzz of the bridge's receive path: random IDs, DLCs and bytes never raise and never reach
the plant unless valid (valid = judged by an independent oracle written from the DBC and the E2E spec)."""
from __future__ import annotations

import can
import crccheck
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from clutch_sim_ros.io.can_codec import MSG_CMD, TcuBus
from clutch_sim_ros.nodes.can_bridge_node import BridgeCore

BUS = TcuBus()
CMD_ID = BUS.frame_id(MSG_CMD)
DATA_IDS = BUS.e2e[MSG_CMD].data_ids


def oracle_valid(frame: can.Message, last: int | None) -> tuple[bool, int | None]:
    """Independent re-statement of the rules: ID/DLC, CRC8H2F(bytes 1..7 + DataID[ctr]), counter +1, ranges."""
    d = bytes(frame.data)
    if frame.is_error_frame or frame.is_remote_frame or frame.is_extended_id or frame.arbitration_id != CMD_ID:
        return False, last
    if len(d) != 8:
        return False, last
    if crccheck.crc.Crc8Autosar().calc(d[1:] + bytes([DATA_IDS[d[1] & 0xF]])) != d[0]:
        return False, last
    ctr = d[1] & 0xF
    if last is not None and (ctr - last) % 16 != 1:
        return False, (last if (ctr - last) % 16 == 0 else ctr)
    mode = (d[1] >> 4) & 0x7
    current_mA = int.from_bytes(d[2:4], "little")
    return (mode in (0, 1, 2) and current_mA <= 2500), ctr


def _valid_payload(ctr: int, mA: int, mode: int, enable: int) -> bytes:
    return BUS.encode(MSG_CMD, {"VC_CurrentSetpoint": mA / 1000, "VC_DriverMode": mode, "VC_DriverEnable": enable},
                      ctr)


random_frame = st.builds(
    lambda fid, ext, data, rtr, err: can.Message(arbitration_id=fid, is_extended_id=ext, data=data,
                                                 is_remote_frame=rtr and not err, is_error_frame=err),
    st.one_of(st.sampled_from([CMD_ID, 0xB0, 0xB1, 0xB2, 0x0, 0x7FF]), st.integers(0, 0x7FF)),
    st.booleans(), st.binary(min_size=0, max_size=8), st.booleans() | st.just(False), st.just(False) | st.booleans())


@st.composite
def near_valid_frame(draw):
    """A valid command frame, possibly mutated in one way (so valid frames and near-misses both occur)."""
    data = bytearray(_valid_payload(draw(st.integers(0, 15)), draw(st.integers(0, 2500)),
                                    draw(st.sampled_from([0, 1, 2])), draw(st.integers(0, 1))))
    how = draw(st.sampled_from(["none", "none", "bitflip", "truncate", "extend", "raw_current"]))
    if how == "bitflip":
        i = draw(st.integers(0, 63))
        data[i // 8] ^= 1 << (i % 8)
    elif how == "truncate":
        data = data[: draw(st.integers(0, 7))]
    elif how == "extend":  # a CAN FD frame with a longer payload
        data = data + bytes(draw(st.sampled_from([4, 8, 56])))
    elif how == "raw_current":  # re-CRC a frame with an out-of-range raw set-point: only the range check stops it
        data[2:4] = draw(st.integers(2501, 65535)).to_bytes(2, "little")
        data[0] = crccheck.crc.Crc8Autosar().calc(bytes(data[1:]) + bytes([DATA_IDS[data[1] & 0xF]]))
    return can.Message(arbitration_id=CMD_ID, is_extended_id=False, data=bytes(data), is_fd=len(data) > 8)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(frames=st.lists(st.one_of(random_frame, near_valid_frame()), min_size=1, max_size=40))
def test_receive_path_never_raises_and_only_valid_frames_command(frames):
    core = BridgeCore(BUS)
    last = None
    now = 0.0
    for f in frames:
        now += 0.001
        before_accepted = core.commands_accepted
        out = core.on_frames([f], now)          # must never raise
        valid, last = oracle_valid(f, last)
        assert (out is not None) == valid, (f, valid)
        assert core.commands_accepted == before_accepted + int(valid)
        if valid:
            d = bytes(f.data)
            mode, enable = (d[1] >> 4) & 0x7, d[1] >> 7
            expect = int.from_bytes(d[2:4], "little") / 1000 if (mode == 1 and enable) else 0.0
            assert abs(out - expect) < 1e-9
    assert core.commands_accepted + core.receiver.dropped_total == len(frames)
