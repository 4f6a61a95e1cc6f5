"""Pull raw message bytes out of an MCAP file, per channel, without decoding messages.

The file is walked record by record (opcode, length) with ``struct.unpack_from``: only record
boundaries are found in Python; opcodes, channel ids and log times of all messages are then
gathered with numpy at once. Header, schema, channel, chunk and metadata records are parsed
with the ``mcap`` package's record classes; message indexes and the summary are skipped (the
``mcap`` ``StreamReader`` parses every message-index entry in Python, which cost more than the
whole decode). Chunks are decompressed once and CRC-checked, then walked the same way.
Per channel the payloads are joined into one buffer that :func:`impc.io.cdr.decode` turns
into numpy arrays in one call.
"""

from __future__ import annotations

import io
import struct
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Metadata, Schema

from impc.arrays import I64

_RECORD = struct.Struct("<BQ")  # opcode, length
_MESSAGE = struct.Struct("<HIQQ")  # channel id, sequence, log time, publish time
_MESSAGE_HEAD = _MESSAGE.size


class McapScanError(ValueError):
    """The file is not a readable MCAP (truncated, corrupt, unsupported); one-line message."""


@dataclass
class RawChannel:
    """One channel's messages, undecoded.

    Attributes:
        topic: Channel topic.
        schema_name: Name of its schema (the ROS message type), "" when schemaless.
        message_encoding: e.g. ``cdr``.
        data: The message payloads back to back, in file order.
        lengths: (m,) byte length of each payload.
        log_time_ns: (m,) MCAP log times.
    """

    topic: str
    schema_name: str
    message_encoding: str
    data: bytes = b""
    lengths: I64 = field(default_factory=lambda: np.zeros(0, np.int64))
    log_time_ns: I64 = field(default_factory=lambda: np.zeros(0, np.int64))


@dataclass
class RawMcap:
    """What :func:`scan_mcap` found: profile, channels by id, metadata records by name."""

    profile: str
    channels: dict[int, RawChannel]
    metadata: dict[str, dict[str, str]]


_MAGIC = b"\x89MCAP0\r\n"


def _u_at(buf: npt.NDArray[np.uint8], at: I64, dtype: str) -> I64:
    """Little-endian unsigned ints of ``dtype`` (``<u2``/``<u8``) at byte offsets (m,)."""
    size = np.dtype(dtype).itemsize
    out: I64 = buf[at[:, None] + np.arange(size)].copy().view(dtype).ravel().astype(np.int64)
    return out


def _record_starts(data: bytes, pos: int, end: int, stop_at_footer: bool) -> list[int]:
    """Offsets of the records in ``data[pos:end]`` (each: opcode u8, length u64, body)."""
    unpack = _RECORD.unpack_from
    starts: list[int] = []
    append = starts.append
    while pos < end:
        if pos + 9 > end:
            raise McapScanError("data ends inside a record header (truncated)")
        opcode, length = unpack(data, pos)
        append(pos)
        pos += 9 + length
        if stop_at_footer and opcode == Opcode.FOOTER:
            if pos != end:
                raise McapScanError("footer is not at the end of the file")
            return starts
    if pos != end:
        raise McapScanError("record runs past the end of the data (truncated)")
    if stop_at_footer:
        raise McapScanError("no footer record (truncated)")
    return starts


class _Collector:
    """Walks records; keeps message positions (vectorised) and the few other records."""

    def __init__(self) -> None:
        self.profile: str | None = None
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.metadata: dict[str, dict[str, str]] = {}
        # per walked buffer: (buffer, channel ids (m,), log times (m,), payload starts, ends)
        self.messages: list[tuple[bytes, I64, I64, I64, I64]] = []

    def walk(self, data: bytes, pos: int, end: int, top_level: bool) -> None:
        starts = np.asarray(_record_starts(data, pos, end, top_level), np.int64)
        if starts.size == 0:
            return
        buf = np.frombuffer(data, np.uint8)
        if int(starts[-1]) + 9 > len(data):  # pragma: no cover - guarded by _record_starts
            raise McapScanError("truncated record")
        opcodes = buf[starts]
        lengths = _u_at(buf, starts + 1, "<u8")
        is_msg = opcodes == Opcode.MESSAGE
        msg = starts[is_msg]
        msg_len = lengths[is_msg]
        if (msg_len < _MESSAGE_HEAD).any():
            raise McapScanError("message record too short")
        if msg.size:
            self.messages.append(
                (
                    data,
                    _u_at(buf, msg + 9, "<u2"),
                    _u_at(buf, msg + 15, "<u8"),
                    msg + 9 + _MESSAGE_HEAD,
                    msg + 9 + msg_len,
                )
            )
        for at, opcode, length in zip(
            starts[~is_msg].tolist(),
            opcodes[~is_msg].tolist(),
            lengths[~is_msg].tolist(),
            strict=True,
        ):
            self._other(data, opcode, at + 9, at + 9 + length, top_level)

    def _other(self, data: bytes, opcode: int, body: int, end: int, top_level: bool) -> None:
        if opcode not in _PARSED:
            return  # indexes, statistics, summary offsets, attachments: not needed
        record = _PARSED[opcode].read(ReadDataStream(io.BytesIO(data[body:end])))
        if isinstance(record, Schema):
            self.schemas[record.id] = record
        elif isinstance(record, Channel):
            self.channels[record.id] = record
        elif not top_level:
            return  # only schemas, channels and messages may sit inside a chunk
        elif isinstance(record, Header):
            self.profile = record.profile
        elif isinstance(record, Metadata):
            self.metadata[record.name] = dict(record.metadata)
        elif isinstance(record, Chunk):
            inner = _decompress(record)
            self.walk(inner, 0, len(inner), top_level=False)


_PARSED: dict[int, Any] = {
    Opcode.HEADER: Header,
    Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel,
    Opcode.CHUNK: Chunk,
    Opcode.METADATA: Metadata,
}


def _decompress(chunk: Chunk) -> bytes:
    if chunk.compression == "zstd":
        data = zstandard.ZstdDecompressor().decompress(
            chunk.data, max_output_size=chunk.uncompressed_size
        )
    elif chunk.compression == "":
        data = chunk.data
    else:
        raise McapScanError(f"unsupported chunk compression {chunk.compression!r}")
    if len(data) != chunk.uncompressed_size:
        raise McapScanError("chunk size does not match its header (truncated)")
    if chunk.uncompressed_crc and zlib.crc32(data) != chunk.uncompressed_crc:
        raise McapScanError("chunk CRC mismatch (corrupt)")
    return data


def _walk(raw: bytes, found: _Collector) -> None:
    if len(raw) < 2 * len(_MAGIC) or raw[: len(_MAGIC)] != _MAGIC:
        raise McapScanError("not an MCAP file (bad magic)")
    if raw[-len(_MAGIC) :] != _MAGIC:
        raise McapScanError("no MCAP end magic (truncated)")
    found.walk(raw, len(_MAGIC), len(raw) - len(_MAGIC), top_level=True)
    if found.profile is None:
        raise McapScanError("no MCAP header record")


def scan_mcap(path: Path) -> RawMcap:
    """Read every message's raw bytes from an MCAP file, grouped by channel.

    Args:
        path: The ``.mcap`` file.

    Returns:
        The profile, channels by id (with joined payloads) and metadata records by name.

    Raises:
        McapScanError: Truncated or corrupt file, bad CRC, unknown compression, message on
            an undeclared channel.
        OSError: The file cannot be read.
    """
    raw = path.read_bytes()
    found = _Collector()
    try:
        _walk(raw, found)
    except McapScanError:
        raise
    except (McapError, ValueError, struct.error, zstandard.ZstdError, EOFError) as err:
        kind = type(err).__name__
        text = " ".join(str(err).split()) or "unexpected end of data"
        raise McapScanError(f"truncated or corrupt MCAP ({kind}: {text})") from None
    assert found.profile is not None
    channels: dict[int, RawChannel] = {}
    seen: set[int] = set()
    for cid, channel in sorted(found.channels.items()):
        schema = found.schemas.get(channel.schema_id)
        pieces: list[memoryview] = []
        times: list[I64] = []
        for data, ids, log_time, begin, finish in found.messages:
            mine = ids == cid
            if not mine.any():
                continue
            view = memoryview(data)
            pieces.extend(
                view[b:e] for b, e in zip(begin[mine].tolist(), finish[mine].tolist(), strict=True)
            )
            times.append(log_time[mine])
        seen.add(cid)
        channels[cid] = RawChannel(
            topic=channel.topic,
            schema_name=schema.name if schema is not None else "",
            message_encoding=channel.message_encoding,
            data=b"".join(pieces),
            lengths=np.fromiter(map(len, pieces), np.int64, len(pieces)),
            log_time_ns=np.concatenate(times) if times else np.zeros(0, np.int64),
        )
    for _, ids, _, _, _ in found.messages:
        unknown = set(np.unique(ids).tolist()) - seen
        if unknown:
            raise McapScanError(f"messages on undeclared channel {min(unknown)}")
    return RawMcap(profile=found.profile, channels=channels, metadata=found.metadata)


__all__ = ["McapScanError", "RawChannel", "RawMcap", "scan_mcap"]
