"""Rebuild a valid, indexed MCAP from a damaged one (recorder SIGKILLed, power loss, truncated copy).

A killed writer leaves: magic, header, complete chunks (each followed by its message indexes), maybe a
partly written last chunk, and no summary/footer. We walk the records from the start, keep every
schema, channel, message and metadata record of every chunk that is complete and passes its CRC, stop
at the first record that runs past the end of the file, and write a new file with a fresh summary (and
for a rosbag2 directory a new metadata.yaml). The input is opened read-only and never modified.
"""
from __future__ import annotations

import mmap
import os
import shutil
import struct
import zlib
from dataclasses import dataclass, field
import yaml

from ..errors import CodecError
from .mcap_log import MCAP_MAGIC, find_mcap_file
from .mcap_writer import BagWriter

__all__ = ["RecoveryReport", "scan", "recover", "default_output"]

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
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
    complete: bool = False                 # had a data-end record (file was closed properly)
    chunks_ok: int = 0
    chunks_bad: int = 0                    # complete on disk but failed CRC/decompression (skipped)
    bad_chunk_offsets: list[int] = field(default_factory=list)
    orphans: int = 0                       # messages whose channel definition was in a lost chunk
    messages: int = 0
    per_topic: dict[str, int] = field(default_factory=dict)
    t_first_ns: int | None = None
    t_last_ns: int | None = None
    good_bytes: int = 0                    # offset where the usable data ends
    lost_bytes: int = 0
    lost_span_ns: int | None = None        # time span of a partly written chunk, from its header
    lost_what: str = ""

    def summary_line(self) -> str:
        span = 0.0 if self.t_first_ns is None else (self.t_last_ns - self.t_first_ns) / 1e9
        parts = [f"recovered {self.messages} messages on {len(self.per_topic)} topics ({span:.3f} s) "
                 f"from {self.chunks_ok} complete chunks"]
        if self.complete:
            parts.append("the file was closed properly" + ("" if self.chunks_bad or self.orphans else ": nothing lost"))
        else:
            lost = f"lost: {self.lost_bytes} bytes at the end ({self.lost_what})"
            if self.lost_span_ns is not None:
                lost += f", a partly written chunk covering {self.lost_span_ns / 1e9:.3f} s"
            lost += "; plus whatever the writer still held in memory (at most one chunk, <= 1 s at default settings)"
            parts.append(lost)
        if self.chunks_bad:
            parts.append(f"{self.chunks_bad} corrupt chunk(s) skipped (at byte {', '.join(map(str, self.bad_chunk_offsets))})")
        if self.orphans:
            parts.append(f"{self.orphans} messages dropped: their channel was defined in a lost chunk")
        return "; ".join(parts)


def _string(buf, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    return bytes(buf[pos:pos + n]).decode("utf-8"), pos + n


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


class _Sink:
    """Collects records in file order; emits them into a BagWriter (or just counts when dry)."""

    def __init__(self, report: RecoveryReport, writer: BagWriter | None):
        self.report, self.writer = report, writer
        self.schemas: dict[int, tuple[str, str, bytes]] = {}
        self.channels: dict[int, tuple[int, str, str, dict[str, str]]] = {}
        self.out_ids: dict[int, int] = {}
        self.metadata: list[tuple[str, dict[str, str]]] = []

    def schema(self, buf, pos: int) -> None:
        (sid,) = _U16.unpack_from(buf, pos)
        name, pos = _string(buf, pos + 2)
        enc, pos = _string(buf, pos)
        (n,) = _U32.unpack_from(buf, pos)
        self.schemas[sid] = (name, enc, bytes(buf[pos + 4:pos + 4 + n]))

    def channel(self, buf, pos: int) -> None:
        cid, sid = struct.unpack_from("<HH", buf, pos)
        topic, pos = _string(buf, pos + 4)
        enc, pos = _string(buf, pos)
        meta, pos = _map(buf, pos)
        self.channels[cid] = (sid, topic, enc, meta)

    def _out_channel(self, cid: int) -> int:
        oid = self.out_ids.get(cid)
        if oid is not None:
            return oid
        if cid not in self.channels or self.channels[cid][0] not in self.schemas:
            return -1
        sid, topic, enc, meta = self.channels[cid]
        name, senc, data = self.schemas[sid]
        try:
            qos = yaml.safe_load(meta.get("offered_qos_profiles", "")) or None
        except yaml.YAMLError:
            qos = None
        if self.writer is None:
            oid = cid
        else:
            if enc != "cdr":
                raise CodecError(f"{self.report.path}: channel {topic}: encoding {enc!r} is not ros2 'cdr'")
            oid = self.writer.add_channel(topic, name, qos if isinstance(qos, list) else None, schema_data=data,
                                          schema_encoding=senc, type_hash_str=meta.get("topic_type_hash", ""))
        self.out_ids[cid] = oid
        return oid

    def message(self, buf, pos: int, end: int) -> None:
        cid, seq, log_time, pub_time = _MSG.unpack_from(buf, pos)
        oid = self._out_channel(cid)
        if oid < 0:
            self.report.orphans += 1
            return
        if self.writer is not None:
            self.writer.write(oid, bytes(buf[pos + _MSG.size:end]), log_time, pub_time, seq)
        r = self.report
        r.messages += 1
        topic = self.channels[cid][1]
        r.per_topic[topic] = r.per_topic.get(topic, 0) + 1
        if r.t_first_ns is None or log_time < r.t_first_ns:
            r.t_first_ns = log_time
        if r.t_last_ns is None or log_time > r.t_last_ns:
            r.t_last_ns = log_time

    def records(self, buf, pos: int, end: int) -> None:
        while pos < end:
            op, n = _REC.unpack_from(buf, pos)
            body = pos + 9
            if body + n > end:
                raise ValueError("inner record runs past the chunk")
            if op == OP_SCHEMA:
                self.schema(buf, body)
            elif op == OP_CHANNEL:
                self.channel(buf, body)
            elif op == OP_MESSAGE:
                self.message(buf, body, body + n)
            pos = body + n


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


def _preload_summary(mm, sink: _Sink) -> None:
    """A file with a footer repeats schemas/channels in its summary: use them, in case a chunk is lost."""
    size = len(mm)
    if size < 8 + 29 or mm[size - 8:] != MCAP_MAGIC:
        return
    foot = size - 8 - 29
    op, n = _REC.unpack_from(mm, foot)
    if op != OP_FOOTER or n != 20:
        return
    (summary_start,) = _U64.unpack_from(mm, foot + 9)
    pos = summary_start
    if not (0 < summary_start < foot):
        return
    try:
        while pos + 9 <= foot:
            op, n = _REC.unpack_from(mm, pos)
            if op == OP_SCHEMA:
                sink.schema(mm, pos + 9)
            elif op == OP_CHANNEL:
                sink.channel(mm, pos + 9)
            pos += 9 + n
    except (struct.error, UnicodeDecodeError):
        return


def _walk(path: str, mm, report: RecoveryReport, sink: _Sink) -> None:
    size = len(mm)
    if size < 8 or mm[:8] != MCAP_MAGIC:
        raise CodecError(f"{path}: not an MCAP file (bad magic at byte 0)")
    _preload_summary(mm, sink)
    pos = 8
    while True:
        if pos + 9 > size:
            report.lost_what = "a cut-off record header" if pos < size else "nothing after the last record"
            break
        op, n = _REC.unpack_from(mm, pos)
        body = pos + 9
        if op == OP_CHUNK and body + 40 <= size:
            start, end_t = struct.unpack_from("<QQ", mm, body)
            span = end_t - start if end_t >= start else None
        else:
            span = None
        if body + n > size:
            report.lost_what = f"record 0x{op:02x} at byte {pos} cut off ({body + n - size} bytes missing)"
            if op == OP_CHUNK:
                report.lost_span_ns = span
            break
        if op == OP_HEADER:
            report.profile, _ = _string(mm, body)
        elif op == OP_SCHEMA:
            sink.schema(mm, body)
        elif op == OP_CHANNEL:
            sink.channel(mm, body)
        elif op == OP_MESSAGE:
            sink.message(mm, body, body + n)
        elif op == OP_CHUNK:
            _, _, usize, crc = struct.unpack_from("<QQQI", mm, body)
            comp, p = _string(mm, body + 28)
            (rlen,) = _U64.unpack_from(mm, p)
            try:
                data = _decompress(path, comp, bytes(mm[p + 8:p + 8 + rlen]), usize)
                if len(data) != usize or (crc and zlib.crc32(data) != crc):
                    raise ValueError("size/CRC mismatch")
                # the CRC has passed: the records inside are as the writer made them
                sink.records(data, 0, len(data))
                report.chunks_ok += 1
            except CodecError:
                raise
            except Exception:  # noqa: BLE001 - any decode failure means this chunk is unusable
                report.chunks_bad += 1
                report.bad_chunk_offsets.append(pos)
        elif op == OP_METADATA:
            name, p = _string(mm, body)
            meta, _ = _map(mm, p)
            if name != "rosbag2":  # rebuilt by the writer on close
                sink.metadata.append((name, meta))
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


def scan(path: str) -> RecoveryReport:
    """Dry run: what `recover` would keep and lose."""
    fpath = find_mcap_file(path)
    with open(fpath, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        report = RecoveryReport(fpath, size)
        if size == 0:
            raise CodecError(f"{fpath}: empty file")
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
            _walk(fpath, mm, report, _Sink(report, None))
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
    if os.path.exists(out):
        if not force:
            raise CodecError(f"{out}: exists (use --force to overwrite)")
        shutil.rmtree(out) if os.path.isdir(out) else os.unlink(out)
    with open(fpath, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size
        if size == 0:
            raise CodecError(f"{fpath}: empty file")
        report = RecoveryReport(fpath, size)
        writer = BagWriter(out, atomic=True, fsync=False)
        try:
            sink = _Sink(report, writer)
            with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
                _walk(fpath, mm, report, sink)
            if report.profile and report.profile != "ros2":
                raise CodecError(f"{fpath}: MCAP profile is {report.profile!r}, expected 'ros2'")
            if report.messages == 0:
                raise CodecError(f"{fpath}: no complete chunk with messages to recover ({report.lost_what or 'empty'})")
            for name, meta in sink.metadata:
                writer.add_metadata(name, meta)
            writer.add_metadata("recovered", {"source": os.path.basename(fpath), "lost_bytes": str(report.lost_bytes),
                                              "summary": report.summary_line()})
            writer.close()
        except BaseException:
            writer.abort()
            raise
    return report, out
