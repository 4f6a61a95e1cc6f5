"""Helpers of the damaged-bag tests: ingest as the CLI does, what each chunk of a sound bag
holds (read with rosbags' ROS 1 index and ``mcap``'s stream reader, not with the salvage
walk under test), and checks of the kept samples and of ``quality.source_damage``."""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path
from typing import Any

import numpy as np
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag1 import Reader as Reader1

from impc.io.flight import FlightLog
from impc.io.reader import read_flight
from impc.stages.ingest import ingest_file

TOPICS = {"/imu/data": "/imu", "/odom": "/estimate"}
N_IMU = 2000
CHUNK_BYTES = 32 << 10


def ingest(src: Path, kind: str, out: Path, strict: bool = False) -> FlightLog:
    ingest_file(src, kind, out, TOPICS, strict=strict)
    return read_flight(out)


def rel_s(t_ns: int, t0: int) -> float:
    return round((t_ns - t0) * 1e-9, 6)


def kept_equal(flight: FlightLog, good: FlightLog, lost: dict[str, set[int]]) -> None:
    """``flight`` holds exactly ``good``'s samples minus the ``lost`` times, sample for sample
    (odometry: inside the kept IMU span, which the ingest segment is)."""
    imu_t = good.imu.t_ns[~np.isin(good.imu.t_ns, sorted(lost.get("/imu/data", set())))]
    for fld, topic in (("imu", "/imu/data"), ("estimate", "/odom")):
        a, b = getattr(good, fld), getattr(flight, fld)
        keep = ~np.isin(a.t_ns, sorted(lost.get(topic, set())))
        keep &= (a.t_ns >= imu_t.min()) & (a.t_ns <= imu_t.max())
        assert len(b.t_ns) == int(keep.sum())
        for f in dataclasses.fields(a):
            v = getattr(a, f.name)
            want = v if f.name.endswith("_cov") else v[keep]
            np.testing.assert_array_equal(getattr(b, f.name), want)


def ros1_chunks(bag: Path) -> list[tuple[int, dict[str, set[int]]]]:
    """(file offset, topic -> message times) of every chunk, from rosbags' index."""
    with Reader1(bag) as r:
        topic = {c.id: c.topic for c in r.connections}
        out = {ci.pos: dict[str, set[int]]() for ci in r.chunk_infos}
        for cid, entries in r.indexes.items():
            for e in entries:
                out[e.chunk_pos].setdefault(topic[cid], set()).add(e.time)
    return sorted(out.items())


def mcap_chunks(mcap_file: Path) -> list[tuple[int, dict[str, set[int]]]]:
    """(file offset, topic -> message times) of every chunk, from ``mcap``'s stream reader."""
    raw = mcap_file.read_bytes()
    chunks = []
    pos = 8
    while pos < len(raw) - 8:  # the chunk offsets: record starts with opcode 0x06
        op, length = struct.unpack_from("<BQ", raw, pos)
        if op == 0x06:
            chunks.append(pos)
        pos += 9 + length
    with mcap_file.open("rb") as fh:
        recs = list(StreamReader(fh, emit_chunks=True).records)
    topics = {c.id: c.topic for c in summary_channels(mcap_file)}
    out = []
    for at, ch in zip(chunks, [r for r in recs if isinstance(r, Chunk)], strict=True):
        times: dict[str, set[int]] = {}
        for m in breakup_chunk(ch, validate_crc=True):
            if isinstance(m, Message):
                times.setdefault(topics[m.channel_id], set()).add(m.log_time)
        out.append((at, times))
    return out


def summary_channels(mcap_file: Path) -> list[Any]:
    from mcap.reader import make_reader

    with mcap_file.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    return list(summary.channels.values())


def report(flight: FlightLog) -> dict[str, Any]:
    rep: dict[str, Any] = flight.metadata["quality"]["source_damage"]
    return rep


def check_lost(entry: dict[str, Any], lost: dict[str, set[int]], t0: int) -> None:
    assert entry["messages_lost"] == {k: len(v) for k, v in sorted(lost.items())}
    every = set().union(*lost.values())
    assert entry["from_s"] == rel_s(min(every), t0)
    assert entry["to_s"] == rel_s(max(every), t0)
    assert entry["time_range_from"] == "index records"


def damaged_copy(folder: Path, tmp_path: Path, change: Any) -> Path:
    out = tmp_path / "damaged"
    out.mkdir()
    for f in folder.iterdir():
        data = f.read_bytes()
        (out / f.name).write_bytes(change(data) if f.suffix == ".mcap" else data)
    return out
