"""Check a bag's framing against the file before rosbags reads it.

rosbags reads each record with ``file.read(length)`` for the length the file states, and
Python allocates that length before reading: one corrupted length field asks for up to
16 EiB. Before handing a bag to rosbags, the record structure is walked with seeks and small
header reads only (no payload is read): every record must lie inside the file, and every
offset rosbags follows (ROS 1: ``index_pos``, ``chunk_pos``; MCAP: footer and summary
offsets, chunk indexes) must point at a record start, with the sizes it states inside that
record. Chunk sizes after decompression are bounded by :data:`MAX_CHUNK_BYTES`. SQLite
(``.db3``) bags are left to sqlite, which checks its own pages.
"""

from __future__ import annotations

import io
import struct
from pathlib import Path
from typing import BinaryIO

from mcap.data_stream import ReadDataStream
from mcap.records import ChunkIndex, Footer, SummaryOffset

from impc.errors import LogError

MAX_CHUNK_BYTES = 512 << 20
"""Largest decompressed chunk accepted (bytes); rosbags holds one chunk in memory at once."""
_ROS1_MAGIC = b"#ROSBAG V2.0\n"
_MCAP_MAGIC = b"\x89MCAP0\r\n"
_U32 = struct.Struct("<I")
_MCAP_REC = struct.Struct("<BQ")
_CHUNK_SIZES = struct.Struct("<QQQI")  # start time, end time, uncompressed size, crc


def _header_fields(raw: bytes) -> dict[str, bytes]:
    """ROS 1 record header ``len name=value ...`` -> name -> value (malformed: what parses)."""
    out: dict[str, bytes] = {}
    pos = 0
    while pos + 4 <= len(raw):
        n = _U32.unpack_from(raw, pos)[0]
        field = raw[pos + 4 : pos + 4 + n]
        name, sep, value = field.partition(b"=")
        if not sep or pos + 4 + n > len(raw):
            break
        out[name.decode("latin-1")] = value
        pos += 4 + n
    return out


def _u64(fields: dict[str, bytes], name: str) -> int | None:
    v = fields.get(name)
    return int(struct.unpack("<Q", v)[0]) if v is not None and len(v) == 8 else None


def check_ros1(fh: BinaryIO, size: int) -> str | None:
    """The first framing problem of a ROS 1 bag, or None."""
    if fh.read(len(_ROS1_MAGIC)) != _ROS1_MAGIC:
        return "not a ROS 1 bag (bad magic)"
    pos, starts = len(_ROS1_MAGIC), set[int]()
    follow: list[tuple[str, int | None]] = []
    while pos < size:
        if pos + 4 > size:
            return f"record header length cut off at byte {pos}"
        fh.seek(pos)
        hlen = int(_U32.unpack(fh.read(4))[0])
        if pos + 8 + hlen > size:
            return f"record header at byte {pos} states {hlen} bytes, past the end of the file"
        head = fh.read(hlen)
        dlen = int(_U32.unpack(fh.read(4))[0])
        if pos + 8 + hlen + dlen > size:
            return f"record data at byte {pos} states {dlen} bytes, past the end of the file"
        fields = _header_fields(head)
        op = fields.get("op", b"")
        if op == b"\x03":  # bag header
            follow.append(("index_pos", _u64(fields, "index_pos")))
        elif op == b"\x06":  # chunk info
            follow.append(("chunk_pos", _u64(fields, "chunk_pos")))
        elif op == b"\x05":  # chunk
            raw_size = fields.get("size", b"")
            if len(raw_size) != 4 or _U32.unpack(raw_size)[0] > MAX_CHUNK_BYTES:
                return f"chunk at byte {pos} has a bad or oversized uncompressed size"
        starts.add(pos)
        pos += 8 + hlen + dlen
    for name, at in follow:
        if at is None or at not in starts:
            return f"{name} {at} is not the start of a record"
    return None


def _mcap_record(fh: BinaryIO, at: int) -> tuple[int, int]:
    fh.seek(at)
    op, length = _MCAP_REC.unpack(fh.read(9))
    return int(op), int(length)


def check_mcap(fh: BinaryIO, size: int) -> str | None:
    """The first framing problem of an MCAP file, or None."""
    if size < 2 * len(_MCAP_MAGIC) + 9 or fh.read(len(_MCAP_MAGIC)) != _MCAP_MAGIC:
        return "not an MCAP file (bad magic or too short)"
    end = size - len(_MCAP_MAGIC)
    pos, starts, last_op = len(_MCAP_MAGIC), set[int](), -1
    footer: Footer | None = None
    refs: list[tuple[str, int]] = []
    while pos < end:
        if pos + 9 > end:
            return f"record header cut off at byte {pos}"
        op, length = _mcap_record(fh, pos)
        if pos + 9 + length > end:
            return f"record at byte {pos} states {length} bytes, past the end of the file"
        starts.add(pos)
        last_op = op
        if op == 0x06 and length >= _CHUNK_SIZES.size + 8:  # chunk
            _, _, raw_size, _ = _CHUNK_SIZES.unpack(fh.read(_CHUNK_SIZES.size))
            if raw_size > MAX_CHUNK_BYTES:
                return f"chunk at byte {pos} states {raw_size} bytes uncompressed (too large)"
        elif op in (0x02, 0x08, 0x0E):  # footer, chunk index, summary offset: offsets
            body = io.BytesIO(fh.read(length))
            try:
                if op == 0x02:
                    footer = Footer.read(ReadDataStream(body))
                elif op == 0x08:
                    ci = ChunkIndex.read(ReadDataStream(body))
                    refs.append(("chunk_start_offset", ci.chunk_start_offset))
                    refs += [("message index", o) for o in ci.message_index_offsets.values()]
                    too_big = ci.uncompressed_size > MAX_CHUNK_BYTES
                    if ci.compressed_size > ci.chunk_length or too_big:
                        return f"chunk index at byte {pos} states impossible sizes"
                else:
                    group = SummaryOffset.read(ReadDataStream(body)).group_start
                    refs.append(("group_start", group))
            except Exception:  # the mcap record parser over untrusted bytes
                return f"record at byte {pos} (opcode {op:#04x}) does not parse"
        pos += 9 + length
    if footer is None or last_op != 0x02:
        return "no footer record at the end (truncated)"
    refs += [
        ("summary_start", footer.summary_start),
        ("summary_offset_start", footer.summary_offset_start),
    ]
    for name, at in refs:
        if at != 0 and at not in starts:
            return f"{name} {at} is not the start of a record"
    return None


class DamagedBagError(LogError):
    """A bag whose framing or records do not validate: salvage may keep part of it."""


def check_bag(path: Path) -> None:
    """Raise :class:`DamagedBagError` if a ROS 1 bag or an MCAP file of ``path`` is mis-framed.

    Args:
        path: A ``.bag``, ``.mcap``, ``.db3`` file or a rosbag2 folder (its ``.mcap`` files
            are checked).
    """
    path = Path(path)
    files = sorted(path.glob("*.mcap")) if path.is_dir() else [path]
    for f in files:
        try:
            size = f.stat().st_size
            with f.open("rb") as fh:
                head = fh.read(len(_ROS1_MAGIC))
                fh.seek(0)
                if head.startswith(_MCAP_MAGIC):
                    problem = check_mcap(fh, size)
                elif head.startswith(_ROS1_MAGIC[:8]):
                    problem = check_ros1(fh, size)
                else:
                    continue
        except (OSError, struct.error) as exc:
            problem = f"cannot read ({type(exc).__name__})"
        if problem is not None:
            raise DamagedBagError(f"not a readable bag (framing: {problem})", f)


__all__ = ["MAX_CHUNK_BYTES", "DamagedBagError", "check_bag", "check_mcap", "check_ros1"]
