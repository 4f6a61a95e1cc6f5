"""Damaged but readable ROS 1 bags: what salvage keeps, what quality.source_damage reports,
strict. Bags of 2,000 IMU (200 Hz) and 500 odometry (50 Hz) messages in about 30 bz2
chunks written with rosbags, the sample Husky bag, and a payload that does not deserialise.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Reader as Reader1

from impc.errors import LogError
from impc.ingest.inspect import inspect_log
from impc.io.flight import FlightLog
from impc.io.reader import read_flight
from impc.stages.ingest import ingest_file

from .bag_damage import (
    CHUNK_BYTES,
    N_IMU,
    check_lost,
    ingest,
    kept_equal,
    rel_s,
    report,
    ros1_chunks,
)
from .conftest import BagFactory


@pytest.fixture
def ros1(make_bag: BagFactory, tmp_path: Path) -> tuple[Path, FlightLog, list[Any]]:
    bag = make_bag("ros1", n=N_IMU, chunk_bytes=CHUNK_BYTES, bz2=True)
    chunks = ros1_chunks(bag)
    assert len(chunks) >= 20
    return bag, ingest(bag, "ros1", tmp_path / "good"), chunks


def test_ros1_chunk_that_does_not_decompress_is_dropped_alone(
    ros1: tuple[Path, FlightLog, list[Any]], tmp_path: Path
) -> None:
    bag, good, chunks = ros1
    k = len(chunks) // 2
    (at, lost), (nxt, _) = chunks[k], chunks[k + 1]
    raw = bytearray(bag.read_bytes())
    mid = (at + nxt) // 2 - 200  # inside the chunk's bz2 data, before its index records
    raw[mid : mid + 16] = bytes(b ^ 0xFF for b in raw[mid : mid + 16])
    bad = tmp_path / "bad.bag"
    bad.write_bytes(bytes(raw))
    flight = ingest(bad, "ros1", tmp_path / "f")
    assert sum(len(v) for v in lost.values()) > 50
    kept_equal(flight, good, lost)
    rep = report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"] == "chunk does not decompress (bz2)"
    assert entry["first_offset"] == at
    assert entry["after"] == "resynchronised at the next valid record"
    check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
    assert rep["messages_kept"] == {
        "/imu/data": N_IMU - len(lost["/imu/data"]),
        "/odom": N_IMU // 4 - len(lost["/odom"]),
    }
    assert rep["pieces_dropped"] == 1
    with pytest.raises(LogError) as err:
        ingest(bad, "ros1", tmp_path / "s", strict=True)
    assert "\n" not in str(err.value)
    assert str(err.value).startswith(f"{bad}: not a readable bag (")


def test_ros1_corrupted_chunk_length_resyncs_at_its_index(
    ros1: tuple[Path, FlightLog, list[Any]], tmp_path: Path
) -> None:
    bag, good, chunks = ros1
    k = len(chunks) // 3
    at, lost = chunks[k]
    raw = bytearray(bag.read_bytes())
    hlen = struct.unpack_from("<I", raw, at)[0]
    dlen = struct.unpack_from("<I", raw, at + 4 + hlen)[0]
    struct.pack_into("<I", raw, at + 4 + hlen, 0xFFFFFF00)
    bad = tmp_path / "len.bag"
    bad.write_bytes(bytes(raw))
    flight = ingest(bad, "ros1", tmp_path / "f")
    kept_equal(flight, good, lost)
    (entry,) = report(flight)["dropped"]
    assert entry["kind"] == "chunk's data length runs past the end of the file"
    assert entry["first_offset"] == at
    assert entry["end_offset"] == at + 8 + hlen + dlen  # the chunk record, exactly
    check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
    with pytest.raises(LogError) as err:
        ingest(bad, "ros1", tmp_path / "s", strict=True)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg == (
        f"{bad}: not a readable bag (framing: record data at byte {at} states "
        f"{0xFFFFFF00} bytes, past the end of the file)"
    )


def test_ros1_truncated_mid_chunk_keeps_the_whole_chunks_before(
    ros1: tuple[Path, FlightLog, list[Any]], tmp_path: Path
) -> None:
    bag, good, chunks = ros1
    k = 2 * len(chunks) // 3
    at = chunks[k][0]
    bad = tmp_path / "cut.bag"
    bad.write_bytes(bag.read_bytes()[: at + 300])  # no index, no chunk infos
    flight = ingest(bad, "ros1", tmp_path / "f")
    lost: dict[str, set[int]] = {}
    for _, times in chunks[k:]:
        for topic, ts in times.items():
            lost.setdefault(topic, set()).update(ts)
    kept_equal(flight, good, lost)
    (entry,) = report(flight)["dropped"]
    assert entry["kind"] == "truncated (last record cut off)"
    assert entry["after"] == "end of file"
    assert (entry["first_offset"], entry["end_offset"]) == (at, at + 300)
    assert entry["messages_lost"] is None  # the index that would say is gone with it
    t0 = good.metadata["ingest"]["t0_ns"]
    last_kept = max(max(ts) for _, times in chunks[:k] for ts in times.values())
    assert (entry["from_s"], entry["to_s"]) == (rel_s(last_kept, t0), None)
    assert entry["time_range_from"] == "kept messages before and after"
    summary = inspect_log(bad)  # inspect shows the salvageable part
    counts = {t.topic: t.count for t in summary.topics}
    kept = {"/imu/data": N_IMU - len(lost["/imu/data"]), "/odom": N_IMU // 4 - len(lost["/odom"])}
    assert counts == report(flight)["messages_kept"] == kept
    assert len(flight.imu.t_ns) == kept["/imu/data"]
    assert summary.regions_dropped == 1


def test_ros1_with_nothing_left_is_a_one_line_error(make_bag: BagFactory, tmp_path: Path) -> None:
    bag = make_bag("ros1", n=N_IMU, chunk_bytes=CHUNK_BYTES, bz2=True)
    at = ros1_chunks(bag)[0][0]
    bad = tmp_path / "head.bag"
    bad.write_bytes(bag.read_bytes()[: at + 100])
    with pytest.raises(LogError) as err:
        ingest(bad, "ros1", tmp_path / "f")
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{bad}: damaged bag: 1 regions dropped, first: truncated")
    assert msg.endswith(
        "what is left cannot be used: topic map names topics not in the bag: ['/imu/data', '/odom']"
    )


def test_real_ros1_bag_with_a_zeroed_block(samples_dir: Path, tmp_path: Path) -> None:
    """The sample Husky bag (bz2 chunks), 4 KiB zeroed in the middle of its middle chunk."""
    src = samples_dir / "ros1_husky_imu.bag"
    topics = {"/imu/data": "/imu", "/husky_velocity_controller/odom": "/estimate"}
    chunks = ros1_chunks(src)
    k = len(chunks) // 2
    (at, lost), (nxt, _) = chunks[k], chunks[k + 1]
    raw = bytearray(src.read_bytes())
    mid = (at + nxt) // 2
    raw[mid : mid + 4096] = bytes(4096)
    bad = tmp_path / "zeroed.bag"
    bad.write_bytes(bytes(raw))
    good = read_flight(ingest_file(src, "ros1", tmp_path / "good", topics))
    flight = read_flight(ingest_file(bad, "ros1", tmp_path / "bad", topics))
    assert len(good.imu.t_ns) - len(flight.imu.t_ns) == len(lost["/imu/data"]) == 1244
    # Index times are receive times, the flight's are header stamps: the lost messages are
    # one run of samples, the rest identical.
    j = int(np.flatnonzero(good.imu.t_ns[: len(flight.imu.t_ns)] != flight.imu.t_ns)[0])
    keep = np.r_[0:j, j + 1244 : len(good.imu.t_ns)]
    for f in ("t_ns", "gyro_rad_s", "accel_m_s2"):
        np.testing.assert_array_equal(getattr(flight.imu, f), getattr(good.imu, f)[keep])
    rep = report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"] == "chunk does not decompress (bz2)"
    assert (entry["first_offset"], entry["bytes"]) == (at, 126979)
    check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
    assert entry["messages_lost"] == {
        "/fix": 104,
        "/husky_velocity_controller/odom": 414,
        "/imu/data": 1244,
    }
    assert rep["messages_kept"] == {
        "/fix": 885,
        "/husky_velocity_controller/odom": 3538,
        "/imu/data": 10621,
    }


def test_message_that_does_not_deserialise_is_dropped_alone(
    make_bag: BagFactory, tmp_path: Path
) -> None:
    """Framing intact, one IMU payload damaged (its frame_id length set to 2^24): that one
    message is dropped and listed; the check and the walk have nothing to say about it."""
    bag = make_bag("ros1")
    with Reader1(bag) as r:
        imu = next(c.id for c in r.connections if c.topic == "/imu/data")
        entry17 = r.indexes[imu][17]
        datapos = r.chunks[entry17.chunk_pos].datapos
    raw = bytearray(bag.read_bytes())
    rec = datapos + entry17.offset
    hlen = struct.unpack_from("<I", raw, rec)[0]
    payload = rec + 8 + hlen
    struct.pack_into("<I", raw, payload + 12, 1 << 24)  # after seq and stamp
    bad = tmp_path / "payload.bag"
    bad.write_bytes(bytes(raw))
    good = ingest(bag, "ros1", tmp_path / "good")
    flight = ingest(bad, "ros1", tmp_path / "f")
    kept_equal(flight, good, {"/imu/data": {entry17.time}})
    rep = report(flight)
    (entry,) = rep["dropped"]
    t0 = good.metadata["ingest"]["t0_ns"]
    assert (entry["kind"], entry["count"], entry["messages_lost"]) == (
        "message does not deserialise",
        1,
        {"/imu/data": 1},
    )
    assert entry["from_s"] == entry["to_s"] == rel_s(entry17.time, t0) == 0.085
    assert rep["messages_kept"] == {"/imu/data": 39, "/odom": 10}
    with pytest.raises(LogError) as err:
        ingest(bad, "ros1", tmp_path / "s", strict=True)
    assert "\n" not in str(err.value)
    assert str(err.value).startswith(f"{bad}: not a readable bag (")
