"""Walk a damaged ROS 1 bag (format 2.0) and keep the records that validate.

Records are ``u32 header length, header fields (u32 length, name=value), u32 data length,
data``. A record validates when its header length is 8-65536 bytes, its fields tile the
header exactly, ``op`` is a record type allowed where it stands (top level: bag header,
chunk, index data, chunk info, connection, message data; inside a chunk: connection and
message data), the fields that type needs are present with their widths, and the data lies
inside the file (or the chunk). A chunk's compression must be ``none``, ``bz2`` or ``lz4``
and its stated uncompressed size at most :data:`~impc.ingest.bag_check.MAX_CHUNK_BYTES`;
it is decompressed with that bound and must give exactly that size. Resynchronisation looks
for the next ``op=`` field (every header has one) and tries the record starts before it.
The file is memory-mapped: only records that validated are copied.
"""

from __future__ import annotations

import bz2
import mmap
import struct
from pathlib import Path
from typing import Any

import lz4.frame  # type: ignore[import-untyped]
from rosbags.rosbag1 import Writer
from rosbags.typesys.msg import normalize_msgtype

from impc.ingest.bag_check import MAX_CHUNK_BYTES
from impc.ingest.bag_salvage import ChunkState, Kept, Salvage

Buf = bytes | mmap.mmap
_U32 = struct.Struct("<I")
_TIME = struct.Struct("<II")
_MARK = b"\x04\x00\x00\x00op="
_BACK = 4096  # furthest a record start is tried before an op= field
_MAX_HEADER = 1 << 16
_TOP = frozenset((2, 3, 4, 5, 6, 7))
_IN_CHUNK = frozenset((2, 7))
_NEEDS: dict[int, dict[str, int]] = {  # op -> field -> width (0: any)
    2: {"conn": 4, "time": 8},
    3: {"index_pos": 8},
    4: {"ver": 4, "conn": 4, "count": 4},
    5: {"compression": 0, "size": 4},
    6: {"ver": 4, "chunk_pos": 8, "start_time": 8, "end_time": 8, "count": 4},
    7: {"conn": 4, "topic": 0},
}
Record = tuple[int, dict[str, bytes], int, int]  # op, fields, data start, data length
_CUT = "cut off"  # a record whose header validates and whose data runs past the end


def fields_exact(buf: Buf, at: int, n: int) -> dict[str, bytes] | None:
    """Header fields of ``buf[at:at+n]`` if they tile it exactly, else None."""
    out: dict[str, bytes] = {}
    pos, end = at, at + n
    while pos < end:
        if pos + 4 > end:
            return None
        k = _U32.unpack_from(buf, pos)[0]
        if k == 0 or pos + 4 + k > end:
            return None
        name, sep, value = bytes(buf[pos + 4 : pos + 4 + k]).partition(b"=")
        if not sep or not name:
            return None
        out[name.decode("latin-1")] = value
        pos += 4 + k
    return out


def record_at(buf: Buf, pos: int, end: int, ops: frozenset[int]) -> Record | str:
    """The record at ``pos`` of ``buf[:end]`` if it validates, else why not (a phrase)."""
    if pos + 8 > end:
        return "record header cut off"
    hlen = _U32.unpack_from(buf, pos)[0]
    if not 8 <= hlen <= _MAX_HEADER:
        return "bad record header length"
    if pos + 8 + hlen > end:
        return "record header runs past the end"
    f = fields_exact(buf, pos + 4, hlen)
    if f is None:
        return "record header does not parse"
    op = f.get("op", b"")
    if len(op) != 1 or op[0] not in ops:
        return "unknown record type"
    if any(len(f.get(k, b"")) != w if w else k not in f for k, w in _NEEDS[op[0]].items()):
        return "record header lacks fields"
    dlen = _U32.unpack_from(buf, pos + 4 + hlen)[0]
    if pos + 8 + hlen + dlen > end:
        return _CUT
    return op[0], f, pos + 8 + hlen, dlen


def _kind(why: str, resumed: bool, what: str) -> str:
    """The phrase for a record that did not validate, once resync has found (or not) more."""
    if why != _CUT:
        return why
    return f"{what} data length runs past the end" if resumed else "truncated (last record cut off)"


def _chained(buf: Buf, rec: Record, end: int, ops: frozenset[int]) -> bool:
    nxt = rec[2] + rec[3]
    return nxt == end or not isinstance(record_at(buf, nxt, end, ops), str)


def resync(buf: Buf, start: int, end: int, ops: frozenset[int]) -> int | None:
    """The first offset ``>= start`` where a record validates and so does the next one."""
    tried = start
    m = buf.find(_MARK, start + 4, end)
    while m != -1:
        for p in range(max(tried, m - _BACK), m - 3):
            rec = record_at(buf, p, end, ops)
            if not isinstance(rec, str) and _chained(buf, rec, end, ops):
                return p
        tried = max(tried, m - 3)
        m = buf.find(_MARK, m + 1, end)
    return None


def _u32(v: bytes) -> int:
    return int(_U32.unpack(v)[0])


def _time(v: bytes) -> int:
    sec, nsec = _TIME.unpack(v)
    return int(sec) * 1_000_000_000 + int(nsec)


def _inflate(comp: bytes, data: bytes, size: int) -> bytes | str:
    """Chunk data decompressed to at most ``size + 1`` bytes, or why it failed."""
    try:
        if comp == b"none":
            out = data
        elif comp == b"bz2":
            out = bz2.BZ2Decompressor().decompress(data, size + 1)
        else:
            out = lz4.frame.LZ4FrameDecompressor().decompress(data, max_length=size + 1)
    except Exception:  # the decompressor over damaged bytes
        return f"chunk does not decompress ({comp.decode()})"
    if len(out) != size:
        return "chunk's uncompressed size does not match its header"
    return bytes(out)


class _Walk:
    def __init__(self, buf: Buf, size: int) -> None:
        self.buf, self.size = buf, size
        self.s = Salvage()
        self.conns = self.s.meta
        self.infos: list[tuple[int, int, int, dict[int, int]]] = []  # pos, start, end, counts
        self.state = ChunkState()

    def connection(self, f: dict[str, bytes], data: bytes) -> bool:
        head = fields_exact(data, 0, len(data))
        if head is None or not {"type", "md5sum", "message_definition"} <= set(head):
            return False
        conn = _u32(f["conn"])
        self.s.topics.setdefault(conn, f["topic"].decode("utf-8", "replace"))
        self.conns.setdefault(conn, {k: v.decode("utf-8", "replace") for k, v in head.items()})
        return True

    def chunk(self, pos: int, f: dict[str, bytes], ds: int, dl: int) -> None:
        comp, size = f["compression"], _u32(f["size"])
        why = None
        if comp not in (b"none", b"bz2", b"lz4"):
            why = "unknown chunk compression"
        elif size > MAX_CHUNK_BYTES:
            why = "chunk's uncompressed size over the limit"
        raw = why or _inflate(comp, bytes(self.buf[ds : ds + dl]), size)
        if isinstance(raw, str):
            self.state = ChunkState(region=self.s.drop(pos, ds + dl, raw, True))
            return
        self.state = ChunkState()
        p, n = 0, len(raw)
        while p < n:
            rec = record_at(raw, p, n, _IN_CHUNK)
            if not isinstance(rec, str) and rec[0] == 7:
                ok = self.connection(rec[1], raw[rec[2] : rec[2] + rec[3]])
                rec = rec if ok else "connection record does not parse"
            if isinstance(rec, str):
                nxt = resync(raw, p + 1, n, _IN_CHUNK)
                hi = n if nxt is None else nxt
                at = (ds + p, ds + hi) if comp == b"none" else (pos, ds + dl)
                kind = _kind(rec, nxt is not None, "record's") + " inside a chunk"
                kind += "" if comp == b"none" else f" ({p}-{hi})"
                reg = self.s.drop(*at, kind, True)
                reg.size = hi - p
                self.state.inner.append((p, hi, reg))
                p = hi
                continue
            op, rf, rds, rdl = rec
            if op == 2:
                self.s.messages.append(
                    Kept(_u32(rf["conn"]), _time(rf["time"]), raw[rds : rds + rdl])
                )
                self.state.kept.add(p)
            p = rds + rdl

    def index(self, f: dict[str, bytes], data: bytes) -> bool:
        count, conn = _u32(f["count"]), _u32(f["conn"])
        if _u32(f["ver"]) != 1 or len(data) != 12 * count:
            return False
        for k in range(count):
            sec, nsec, off = struct.unpack_from("<III", data, 12 * k)
            self.state.lose(conn, int(sec) * 1_000_000_000 + int(nsec), int(off))
        return True

    def chunk_info(self, f: dict[str, bytes], data: bytes) -> bool:
        count = _u32(f["count"])
        if len(data) != 8 * count:
            return False
        pairs = struct.unpack(f"<{2 * count}I", data)
        counts = dict(zip(pairs[::2], pairs[1::2], strict=True))
        start, end = _time(f["start_time"]), _time(f["end_time"])
        self.infos.append((int(struct.unpack("<Q", f["chunk_pos"])[0]), start, end, counts))
        return True

    def run(self) -> Salvage:
        pos, buf = 13, self.buf
        while pos < self.size:
            rec = record_at(buf, pos, self.size, _TOP)
            if not isinstance(rec, str):
                op, f, ds, dl = rec
                if op == 5:
                    self.chunk(pos, f, ds, dl)
                    pos = ds + dl
                    continue
                data = bytes(buf[ds : ds + dl]) if op in (2, 4, 6, 7) else b""
                ok = True
                if op == 2:
                    self.s.messages.append(Kept(_u32(f["conn"]), _time(f["time"]), data))
                    if self.state.base is not None:  # from inside a dropped chunk
                        self.state.kept.add(pos - self.state.base)
                elif op == 4:
                    ok = self.index(f, data)
                elif op == 6:
                    ok = self.chunk_info(f, data)
                elif op == 7:
                    ok = self.connection(f, data)
                if ok:
                    pos = ds + dl
                    continue
                rec = "index or connection record does not parse"
            nxt = resync(buf, pos + 1, self.size, _TOP)
            what = "chunk's" if self._is_chunk(pos) else "record's"
            kind = _kind(rec, nxt is not None, what)
            if nxt is not None and rec == _CUT:
                kind += " of the file"
            reg = self.s.drop(pos, self.size if nxt is None else nxt, kind, nxt is not None)
            self.state = ChunkState(region=reg, base=self._records_at(pos))
            pos = self.size if nxt is None else nxt
        self._finish()
        return self.s

    def _header(self, pos: int) -> dict[str, bytes] | None:
        if pos + 8 > self.size:
            return None
        hlen = _U32.unpack_from(self.buf, pos)[0]
        if not 8 <= hlen <= _MAX_HEADER or pos + 8 + hlen > self.size:
            return None
        return fields_exact(self.buf, pos + 4, hlen)

    def _is_chunk(self, pos: int) -> bool:
        return (self._header(pos) or {}).get("op") == b"\x05"

    def _records_at(self, pos: int) -> int | None:
        """Where an uncompressed chunk's records start, if ``pos`` is one's header."""
        f = self._header(pos)
        if f is None or f.get("op") != b"\x05" or f.get("compression") != b"none":
            return None
        return pos + 8 + int(_U32.unpack_from(self.buf, pos)[0])

    def _finish(self) -> None:
        for r in self.s.regions:
            hits = [i for i in self.infos if r.start <= i[0] < r.end]
            if hits and not r.lost:
                r.chunk_times = (min(i[1] for i in hits), max(i[2] for i in hits))
                r.chunk_counts = {}
                for _, _, _, counts in hits:
                    for c, n in counts.items():
                        r.chunk_counts[c] = r.chunk_counts.get(c, 0) + n
        orphans = [m for m in self.s.messages if m.conn not in self.conns]
        if orphans:  # their connection record was in a dropped region
            reg = self.s.drop(0, 0, "messages whose connection record was lost", True)
            for m in orphans:
                reg.lost.setdefault(m.conn, []).append(m.t_ns)
            self.s.messages = [m for m in self.s.messages if m.conn in self.conns]


def salvage_ros1(path: Path) -> Salvage:
    """Walk the ROS 1 bag ``path``: kept messages (file order), dropped regions, topics."""
    with path.open("rb") as fh:
        size = fh.seek(0, 2)
        if size <= 13:
            return Salvage()
        with mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            return _Walk(buf, size).run()


def write_ros1(s: Salvage, dst: Path) -> None:
    """Write the kept messages of ``s`` to a new ROS 1 bag ``dst`` (same connections)."""
    conns = s.meta
    with Writer(dst) as w:
        made: dict[int, Any] = {}
        seen: dict[tuple[str, ...], Any] = {}
        for cid in sorted(conns):
            c = conns[cid]
            key = (
                s.topics[cid],
                c["type"],
                c["md5sum"],
                c.get("callerid", ""),
                c.get("latching", ""),
            )
            if key not in seen:
                latch = c.get("latching")
                seen[key] = w.add_connection(
                    s.topics[cid],
                    normalize_msgtype(c["type"]),
                    msgdef=c["message_definition"],
                    md5sum=c["md5sum"],
                    callerid=c.get("callerid"),
                    latching=int(latch) if latch and latch.isdigit() else None,
                )
            made[cid] = seen[key]
        for m in s.messages:
            w.write(made[m.conn], m.t_ns, m.data)


__all__ = ["fields_exact", "record_at", "resync", "salvage_ros1", "write_ros1"]
