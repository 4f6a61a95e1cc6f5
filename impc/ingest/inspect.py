"""Summarise any supported log (our flights, ROS 1/2 bags, PX4 ULogs) as a rich table.

Per topic: message type, count, median rate (Hz), duration (s) and gaps (steps longer than
2.5 median steps, with the longest). Bag times are receive times (no deserialisation, so
any message type works); ULog times are each message's ``timestamp``, read after the
pre-scan of :mod:`impc.ingest.ulog_scan` (damaged messages left out). A damaged ROS 1 or
MCAP bag is summarised by the part salvage keeps (:mod:`impc.ingest.bag_salvage`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from rich.table import Table
from rosbags.highlevel import AnyReader

from impc.arrays import I64
from impc.errors import LogError
from impc.ingest.bag_check import DamagedBagError, check_bag
from impc.ingest.bag_repair import can_salvage, salvaged
from impc.ingest.kind import detect_kind
from impc.ingest.quality import assess
from impc.ingest.sources import QualityConfig
from impc.ingest.ulog import load_ulog


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a log: counts in messages, rate in Hz, times in s."""

    topic: str
    msgtype: str
    count: int
    rate_hz: float
    duration_s: float
    gaps: int
    max_gap_s: float


@dataclass(frozen=True)
class LogSummary:
    """A whole log: its kind, span (s) and topics."""

    path: Path
    kind: str
    duration_s: float
    topics: tuple[TopicSummary, ...]
    regions_dropped: int = 0
    """A damaged bag: regions salvage dropped (the topics are of what it kept)."""


def _summary(topic: str, msgtype: str, t_ns: I64) -> TopicSummary:
    rep = assess(t_ns, int(t_ns.min()) if len(t_ns) else 0, QualityConfig())
    gaps = rep.get("gaps", {})
    return TopicSummary(
        topic=topic,
        msgtype=msgtype,
        count=int(rep["count"]),
        rate_hz=float(rep.get("rate_hz", 0.0)),
        duration_s=float(rep.get("duration_s", 0.0)),
        gaps=int(gaps.get("count", 0)),
        max_gap_s=float(gaps.get("max_s", 0.0)),
    )


def _ulog(path: Path) -> list[tuple[str, str, I64]]:
    ulog, _, _ = load_ulog(path, None)  # pre-scanned: damaged messages are left out
    return [
        (
            d.name if d.multi_id == 0 else f"{d.name}[{d.multi_id}]",
            "ulog",
            np.asarray(d.data["timestamp"], dtype=np.int64) * 1000,
        )
        for d in ulog.data_list
        if "timestamp" in d.data  # a damaged format may have renamed it
    ]


def _bag(path: Path) -> tuple[list[tuple[str, str, I64]], int]:
    """Rows of the bag, or of its salvaged part (:mod:`impc.ingest.bag_salvage`) if it is
    damaged, and the number of regions salvage dropped."""
    try:
        check_bag(path)
        return _bag_rows(path, path), 0
    except DamagedBagError as exc:
        if not can_salvage(path):
            raise
        first = exc
    with salvaged(path) as (fixed, found):
        if not found.regions and "framing:" not in str(first):
            raise first
        return _bag_rows(fixed, path), max(1, len(found.regions))


def _bag_rows(bag: Path, path: Path) -> list[tuple[str, str, I64]]:
    try:
        with AnyReader([bag]) as reader:
            times: dict[int, list[int]] = {c.id: [] for c in reader.connections}
            for conn, t, _ in reader.messages():
                times[conn.id].append(t)
            return [
                (c.topic, c.msgtype, np.asarray(times[c.id], dtype=np.int64))
                for c in reader.connections
            ]
    except Exception as exc:  # third-party reader over untrusted bytes
        raise DamagedBagError(f"not a readable bag ({type(exc).__name__}: {exc})", path) from None


def inspect_log(path: Path) -> LogSummary:
    """Read ``path`` (kind detected from its content) and summarise every topic.

    Raises:
        LogError: Missing, unrecognised or unreadable file.
    """
    path = Path(path)
    kind = detect_kind(path)
    if kind is None:
        raise LogError("unrecognised log format (not ULog, ROS 1 bag, MCAP or .db3)", path)
    rows, dropped = (_ulog(path), 0) if kind == "ulog" else _bag(path)
    stamps = [t for _, _, t in rows if len(t)]
    span = 0.0
    if stamps:
        span = (max(int(t.max()) for t in stamps) - min(int(t.min()) for t in stamps)) * 1e-9
    topics = tuple(sorted((_summary(*r) for r in rows if len(r[2])), key=lambda s: s.topic))
    return LogSummary(
        path=path, kind=kind, duration_s=round(span, 3), topics=topics, regions_dropped=dropped
    )


def render_summary(summary: LogSummary) -> Table:
    """The summary as a rich table (one row per topic)."""
    note = (
        f", damaged: {summary.regions_dropped} regions dropped" if summary.regions_dropped else ""
    )
    table = Table(
        title=f"{summary.path} ({summary.kind}, {summary.duration_s:.3f} s{note})",
        title_justify="left",
    )
    for name, justify in (
        ("topic", "left"),
        ("type", "left"),
        ("count", "right"),
        ("rate Hz", "right"),
        ("duration s", "right"),
        ("gaps", "right"),
        ("max gap s", "right"),
    ):
        table.add_column(name, justify=justify, overflow="fold")  # type: ignore[arg-type]
    for s in summary.topics:
        table.add_row(
            s.topic,
            s.msgtype,
            str(s.count),
            f"{s.rate_hz:.1f}",
            f"{s.duration_s:.3f}",
            str(s.gaps),
            f"{s.max_gap_s:.3f}",
        )
    return table


__all__ = ["LogSummary", "TopicSummary", "inspect_log", "render_summary"]
