"""Rebuild a valid, indexed MCAP from a damaged one (recorder SIGKILLed, power loss, truncated copy).

A killed writer leaves: magic, header, complete chunks (each followed by its message indexes), maybe a
partly written last chunk, and no summary/footer. We walk the records from the start, stop at the first
record that runs past the end of the file, and keep every chunk that is complete and passes its CRC.
Good chunks are copied byte for byte (with their message indexes when those are complete and agree
with the chunk; otherwise the index is rebuilt from the chunk's records), so recovery runs at
decompression speed; a fresh summary (schemas, channels, statistics, chunk and metadata indexes) and
footer are written after them, and for a rosbag2 directory a new metadata.yaml. The input is opened
read-only and never modified; the output appears only when complete (temp name + rename).
"""

from __future__ import annotations

import mmap
import os
import shutil
import struct
import zlib
from dataclasses import dataclass, field
from types import SimpleNamespace
from typing import Any

import yaml
from mcap.data_stream import RecordBuilder
from mcap.records import Channel, ChunkIndex, DataEnd, Header, MessageIndex, Metadata, MetadataIndex, Schema, Statistics

from ..errors import CodecError
from .mcap_file import MCAP_MAGIC, find_mcap_file
from .mcap_writer import LIBRARY, ROS_DISTRO, bag_metadata, is_directory_target, mcap_path_in_dir

__all__ = ["RecoveryReport", "scan", "recover", "default_output"]

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_MESSAGE_INDEX, OP_METADATA, OP_DATA_END = 0x07, 0x0C, 0x0F
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_REC = struct.Struct("<BQ")
_MSG = struct.Struct("<HIQQ")


@dataclass
class RecoveryReport:
    path: str
    size: int
    profile: str = ""
    complete: bool = False  # had a data-end record (file was closed properly)
    chunks_ok: int = 0
    chunks_bad: int = 0  # complete on disk but failed CRC/decompression (skipped)
    bad_chunk_offsets: list[int] = field(default_factory=list)
    orphans: int = 0  # messages whose channel definition was in a lost chunk
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    t_first_ns: int | None = None
    t_last_ns: int | None = None
    good_bytes: int = 0  # offset where the usable data ends
    lost_bytes: int = 0
    lost_span_ns: int | None = None  # time span of a partly written chunk, from its header
    lost_what: str = ""
    indexes_rebuilt: int = 0

    def summary_line(self) -> str:
        span = 0.0 if self.t_first_ns is None or self.t_last_ns is None else (self.t_last_ns - self.t_first_ns) / 1e9
        parts = [
            f"recovered {self.messages} messages on {len(self.per_topic)} topics ({span:.3f} s) "
            f"from {self.chunks_ok} complete chunks"
        ]
        if self.complete:
            parts.append("the file was closed properly" + ("" if self.chunks_bad or self.orphans else ": nothing lost"))
        else:
            lost = f"lost: {self.lost_bytes} bytes at the end ({self.lost_what})"
            if self.lost_span_ns is not None:
                lost += f", a partly written chunk covering {self.lost_span_ns / 1e9:.3f} s"
            lost += "; plus whatever the writer still held in memory (at most one chunk, <= 1 s at default settings)"
            parts.append(lost)
        if self.chunks_bad:
            parts.append(
                f"{self.chunks_bad} corrupt chunk(s) skipped (at byte {', '.join(map(str, self.bad_chunk_offsets))})"
            )
        if self.orphans:
            parts.append(f"{self.orphans} messages dropped: their channel was defined in a lost chunk")
        return "; ".join(parts)


def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    return bytes(buf[pos : pos + n]).decode("utf-8"), pos + n


def _map(buf, pos: int) -> tuple[dict[str, str], int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    end = pos + n
    out: dict[str, str] = {}
    while pos < end:
        k, pos = _string(buf, pos)
        v, pos = _string(buf, pos)
        out[k] = v
    return out, end


def _rec(record) -> bytes:
    b = RecordBuilder()
    record.write(b)
    return b.end()


@dataclass
class _Chunk:
    src_offset: int
    record: bytes  # the chunk record, verbatim (or rebuilt)
    start: int
    end: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    counts: dict[int, int]
    data: bytes  # uncompressed records (for an index rebuild)
    index: dict[int, bytes] = field(default_factory=dict)  # copied message-index records per channel


class _State:
    bag_info: dict[str, Any]  # set by _write
    file_name: str  # set by recover before _write (absent while scanning)

    def __init__(self, report: RecoveryReport):
        self.report = report
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, tuple[int, str, str, dict[str, str]]] = {}
        self.chunks: list[_Chunk] = []
        self.metadata: list[tuple[str, dict[str, str]]] = []
        self.loose: list[tuple[int, int, int, int, bytes]] = []  # messages outside chunks

    def schema(self, buf, pos: int) -> None:
        (sid,) = _U16.unpack_from(buf, pos)
        name, pos = _string(buf, pos + 2)
        enc, pos = _string(buf, pos)
        (n,) = _U32.unpack_from(buf, pos)
        self.schemas[sid] = (name, enc, bytes(buf[pos + 4 : pos + 4 + n]))

    def channel(self, buf, pos: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, pos)
        topic, pos = _string(buf, pos + 4)
        enc, pos = _string(buf, pos)
        meta, pos = _map(buf, pos)
        self.channels[cid] = (sid, topic, enc, meta)

    def chunk_records(self, data: bytes) -> dict[int, int]:
        """Define schemas/channels found in a chunk; count its messages per channel."""
        counts: dict[int, int] = {}
        pos, end = 0, len(data)
        unpack_rec, unpack_u16 = _REC.unpack_from, _U16.unpack_from
        while pos < end:
            op, n = unpack_rec(data, pos)
            body = pos + 9
            if body + n > end:
                raise ValueError("inner record runs past the chunk")
            if op == OP_MESSAGE:
                (cid,) = unpack_u16(data, body)
                counts[cid] = counts.get(cid, 0) + 1
            elif op == OP_SCHEMA:
                self.schema(data, body)
            elif op == OP_CHANNEL:
                self.channel(data, body)
            pos = body + n
        return counts


def _decompress(path: str, compression: str, data: bytes, size: int) -> bytes:
    if compression == "":
        return data
    if compression == "zstd":
        import zstandard

        return zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    if compression == "lz4":
        import lz4.frame

        return lz4.frame.decompress(data)
    raise CodecError(f"{path}: unsupported chunk compression {compression!r}")


def _preload_summary(mm, st: _State) -> None:
    """A file with a footer repeats schemas/channels in its summary: use them, in case a chunk is lost."""
    size = len(mm)
    if size < 8 + 29 or mm[size - 8 :] != MCAP_MAGIC:
        return
    foot = size - 8 - 29
    op, n = _REC.unpack_from(mm, foot)
    if op != OP_FOOTER or n != 20:
        return
    (summary_start,) = _U64.unpack_from(mm, foot + 9)
    if not (0 < summary_start < foot):
        return
    pos = summary_start
    try:
        while pos + 9 <= foot:
            op, n = _REC.unpack_from(mm, pos)
            if op == OP_SCHEMA:
                st.schema(mm, pos + 9)
            elif op == OP_CHANNEL:
                st.channel(mm, pos + 9)
            pos += 9 + n
    except (struct.error, UnicodeDecodeError):
        return


def _walk(path: str, mm, st: _State) -> None:
    report = st.report
    size = len(mm)
    if size < 8 or mm[:8] != MCAP_MAGIC:
        raise CodecError(f"{path}: not an MCAP file (bad magic at byte 0)")
    _preload_summary(mm, st)
    pos = 8
    last_chunk: _Chunk | None = None
    while True:
        if pos + 9 > size:
            report.lost_what = "a cut-off record header" if pos < size else "nothing after the last record"
            break
        op, n = _REC.unpack_from(mm, pos)
        body = pos + 9
        if body + n > size:
            report.lost_what = f"record 0x{op:02x} at byte {pos} cut off ({body + n - size} bytes missing)"
            if op == OP_CHUNK and body + 16 <= size:
                start, end_t = struct.unpack_from("<QQ", mm, body)
                report.lost_span_ns = end_t - start if end_t >= start else None
            break
        if op != OP_MESSAGE_INDEX:
            last_chunk = None
        if op == OP_HEADER:
            report.profile, _ = _string(mm, body)
        elif op == OP_SCHEMA:
            st.schema(mm, body)
        elif op == OP_CHANNEL:
            st.channel(mm, body)
        elif op == OP_MESSAGE:
            cid, seq, log_time, pub_time = _MSG.unpack_from(mm, body)
            st.loose.append((cid, seq, log_time, pub_time, bytes(mm[body + _MSG.size : body + n])))
        elif op == OP_CHUNK:
            start, end_t, usize, crc = struct.unpack_from("<QQQI", mm, body)
            comp, p = _string(mm, body + 28)
            (rlen,) = _U64.unpack_from(mm, p)
            try:
                data = _decompress(path, comp, bytes(mm[p + 8 : p + 8 + rlen]), usize)
                if len(data) != usize or (crc and zlib.crc32(data) != crc):
                    raise ValueError("size/CRC mismatch")
                counts = st.chunk_records(data)
                last_chunk = _Chunk(pos, bytes(mm[pos : body + n]), start, end_t, comp, rlen, usize, counts, data)
                st.chunks.append(last_chunk)
                report.chunks_ok += 1
            except CodecError:
                raise
            except Exception:  # noqa: BLE001 - any decode failure means this chunk is unusable
                report.chunks_bad += 1
                report.bad_chunk_offsets.append(pos)
        elif op == OP_MESSAGE_INDEX and last_chunk is not None:
            (cid,) = _U16.unpack_from(mm, body)
            last_chunk.index[cid] = bytes(mm[pos : body + n])
        elif op == OP_METADATA:
            name, p = _string(mm, body)
            meta, _ = _map(mm, p)
            if name != "rosbag2":  # rebuilt on writing
                st.metadata.append((name, meta))
        elif op == OP_DATA_END:
            report.complete = True
            pos = body + n
            break
        elif op == OP_FOOTER:
            break
        pos = body + n
        report.good_bytes = pos
    if report.complete:
        report.good_bytes = pos
    report.lost_bytes = 0 if report.complete else size - report.good_bytes
    _tally(st)


def _usable(st: _State, cid: int) -> bool:
    return cid in st.channels and st.channels[cid][0] in st.schemas


def _tally(st: _State) -> None:
    r = st.report
    for ch in st.chunks:
        for cid, n in ch.counts.items():
            if _usable(st, cid):
                topic = st.channels[cid][1]
                r.per_topic[topic] = r.per_topic.get(topic, 0) + n
                r.messages += n
            else:
                r.orphans += n
        if ch.counts:
            r.t_first_ns = ch.start if r.t_first_ns is None else min(r.t_first_ns, ch.start)
            r.t_last_ns = ch.end if r.t_last_ns is None else max(r.t_last_ns, ch.end)
    for cid, _, t, _, _ in st.loose:
        if _usable(st, cid):
            topic = st.channels[cid][1]
            r.per_topic[topic] = r.per_topic.get(topic, 0) + 1
            r.messages += 1
            r.t_first_ns = t if r.t_first_ns is None else min(r.t_first_ns, t)
            r.t_last_ns = t if r.t_last_ns is None else max(r.t_last_ns, t)
        else:
            r.orphans += 1


def _rebuild_chunk(st: _State, ch: _Chunk | None, loose: list | None = None) -> _Chunk:
    """Re-encode a chunk (dropping orphan messages) and build its message indexes from its records."""
    import zstandard

    out = bytearray()
    entries: dict[int, list[tuple[int, int]]] = {}
    t_min, t_max = None, None

    def add_msg(cid: int, t: int, rec: bytes) -> None:
        nonlocal t_min, t_max
        entries.setdefault(cid, []).append((t, len(out)))
        out.extend(rec)
        t_min = t if t_min is None else min(t_min, t)
        t_max = t if t_max is None else max(t_max, t)

    if ch is not None:
        data, pos = ch.data, 0
        while pos < len(data):
            op, n = _REC.unpack_from(data, pos)
            rec = data[pos : pos + 9 + n]
            if op == OP_MESSAGE:
                cid, _, t, _ = _MSG.unpack_from(data, pos + 9)
                if _usable(st, cid):
                    add_msg(cid, t, rec)
            else:
                out.extend(rec)
            pos += 9 + n
    for cid, seq, t, pub, payload in loose or ():
        if _usable(st, cid):
            add_msg(cid, t, _REC.pack(OP_MESSAGE, _MSG.size + len(payload)) + _MSG.pack(cid, seq, t, pub) + payload)
    raw = bytes(out)
    comp = zstandard.ZstdCompressor().compress(raw)
    start = t_min if t_min is not None else 0
    end = t_max if t_max is not None else 0
    body = (
        struct.pack("<QQQI", start, end, len(raw), zlib.crc32(raw))
        + _U32.pack(4)
        + b"zstd"
        + _U64.pack(len(comp))
        + comp
    )
    record = _REC.pack(OP_CHUNK, len(body)) + body
    index = {cid: _rec(MessageIndex(channel_id=cid, records=sorted(e))) for cid, e in entries.items()}
    counts = {cid: len(e) for cid, e in entries.items()}
    return _Chunk(ch.src_offset if ch else 0, record, start, end, "zstd", len(comp), len(raw), counts, raw, index)


def _index_ok(ch: _Chunk) -> bool:
    if set(ch.index) != set(ch.counts):
        return False
    return all((len(ch.index[c]) - 9 - 2 - 4) // 16 == n for c, n in ch.counts.items())


def _write(st: _State, fh) -> dict[int, int]:
    """Write the recovered file; returns message counts per channel."""
    report = st.report
    chunks = []
    for ch in st.chunks:
        if not ch.counts:
            continue
        if any(not _usable(st, c) for c in ch.counts) or not _index_ok(ch):
            ch = _rebuild_chunk(st, ch)
            report.indexes_rebuilt += 1
        if ch.counts:
            chunks.append(ch)
    if st.loose:
        chunks.append(_rebuild_chunk(st, None, st.loose))
    fh.write(MCAP_MAGIC)
    fh.write(_rec(Header(profile="ros2", library=LIBRARY)))
    used_channels = sorted(c for c in st.channels if _usable(st, c))
    # schemas and channels first in the data section too (as a streaming reader expects)
    for sid in sorted({st.channels[c][0] for c in used_channels}):
        name, enc, data = st.schemas[sid]
        fh.write(_rec(Schema(id=sid, name=name, encoding=enc, data=data)))
    for cid in used_channels:
        sid, topic, enc, meta = st.channels[cid]
        fh.write(_rec(Channel(id=cid, schema_id=sid, topic=topic, message_encoding=enc, metadata=meta)))
    counts: dict[int, int] = {}
    chunk_indexes = []
    for ch in chunks:
        off = fh.tell()
        fh.write(ch.record)
        mi_start = fh.tell()
        offsets = {}
        for cid in sorted(ch.index):
            offsets[cid] = fh.tell()
            fh.write(ch.index[cid])
        chunk_indexes.append(
            ChunkIndex(
                message_start_time=ch.start,
                message_end_time=ch.end,
                chunk_start_offset=off,
                chunk_length=len(ch.record),
                message_index_offsets=offsets,
                message_index_length=fh.tell() - mi_start,
                compression=ch.compression,
                compressed_size=ch.compressed_size,
                uncompressed_size=ch.uncompressed_size,
            )
        )
        for cid, n in ch.counts.items():
            counts[cid] = counts.get(cid, 0) + n
    metas = list(st.metadata)
    topics = []
    for cid in used_channels:
        sid, topic, enc, meta = st.channels[cid]
        try:
            qos = yaml.safe_load(meta.get("offered_qos_profiles", "")) or []
        except yaml.YAMLError:
            qos = []
        topics.append(
            SimpleNamespace(
                topic=topic,
                type=st.schemas[sid][0],
                qos_list=qos if isinstance(qos, list) else [],
                hash=meta.get("topic_type_hash", ""),
                count=counts.get(cid, 0),
            )
        )
    t0 = min((c.start for c in chunks), default=0)
    t1 = max((c.end for c in chunks), default=0)
    st.bag_info = bag_metadata(
        os.path.basename(getattr(st, "file_name", "recovered.mcap")), topics, t0, max(0, t1 - t0)
    )
    metas.append(
        (
            "rosbag2",
            {
                "serialized_metadata": yaml.safe_dump(st.bag_info, default_flow_style=False, sort_keys=False).strip(),
                "ros_distro": ROS_DISTRO,
            },
        )
    )
    metas.append(
        (
            "recovered",
            {
                "source": os.path.basename(report.path),
                "lost_bytes": str(report.lost_bytes),
                "summary": report.summary_line(),
            },
        )
    )
    meta_indexes = []
    for name, meta in metas:
        b = _rec(Metadata(name=name, metadata=meta))
        meta_indexes.append(MetadataIndex(offset=fh.tell(), length=len(b), name=name))
        fh.write(b)
    fh.write(_rec(DataEnd(data_section_crc=0)))
    summary_start = fh.tell()
    parts = [
        _rec(Schema(id=sid, name=st.schemas[sid][0], encoding=st.schemas[sid][1], data=st.schemas[sid][2]))
        for sid in sorted({st.channels[c][0] for c in used_channels})
    ]
    parts += [
        _rec(
            Channel(
                id=cid,
                schema_id=st.channels[cid][0],
                topic=st.channels[cid][1],
                message_encoding=st.channels[cid][2],
                metadata=st.channels[cid][3],
            )
        )
        for cid in used_channels
    ]
    parts.append(
        _rec(
            Statistics(
                message_count=sum(counts.values()),
                schema_count=len({st.channels[c][0] for c in used_channels}),
                channel_count=len(used_channels),
                attachment_count=0,
                metadata_count=len(metas),
                chunk_count=len(chunks),
                message_start_time=t0,
                message_end_time=t1,
                channel_message_counts=dict(counts),
            )
        )
    )
    parts += [_rec(m) for m in meta_indexes]
    parts += [_rec(c) for c in chunk_indexes]
    summary = b"".join(parts)
    fh.write(summary)
    footer_head = _REC.pack(OP_FOOTER, 20) + _U64.pack(summary_start) + _U64.pack(0)
    fh.write(footer_head + _U32.pack(zlib.crc32(footer_head, zlib.crc32(summary))))
    fh.write(MCAP_MAGIC)
    return counts


def scan(path: str) -> RecoveryReport:
    """Dry run: what `recover` would keep and lose."""
    fpath = find_mcap_file(path)
    with open(fpath, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        report = RecoveryReport(fpath, size)
        if size == 0:
            raise CodecError(f"{fpath}: empty file")
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            _walk(fpath, mm, _State(report))
    return report


def default_output(path: str) -> str:
    p = os.path.normpath(path)
    if os.path.isdir(p):
        return p + "_recovered"
    root, ext = os.path.splitext(p)
    return f"{root}.recovered{ext or '.mcap'}"


def recover(path: str, out: str | None = None, *, force: bool = False) -> tuple[RecoveryReport, str]:
    """Write a valid copy of everything recoverable from `path` to `out` (atomic); returns (report, out)."""
    if not os.path.exists(path):
        raise CodecError(f"{path}: no such file or directory")
    fpath = find_mcap_file(path)
    out = out or default_output(path)
    if os.path.abspath(out) in (os.path.abspath(path), os.path.abspath(fpath)):
        raise CodecError(f"{out}: would overwrite the damaged original (choose another --out)")
    if os.path.exists(out) and not force:
        raise CodecError(f"{out}: exists (use --force to overwrite)")
    directory = is_directory_target(out)
    tmp_root = f"{out.rstrip(os.sep)}.tmp{os.getpid()}"
    final_file = mcap_path_in_dir(out) if directory else out
    tmp_file = os.path.join(tmp_root, os.path.basename(final_file)) if directory else tmp_root
    with open(fpath, "rb") as src:
        size = os.fstat(src.fileno()).st_size
        if size == 0:
            raise CodecError(f"{fpath}: empty file")
        report = RecoveryReport(fpath, size)
        st = _State(report)
        with mmap.mmap(src.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            _walk(fpath, mm, st)
    if report.profile and report.profile != "ros2":
        raise CodecError(f"{fpath}: MCAP profile is {report.profile!r}, expected 'ros2'")
    if report.messages == 0:
        raise CodecError(f"{fpath}: no complete chunk with messages to recover ({report.lost_what or 'empty'})")
    st.file_name = os.path.basename(final_file)
    try:
        if directory:
            os.makedirs(tmp_root)
        with open(tmp_file, "wb") as fh:
            _write(st, fh)
            fh.flush()
            os.fsync(fh.fileno())
        if directory:
            with open(os.path.join(tmp_root, "metadata.yaml"), "w", encoding="utf-8") as fh:
                fh.write(
                    yaml.safe_dump(
                        {"rosbag2_bagfile_information": st.bag_info}, default_flow_style=False, sort_keys=False
                    )
                )
        if os.path.exists(out):  # --force
            shutil.rmtree(out) if os.path.isdir(out) else os.unlink(out)
        os.replace(tmp_root, out)
    except BaseException:
        if os.path.isdir(tmp_root):
            shutil.rmtree(tmp_root, ignore_errors=True)
        elif os.path.exists(tmp_root):
            os.unlink(tmp_root)
        raise
    return report, out
