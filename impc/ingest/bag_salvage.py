"""Salvage a damaged ROS 1 bag or MCAP rosbag2: keep what validates, say what was dropped.

A bag that fails the framing check of :mod:`impc.ingest.bag_check` (or that rosbags cannot
read) is walked record by record from the start with the same bounded, seek-free reads
(:mod:`impc.ingest.bag_salvage_ros1`, :mod:`impc.ingest.bag_salvage_mcap`): a record is kept
only if its header parses and every length it states lies inside the file or its chunk; a
chunk only if its compression is known, its uncompressed size is at most
:data:`~impc.ingest.bag_check.MAX_CHUNK_BYTES` and matches, and (MCAP) its CRC, where
non-zero, matches. At a record that does not validate the walk *resynchronises*: it moves
to the next offset where a record validates and is followed by another valid record (or the
end), and drops the bytes between as one :class:`Region`. A chunk that does not validate is
dropped whole; records inside a sound chunk are walked the same way.

What a region lost comes, best first, from the index records that follow its chunk (ROS 1
index data, MCAP message index: every lost message's connection and time), from the chunk
headers (MCAP ``message_start/end_time``) or ROS 1 chunk-info records (times and counts per
connection), or else from the times of the kept messages just before and after it in the
file (count unknown). The kept messages are written, as raw serialized bytes with the same
connections and timestamps, to a repaired bag in a temporary folder (rosbags' ROS 1 writer,
``mcap``'s writer: :func:`impc.ingest.bag_repair.salvaged`) that the normal reading path
reads; the folder is removed afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class Region:
    """One dropped piece of the file: bytes ``[start, end)`` and what was lost with it."""

    start: int
    end: int
    kind: str
    resumed: bool
    """True: the walk resynchronised at ``end``; False: it stopped (the end of the file)."""
    kept_before: int
    """Messages kept when it was dropped (its neighbours in file order)."""
    lost: dict[int, list[int]] = field(default_factory=dict)
    """Connection id -> times (ns) of the lost messages, from index records."""
    indexed: bool = False
    """Index records described it: ``lost`` is exact (empty: every message was recovered)."""
    chunk_times: tuple[int, int] | None = None
    chunk_counts: dict[int, int] | None = None
    size: int | None = None
    """Bytes dropped where they are not ``end - start``: uncompressed bytes dropped inside a
    compressed chunk (``start``, ``end``: that chunk's record)."""


@dataclass
class Kept:
    """A message that validated: connection id, time (ns), raw bytes, format extras."""

    conn: int
    t_ns: int
    data: bytes
    extra: tuple[int, ...] = ()


@dataclass
class ChunkState:
    """The chunk (or dropped region) that index records which follow it describe."""

    region: Region | None = None
    """Set when the whole chunk was dropped: every indexed message is lost with it."""
    inner: list[tuple[int, int, Region]] = field(default_factory=list)
    """Regions dropped inside a kept chunk, as ``[lo, hi)`` offsets in its records."""
    kept: set[int] = field(default_factory=set)
    """Offsets (in the chunk's records) of the messages kept."""
    base: int | None = None
    """File offset of the records of a dropped, uncompressed chunk, where its header said:
    messages that resynchronisation kept from inside it are recorded in ``kept``."""

    def lose(self, conn: int, t_ns: int, offset: int) -> None:
        """An index entry: if its message was not kept, add it to the region it lay in."""
        if self.region is not None:
            self.region.indexed = True
        if offset in self.kept:
            return
        reg = self.region or next((r for lo, hi, r in self.inner if lo <= offset < hi), None)
        if reg is not None:
            reg.lost.setdefault(conn, []).append(t_ns)


@dataclass
class Salvage:
    """The result of a walk: kept messages in file order, dropped regions, connections."""

    messages: list[Kept] = field(default_factory=list)
    regions: list[Region] = field(default_factory=list)
    topics: dict[int, str] = field(default_factory=dict)
    meta: dict[int, dict[str, Any]] = field(default_factory=dict)
    """Connection id -> the format's connection fields (for the writer)."""

    def drop(self, start: int, end: int, kind: str, resumed: bool) -> Region:
        """Record ``[start, end)`` as dropped; returns the region."""
        reg = Region(start, end, kind, resumed, len(self.messages))
        self.regions.append(reg)
        return reg

    def kept_counts(self) -> dict[str, int]:
        """Source topic -> messages kept."""
        out: dict[str, int] = {}
        for m in self.messages:
            topic = self.topics.get(m.conn, f"connection {m.conn}")
            out[topic] = out.get(topic, 0) + 1
        return dict(sorted(out.items()))

    def report(self) -> list[dict[str, Any]]:
        """One YAML-able entry per region (``SourceRecord.damage``), in file order."""
        return [self._entry(r) for r in self.regions]

    def _entry(self, r: Region) -> dict[str, Any]:
        name = self.topics.get
        lost: dict[str, int] | None = None
        times: list[int] = []
        if r.lost or r.indexed or r.end == r.start:  # a zero-byte region: a note, no loss
            lost = {}
            for conn, ts in r.lost.items():
                topic = name(conn, f"connection {conn}")
                lost[topic] = lost.get(topic, 0) + len(ts)
                times += ts
            source = "index records" if r.lost or r.indexed else "nothing dropped"
        elif r.chunk_counts is not None and r.chunk_times is not None:
            lost = {}
            for conn, n in r.chunk_counts.items():
                topic = name(conn, f"connection {conn}")
                lost[topic] = lost.get(topic, 0) + n
            times = list(r.chunk_times)
            source = "chunk info record"
        elif r.chunk_times is not None:
            times = list(r.chunk_times)
            source = "chunk header"
        else:  # the kept neighbours in file order; an end of the bag leaves that side open
            i = min(r.kept_before, len(self.messages))
            before = self.messages[i - 1].t_ns if i > 0 else None
            after = self.messages[i].t_ns if i < len(self.messages) else None
            if before is not None and after is not None and after < before:
                before, after = after, before  # topics interleave out of time order
            return self._base(r, None, "kept messages before and after") | {
                "from_ns": before,
                "to_ns": after,
            }
        return self._base(r, lost, source) | {
            "from_ns": min(times) if times else None,
            "to_ns": max(times) if times else None,
        }

    @staticmethod
    def _base(r: Region, lost: dict[str, int] | None, source: str) -> dict[str, Any]:
        return {
            "kind": r.kind,
            "count": 1,
            "bytes": r.end - r.start if r.size is None else r.size,
            "first_offset": r.start,
            "end_offset": r.end,
            "after": "resynchronised at the next valid record" if r.resumed else "end of file",
            "topics": None if lost is None else sorted(lost),
            "messages_lost": None if lost is None else dict(sorted(lost.items())),
            "time_range_from": source,
        }


def undecodable_report(bad: dict[str, list[tuple[int, int]]]) -> list[dict[str, Any]]:
    """Damage entries for messages whose framing validated but whose payload rosbags could
    not deserialise: ``bad`` topic -> (receive time ns, bytes) of each; one entry a topic."""
    return [
        {
            "kind": "message does not deserialise",
            "count": len(items),
            "bytes": sum(n for _, n in items),
            "first_offset": None,
            "end_offset": None,
            "after": "next message",
            "topics": [topic],
            "messages_lost": {topic: len(items)},
            "time_range_from": "receive times of those messages",
            "from_ns": min(t for t, _ in items),
            "to_ns": max(t for t, _ in items),
        }
        for topic, items in sorted(bad.items())
    ]


__all__ = ["ChunkState", "Kept", "Region", "Salvage", "undecodable_report"]
