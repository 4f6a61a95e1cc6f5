"""Walk a damaged MCAP file (rosbag2 storage) and keep the records that validate.

Records are ``u8 opcode, u64 length, body``. A record validates when its opcode is one of
MCAP's (0x01-0x0F), its body lies inside the file (or its chunk), and for Schema, Channel,
Message, Chunk and MessageIndex records the body parses with ``mcap``'s own record readers
(:mod:`mcap.records`, over the bounded body). A chunk is kept when its compression is
``""``, ``lz4`` or ``zstd``, its stated uncompressed size is at most
:data:`~impc.ingest.bag_check.MAX_CHUNK_BYTES`, decompressing with that bound gives exactly
that size, and its CRC, where non-zero, matches; inside it, Schema, Channel and Message
records are walked the same way. Resynchronisation tries every later offset whose opcode
byte and length fit, and takes the first record that validates and is followed by another
valid record (or the end of the data).
"""

from __future__ import annotations

import io
import mmap
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import lz4.frame  # type: ignore[import-untyped]
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import Channel, Chunk, Message, MessageIndex, Schema
from mcap.writer import CompressionType, Writer

from impc.ingest.bag_check import MAX_CHUNK_BYTES
from impc.ingest.bag_salvage import ChunkState, Kept, Salvage

Buf = bytes | mmap.mmap
_MAGIC = b"\x89MCAP0\r\n"
_REC = struct.Struct("<BQ")
_TOP = frozenset(range(0x01, 0x10))
_IN_CHUNK = frozenset((0x03, 0x04, 0x05))
Record = tuple[int, int, Any]  # opcode, end offset, parsed body (None: not parsed)


def _parse(op: int, body: bytes) -> Any:
    stream = ReadDataStream(io.BytesIO(body))
    if op == 0x03:
        return Schema.read(stream)
    if op == 0x04:
        return Channel.read(stream)
    if op == 0x05:
        return Message.read(stream, len(body))
    if op == 0x06:
        return Chunk.read(stream)
    return MessageIndex.read(stream)


def record_at(buf: Buf, pos: int, end: int, ops: frozenset[int]) -> Record | str:
    """The record at ``pos`` of ``buf[:end]`` if it validates, else why not (a phrase)."""
    if pos + 9 > end:
        return "record header cut off"
    op, length = _REC.unpack_from(buf, pos)
    if op not in ops:
        return "unknown record type"
    if pos + 9 + length > end:
        return "record runs past the end"
    body: Any = None
    if 0x03 <= op <= 0x07:
        try:
            body = _parse(op, bytes(buf[pos + 9 : pos + 9 + length]))
        except Exception:  # mcap's record readers over untrusted bytes
            return f"record (opcode {op:#04x}) does not parse"
    return int(op), pos + 9 + int(length), body


def resync(buf: Buf, start: int, end: int, ops: frozenset[int]) -> int | None:
    """The first offset ``>= start`` where a record validates and so does the next one."""
    for p in range(start, end - 8):
        if buf[p] not in ops or _REC.unpack_from(buf, p)[1] > end - p - 9:
            continue
        rec = record_at(buf, p, end, ops)
        if isinstance(rec, str):
            continue
        if rec[1] == end or not isinstance(record_at(buf, rec[1], end, ops), str):
            return p
    return None


def _inflate(ch: Chunk) -> bytes | str:
    size = ch.uncompressed_size
    if ch.compression not in ("", "lz4", "zstd"):
        return "unknown chunk compression"
    if size > MAX_CHUNK_BYTES:
        return "chunk's uncompressed size over the limit"
    try:
        if ch.compression == "":
            raw = bytes(ch.data)
        elif ch.compression == "lz4":
            raw = lz4.frame.LZ4FrameDecompressor().decompress(ch.data, max_length=size + 1)
        else:
            reader = zstandard.ZstdDecompressor().stream_reader(io.BytesIO(ch.data))
            parts, got = [], 0
            while got <= size and (part := reader.read(size + 1 - got)):
                parts.append(part)
                got += len(part)
            raw = b"".join(parts)
    except Exception:  # the decompressor over damaged bytes
        return f"chunk does not decompress ({ch.compression})"
    if len(raw) != size:
        return "chunk's uncompressed size does not match its header"
    if ch.uncompressed_crc and zlib.crc32(raw) != ch.uncompressed_crc:
        return "chunk CRC mismatch"
    return raw


@dataclass
class McapSalvage:
    """The walk of one MCAP file: the generic result plus its schemas and channels."""

    salvage: Salvage = field(default_factory=Salvage)
    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)


class _Walk:
    def __init__(self, buf: Buf, end: int) -> None:
        self.buf, self.end = buf, end
        self.m = McapSalvage()
        self.s = self.m.salvage
        self.state = ChunkState()

    def take(self, op: int, body: Any, offset: int | None) -> None:
        if op == 0x03:
            self.m.schemas.setdefault(body.id, body)
        elif op == 0x04:
            self.m.channels.setdefault(body.id, body)
            self.s.topics.setdefault(body.id, body.topic)
        elif op == 0x05:
            extra = (body.publish_time, body.sequence)
            self.s.messages.append(Kept(body.channel_id, body.log_time, body.data, extra))
            if offset is not None:
                self.state.kept.add(offset)
        elif op == 0x07 and offset is None:
            for t_ns, off in body.records:
                self.state.lose(body.channel_id, t_ns, off)

    def chunk(self, pos: int, end: int, ch: Chunk) -> None:
        raw = _inflate(ch)
        if isinstance(raw, str):
            reg = self.s.drop(pos, end, raw, True)
            reg.chunk_times = (ch.message_start_time, ch.message_end_time)
            self.state = ChunkState(region=reg)
            return
        self.state = ChunkState()
        p, n = 0, len(raw)
        while p < n:
            rec = record_at(raw, p, n, _IN_CHUNK)
            if isinstance(rec, str):
                nxt = resync(raw, p + 1, n, _IN_CHUNK)
                hi = n if nxt is None else nxt
                reg = self.s.drop(pos, end, f"{rec} inside a chunk ({p}-{hi})", True)
                reg.size = hi - p
                self.state.inner.append((p, hi, reg))
                p = hi
                continue
            self.take(rec[0], rec[2], p)
            p = rec[1]

    def run(self) -> McapSalvage:
        pos = len(_MAGIC)
        while pos < self.end:
            rec = record_at(self.buf, pos, self.end, _TOP)
            if isinstance(rec, str):
                nxt = resync(self.buf, pos + 1, self.end, _TOP)
                kind = rec if nxt is not None else f"truncated ({rec})"
                reg = self.s.drop(pos, self.end if nxt is None else nxt, kind, nxt is not None)
                self.state = ChunkState(region=reg, base=self._records_at(pos))
                pos = self.end if nxt is None else nxt
                continue
            op, nxt_pos, body = rec
            if op == 0x06:
                self.chunk(pos, nxt_pos, body)
            else:  # a message resync kept from inside a dropped chunk: note its offset
                base = self.state.base
                self.take(op, body, None if base is None or op != 0x05 else pos - base)
            pos = nxt_pos
        self._orphans()
        return self.m

    def _records_at(self, pos: int) -> int | None:
        """Where an uncompressed chunk's records start, if ``pos`` is one's header."""
        fixed = pos + 9 + 28  # opcode, length; start, end, size, crc
        if pos + 9 > self.end or self.buf[pos] != 0x06 or fixed + 4 > self.end:
            return None
        clen = struct.unpack_from("<I", self.buf, fixed)[0]
        return fixed + 4 + 8 if clen == 0 else None

    def _orphans(self) -> None:
        ok = {
            c
            for c, ch in self.m.channels.items()
            if ch.schema_id == 0 or ch.schema_id in self.m.schemas
        }
        orphans = [m for m in self.s.messages if m.conn not in ok]
        if orphans:  # their channel or schema record was in a dropped region
            reg = self.s.drop(0, 0, "messages whose channel or schema record was lost", True)
            for m in orphans:
                reg.lost.setdefault(m.conn, []).append(m.t_ns)
            self.s.messages = [m for m in self.s.messages if m.conn in ok]


def salvage_mcap(path: Path) -> McapSalvage:
    """Walk the MCAP file ``path``: kept records (file order), dropped regions, topics."""
    with path.open("rb") as fh:
        size = fh.seek(0, 2)
        if size <= len(_MAGIC):
            return McapSalvage()
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            end = size - len(_MAGIC) if buf[size - len(_MAGIC) :] == _MAGIC else size
            return _Walk(buf, max(end, len(_MAGIC))).run()


def write_mcap(ms: McapSalvage, dst: Path) -> None:
    """Write the kept records of ``ms`` to a new MCAP file ``dst`` (same topics, times)."""
    with dst.open("wb") as fh:
        w = Writer(fh, compression=CompressionType.NONE)
        w.start(profile="ros2", library="impc-pipeline bag salvage")
        schema_ids = {0: 0}
        for sid in sorted(ms.schemas):
            sc = ms.schemas[sid]
            schema_ids[sid] = w.register_schema(sc.name, sc.encoding, sc.data)
        channel_ids = {}
        for cid in sorted(ms.channels):
            ch = ms.channels[cid]
            if ch.schema_id in schema_ids:
                channel_ids[cid] = w.register_channel(
                    ch.topic, ch.message_encoding, schema_ids[ch.schema_id], ch.metadata
                )
        for m in ms.salvage.messages:
            publish, seq = m.extra
            w.add_message(channel_ids[m.conn], m.t_ns, m.data, publish, seq)
        w.finish()  # type: ignore[no-untyped-call]


__all__ = ["McapSalvage", "record_at", "resync", "salvage_mcap", "write_mcap"]
