"""Pre-scan of a PX4 ULog: every message header checked against the file and the definitions.

pyulog trusts what it reads: a corrupted size, message id or format string makes it allocate
from that number, misalign a whole topic or raise deep inside. Before pyulog parses, this
module walks the file message by message (``uint16 size``, ``uint8 type``, body) and keeps a
message only if

- its body lies inside the file (a cut last message is the *truncated tail*);
- its type is a ULog type, and its body has the layout of that type: format strings parse
  and size to at most one message (every type known, nested types resolved, no cycle);
  info / parameter keys name a type whose size matches the value; ``A`` names a known
  format; a ``D`` (data) message's id was registered by an earlier ``A`` and its size is
  exactly that format's size.

A header that fails is either skipped whole (its size is plausible and the next header
validates: e.g. one data message with an unregistered id) or, when the header itself is
damaged, the scan *resyncs*: it moves to the next offset where :data:`_CHAIN` consecutive
messages validate and drops the bytes in between. Every dropped piece is a :class:`Damage`
with its offset, size, message id and the data timestamps around it. :meth:`UlogScan.clean`
joins the kept messages into a stream pyulog reads without surprises; an undamaged file is
returned byte for byte.
"""

from __future__ import annotations

import re
import struct
from dataclasses import dataclass, field
from typing import Any

HEADER_MAGIC = b"ULog\x01\x12\x35"
_FILE_HEAD = 16
_HEAD = struct.Struct("<HB")  # msg_size, msg_type
_U16 = struct.Struct("<H")
_U64 = struct.Struct("<Q")
_CHAIN = 4  # consecutive valid messages that confirm a resync point (fewer only at the end)
_MAX_BODY = 0xFFFF
_BASIC = {
    "int8_t": 1, "uint8_t": 1, "int16_t": 2, "uint16_t": 2, "int32_t": 4, "uint32_t": 4,
    "int64_t": 8, "uint64_t": 8, "float": 4, "double": 8, "bool": 1, "char": 1,
}  # fmt: skip
_NAME = re.compile(rb"[A-Za-z0-9_]+\Z")
_FIELD = re.compile(r"([A-Za-z0-9_]+)(?:\[([0-9]{1,5})\])? ([A-Za-z0-9_]+)\Z")
_DEFS = frozenset(b"BFIMPQ")  # types of the definitions section
_DATA = frozenset(b"AIMPQRDLCSO")  # types of the data section


@dataclass
class Damage:
    """One dropped piece of the file.

    Attributes:
        kind: ``unregistered_msg_id``, ``bad_data_size``, ``bad_definition``,
            ``bad_header`` (bytes skipped to resync) or ``truncated_tail``.
        offset: Byte offset of the piece in the file.
        size: Bytes dropped.
        msg_id: The data message id its header names, where it names one.
        before_us: Timestamp (µs) of the last kept data message before it, if any.
        after_us: Timestamp (µs) of the first kept data message after it, if any.
    """

    kind: str
    offset: int
    size: int
    msg_id: int | None = None
    before_us: int | None = None
    after_us: int | None = None


@dataclass
class UlogScan:
    """What :func:`scan_ulog` found: the kept message spans and the damage."""

    size: int
    spans: list[tuple[int, int]] = field(default_factory=list)
    damage: list[Damage] = field(default_factory=list)
    formats: dict[str, tuple[int, int]] = field(default_factory=dict)
    """Format name -> (smallest, full) sample size in bytes (valid formats only)."""
    registered: dict[int, str] = field(default_factory=dict)
    """Data message id -> format name (every ``A`` message kept)."""

    def clean(self, raw: bytes) -> bytes:
        """The file with every dropped piece removed (``raw`` itself when nothing is)."""
        if not self.damage:
            return raw
        out = bytearray(raw[:_FILE_HEAD])
        for a, b in self.spans:
            out += raw[a:b]
        if len(out) >= _FILE_HEAD + 43 and out[_FILE_HEAD + 2] == ord("B"):
            # The kept messages are one linear stream now: appended-data offsets (into the
            # original file) would point pyulog elsewhere, so the flag and offsets go.
            body = _FILE_HEAD + 3
            out[body + 8] &= 0xFE
            out[body + 16 : body + 40] = bytes(24)
        return bytes(out)


def _format_sizes(texts: dict[str, str]) -> dict[str, tuple[int, int]]:
    """Sample sizes (bytes) of the formats ``name -> "type field;..."`` that resolve.

    Returns:
        Name -> (smallest, full) size: without and with a trailing ``_padding`` field.
    """
    fields: dict[str, list[tuple[str, int]]] = {}
    fld_names: dict[str, str] = {}
    for name, body in texts.items():
        parts = [p for p in body.split(";") if p]
        parsed = [_FIELD.match(p) for p in parts]
        if not parts or any(m is None for m in parsed):
            continue
        fields[name] = [(m[1], int(m[2] or 1)) for m in parsed if m is not None]
        fld_names[name] = parsed[-1][3] if parsed[-1] is not None else ""
    sizes: dict[str, int] = {}

    def size_of(name: str, stack: tuple[str, ...]) -> int | None:
        if name in sizes:
            return sizes[name]
        if name not in fields or name in stack:
            return None
        total = 0
        for typ, count in fields[name]:
            one = _BASIC.get(typ) or size_of(typ, (*stack, name))
            if one is None:
                return None
            total += one * count
        if total > _MAX_BODY:
            return None
        sizes[name] = total
        return total

    out: dict[str, tuple[int, int]] = {}
    for name in fields:
        full = size_of(name, ())
        if full:
            # PX4 leaves out the padding at the end of a sample (pyulog pads it back).
            tail = fields[name][-1]
            pad = tail[1] if tail[0] == "uint8_t" and fld_names[name].startswith("_padding") else 0
            out[name] = (full - pad, full)
    return out


def _key_ok(body: bytes, at: int) -> bool:
    """An info / parameter body from ``at``: uint8 key length, ``"type name"``, value."""
    if len(body) < at + 1:
        return False
    klen = body[at]
    if klen == 0 or at + 1 + klen > len(body):
        return False
    try:
        typ, _, name = body[at + 1 : at + 1 + klen].decode("ascii").partition(" ")
    except UnicodeDecodeError:
        return False
    m = _FIELD.match(f"{typ} {name}")
    if m is None or m[1] not in _BASIC:
        return False
    value = len(body) - at - 1 - klen
    return m[1] == "char" or value == _BASIC[m[1]] * int(m[2] or 1)


class _Walker:
    """The scan's state: definitions seen so far, the last data timestamp, the damage."""

    def __init__(self, raw: bytes) -> None:
        self.raw = raw
        self.end = len(raw)
        self.fmt_texts: dict[str, str] = {}
        self.sizes_of: dict[str, tuple[int, int]] | None = None
        self.registered: dict[int, str] = {}
        self.id_sizes: dict[int, tuple[int, int]] = {}  # registered id -> message size range
        self.in_data = False
        self.last_us: int | None = None
        self.open: list[Damage] = []  # damage still waiting for the next timestamp

    def check(
        self, pos: int, in_data: bool | None = None, extra: dict[int, str] | None = None
    ) -> tuple[str, int]:
        """Verdict on the message at ``pos``: (``"ok"`` or a damage kind, its end offset).

        ``in_data`` and ``extra`` (ids registered since) override the state for look-ahead.
        """
        raw = self.raw
        in_data = self.in_data if in_data is None else in_data
        if pos + 3 > self.end:
            return "truncated_tail", self.end
        size, typ = _HEAD.unpack_from(raw, pos)
        end = pos + 3 + size
        if end > self.end:
            return "truncated_tail", self.end
        allowed = _DATA if in_data else _DEFS | {ord("A"), ord("L"), ord("C")}
        if typ not in allowed or size == 0:
            return "bad_header", end
        body = raw[pos + 3 : end]
        if typ == ord("D"):
            if size < 2:
                return "bad_header", end
            msg_id = _U16.unpack_from(body)[0]
            name = self.registered.get(msg_id) or (extra or {}).get(msg_id)
            if name is None:
                return "unregistered_msg_id", end
            lo, hi = self.sized()[name]
            return ("ok" if lo <= size - 2 <= hi else "bad_data_size"), end
        return ("ok" if self._check_other(typ, body, pos) else "bad_definition"), end

    def _check_other(self, typ: int, body: bytes, pos: int) -> bool:
        size = len(body)
        if typ == ord("B"):
            return pos == _FILE_HEAD and size >= 40
        if typ == ord("F"):
            name, sep, rest = body.partition(b":")
            if not (sep and _NAME.match(name) and rest.isascii()):
                return False
            parts = [p for p in rest.decode("ascii").split(";") if p]
            return bool(parts) and all(_FIELD.match(p) for p in parts)
        if typ in (ord("I"), ord("P")):
            return _key_ok(body, 0)
        if typ == ord("M"):
            return size >= 1 and body[0] in (0, 1) and _key_ok(body, 1)
        if typ == ord("Q"):
            return _key_ok(body, 1)
        if typ == ord("A"):
            try:
                msg_name = body[3:].decode("ascii")
            except UnicodeDecodeError:
                return False
            return size > 3 and msg_name in self.sized()
        if typ == ord("R"):
            return size == 2
        if typ == ord("L"):
            return size >= 9
        if typ == ord("C"):
            return size >= 11
        if typ == ord("S"):
            return size == 8
        return size == 2  # O: dropout duration

    def chain_ok(self, pos: int) -> bool:
        """True if :data:`_CHAIN` messages from ``pos`` validate (or all up to the end)."""
        in_data, extra = self.in_data, dict[int, str]()
        for _ in range(_CHAIN):
            if pos == self.end:
                return True
            verdict, nxt = self.check(pos, in_data, extra)
            if verdict != "ok":
                return False
            typ = self.raw[pos + 2]
            in_data = in_data or typ in b"ALC"
            if typ == ord("A"):
                extra[_U16.unpack_from(self.raw, pos + 4)[0]] = self.raw[pos + 6 : nxt].decode()
            pos = nxt
        return True

    def sized(self) -> dict[str, tuple[int, int]]:
        """Sizes of the formats defined so far (cached until the next ``F``)."""
        if self.sizes_of is None:
            self.sizes_of = _format_sizes(self.fmt_texts)
        return self.sizes_of

    def accept(self, pos: int, end: int) -> None:
        """Apply the side effects of the valid message ``raw[pos:end]``."""
        typ = self.raw[pos + 2]
        body = self.raw[pos + 3 : end]
        if typ == ord("F"):
            name, _, rest = body.decode("ascii").partition(":")
            self.fmt_texts[name] = rest
            self.sizes_of = None
        elif typ in (ord("A"), ord("L"), ord("C")):
            self.in_data = True
        if typ == ord("A"):
            msg_id, name = _U16.unpack_from(body, 1)[0], body[3:].decode("ascii")
            self.registered[msg_id] = name
            lo, hi = self.sized()[name]
            self.id_sizes[msg_id] = (lo + 2, hi + 2)
        elif typ == ord("R"):
            self.registered.pop(_U16.unpack_from(body)[0], None)
            self.id_sizes.pop(_U16.unpack_from(body)[0], None)
        elif typ == ord("D") and len(body) >= 10:
            self.last_us = _U64.unpack_from(body, 2)[0]
            for d in self.open:
                d.after_us = self.last_us
            self.open.clear()

    def drop(self, kind: str, pos: int, end: int, found: list[Damage]) -> None:
        msg_id = None
        if kind in ("unregistered_msg_id", "bad_data_size"):
            msg_id = _U16.unpack_from(self.raw, pos + 3)[0]
        last = found[-1] if found else None
        if last and last.kind == kind == "bad_header" and last.offset + last.size == pos:
            last.size += end - pos  # one run of skipped bytes
            return
        d = Damage(kind, pos, end - pos, msg_id, self.last_us)
        found.append(d)
        self.open.append(d)


def summarise(scan: UlogScan) -> list[dict[str, Any]]:
    """The damage grouped by (kind, message id), YAML-able and in file order.

    Returns:
        One entry per group: ``kind``, ``msg_id`` (None where the header names none),
        ``message`` (the registered format name, else None), ``count``, ``bytes``,
        ``first_offset``, ``last_offset`` and ``from_ns`` / ``to_ns``: the data timestamps
        around the dropped pieces (None at the start or the end of the log).
    """
    groups: dict[tuple[str, int | None], list[Damage]] = {}
    for d in scan.damage:
        groups.setdefault((d.kind, d.msg_id), []).append(d)
    out = []
    for (kind, msg_id), ds in groups.items():
        # Messages of different topics are not in time order in the file: the two neighbours
        # bound the dropped time range in either order.
        ends = [(d.before_us, d.after_us) for d in ds]
        before = [min(e for e in p if e is not None) for p in ends if None not in p]
        after = [max(e for e in p if e is not None) for p in ends if None not in p]
        named = kind == "bad_data_size" and msg_id is not None
        name = scan.registered.get(msg_id) if named and msg_id is not None else None
        out.append(
            {
                "kind": kind,
                "msg_id": msg_id,
                "message": name,
                "count": len(ds),
                "bytes": sum(d.size for d in ds),
                "first_offset": ds[0].offset,
                "last_offset": ds[-1].offset,
                "from_ns": min(before) * 1000 if len(before) == len(ds) else None,
                "to_ns": max(after) * 1000 if len(after) == len(ds) else None,
            }
        )
    return out


def scan_ulog(raw: bytes) -> UlogScan:
    """Walk ``raw`` (a whole ULog file) and sort its messages into kept and dropped.

    Args:
        raw: The file's bytes (starting with :data:`HEADER_MAGIC`).

    Returns:
        Kept spans, damage, valid formats and registered ids. Damage is empty for a sound
        file. The caller checks the magic first; a short file is all truncated tail.
    """
    w = _Walker(raw)
    scan = UlogScan(size=len(raw))
    n, unpack, u16, u64 = len(raw), _HEAD.unpack_from, _U16.unpack_from, _U64.unpack_from
    id_sizes = w.id_sizes  # updated in place by w.accept
    pos = start = min(_FILE_HEAD, n)  # start: of the run of kept messages that pos ends

    def cut(at: int) -> None:
        if at > start:
            scan.spans.append((start, at))

    while pos < n:
        if pos + 3 <= n:  # fast path: a sound data message (most of the file)
            size, typ = unpack(raw, pos)
            end = pos + 3 + size
            if typ == 0x44 and end <= n and size >= 10:
                lim = id_sizes.get(u16(raw, pos + 3)[0])
                if lim is not None and lim[0] <= size <= lim[1]:
                    w.last_us = u64(raw, pos + 5)[0]
                    if w.open:
                        for d in w.open:
                            d.after_us = w.last_us
                        w.open.clear()
                    pos = end
                    continue
        verdict, end = w.check(pos)
        if verdict == "ok":
            w.accept(pos, end)
            pos = end
            continue
        cut(pos)
        if verdict == "truncated_tail":
            w.drop(verdict, pos, n, scan.damage)
            pos = start = n
            break
        if verdict != "bad_header" and w.chain_ok(end):
            w.drop(verdict, pos, end, scan.damage)  # one whole message, framing intact
            pos = start = end
            continue
        nxt = pos + 1
        while nxt < n and not w.chain_ok(nxt):
            nxt += 1
        w.drop("bad_header", pos, nxt, scan.damage)
        pos = start = nxt
    cut(pos)
    scan.formats = w.sized()
    scan.registered = w.registered
    return scan


__all__ = ["HEADER_MAGIC", "Damage", "UlogScan", "scan_ulog", "summarise"]
