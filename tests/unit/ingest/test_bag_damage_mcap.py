"""Damaged but readable MCAP rosbag2 bags (and recordings killed before their index or
summary, ROS 1 and MCAP): what salvage keeps, what quality.source_damage reports, strict.
The MCAP bags are rewritten by ``mcap``'s writer in about 30 chunks with CRCs.
"""

from __future__ import annotations

import struct
from pathlib import Path
from typing import Any

import pytest

from impc.errors import LogError
from impc.io.flight import FlightLog

from .bag_damage import (
    CHUNK_BYTES,
    N_IMU,
    check_lost,
    damaged_copy,
    ingest,
    kept_equal,
    mcap_chunks,
    rel_s,
    report,
)
from .conftest import BagFactory


@pytest.fixture
def mcap(make_bag: BagFactory, tmp_path: Path) -> tuple[Path, FlightLog, list[Any]]:
    folder = make_bag("mcap", n=N_IMU, chunk_bytes=CHUNK_BYTES)
    chunks = mcap_chunks(next(folder.glob("*.mcap")))
    assert len(chunks) >= 20
    return folder, ingest(folder, "ros2", tmp_path / "good"), chunks


def test_mcap_chunk_with_a_crc_mismatch_is_dropped_alone(
    mcap: tuple[Path, FlightLog, list[Any]], tmp_path: Path
) -> None:
    folder, good, chunks = mcap
    k = len(chunks) // 2
    (at, lost), (nxt, _) = chunks[k], chunks[k + 1]

    def flip(data: bytes) -> bytes:
        raw = bytearray(data)
        mid = at + (nxt - at) // 3  # inside the chunk's records (uncompressed)
        raw[mid] ^= 0x01
        return bytes(raw)

    bad = damaged_copy(folder, tmp_path, flip)
    flight = ingest(bad, "ros2", tmp_path / "f")
    kept_equal(flight, good, lost)
    rep = report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"] == "chunk CRC mismatch"
    assert entry["first_offset"] == at
    check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
    assert rep["messages_kept"] == {
        "/imu/data": N_IMU - len(lost["/imu/data"]),
        "/odom": N_IMU // 4 - len(lost["/odom"]),
    }
    with pytest.raises(LogError) as err:
        ingest(bad, "ros2", tmp_path / "s", strict=True)
    assert "\n" not in str(err.value)
    assert "checksum mismatch" in str(err.value)


def test_mcap_truncated_mid_chunk_without_summary(
    mcap: tuple[Path, FlightLog, list[Any]], tmp_path: Path
) -> None:
    folder, good, chunks = mcap
    k = 2 * len(chunks) // 3
    at = chunks[k][0]
    bad = damaged_copy(folder, tmp_path, lambda d: d[: at + 500])
    flight = ingest(bad, "ros2", tmp_path / "f")
    lost: dict[str, set[int]] = {}
    for _, times in chunks[k:]:
        for topic, ts in times.items():
            lost.setdefault(topic, set()).update(ts)
    kept_equal(flight, good, lost)
    (entry,) = report(flight)["dropped"]
    assert entry["kind"] == "truncated (record runs past the end)"
    assert (entry["first_offset"], entry["end_offset"]) == (at, at + 500)
    assert entry["after"] == "end of file"
    t0 = good.metadata["ingest"]["t0_ns"]
    last_kept = max(max(ts) for _, times in chunks[:k] for ts in times.values())
    assert (entry["from_s"], entry["to_s"]) == (rel_s(last_kept, t0), None)
    with pytest.raises(LogError) as err:
        ingest(bad, "ros2", tmp_path / "s", strict=True)
    victim = next(bad.glob("*.mcap"))
    length = struct.unpack_from("<Q", victim.read_bytes(), at + 1)[0]
    assert str(err.value) == (
        f"{victim}: not a readable bag (framing: record at byte {at} states {length} bytes, "
        "past the end of the file)"
    )


@pytest.mark.parametrize("kind", ["ros1", "mcap"])
def test_recording_killed_before_the_index_keeps_every_message(
    make_bag: BagFactory, tmp_path: Path, kind: str
) -> None:
    """Cut where the index (ROS 1: connections and chunk infos at ``index_pos``) or the
    summary (MCAP: at the footer's ``summary_start``) begins: every chunk is whole."""
    src = make_bag(kind, n=N_IMU, chunk_bytes=CHUNK_BYTES, bz2=kind == "ros1")
    victim = src if kind == "ros1" else next(src.glob("*.mcap"))
    raw = victim.read_bytes()
    if kind == "ros1":
        hlen = struct.unpack_from("<I", raw, 13)[0]
        at = raw.index(b"index_pos=", 13, 17 + hlen) + len(b"index_pos=")
        cut = struct.unpack_from("<Q", raw, at)[0]
    else:
        cut = struct.unpack_from("<Q", raw, len(raw) - 8 - 20)[0]  # footer.summary_start
    good = ingest(src, "ros1" if kind == "ros1" else "ros2", tmp_path / "good")
    if kind == "ros1":
        bad = tmp_path / "killed.bag"
        bad.write_bytes(raw[:cut])
    else:
        bad = damaged_copy(src, tmp_path, lambda d: d[:cut])
    flight = ingest(bad, "ros1" if kind == "ros1" else "ros2", tmp_path / "f")
    kept_equal(flight, good, {})
    rep = report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"].startswith("index or summary unusable (not a readable bag (framing: ")
    assert (entry["bytes"], entry["messages_lost"], entry["from_s"]) == (0, {}, None)
    assert rep["messages_kept"] == {"/imu/data": N_IMU, "/odom": N_IMU // 4}


def test_mcap_zeroed_record_header_inside_a_chunk_without_crc(
    make_bag: BagFactory, tmp_path: Path
) -> None:
    """rosbags' own MCAP writer leaves the chunk CRC zero: a zeroed record header inside the
    chunk is caught by the record walk inside it, which resynchronises on the next record."""
    folder = make_bag("mcap")  # 40 IMU + 10 odometry messages in one chunk
    ((at, _),) = mcap_chunks(next(folder.glob("*.mcap")))
    raw = next(folder.glob("*.mcap")).read_bytes()
    assert struct.unpack_from("<I", raw, at + 9 + 24)[0] == 0  # uncompressed_crc
    start = at + 9 + 28 + 4 + 8  # the chunk's records (compression "": no name bytes)
    pos, records = start, []
    while len(records) < 20:  # (offset in the records, opcode, total size)
        op, length = struct.unpack_from("<BQ", raw, pos)
        records.append((pos - start, op, 9 + length))
        pos += 9 + length
    off, op, size = records[15]
    assert op == 0x05
    cut = start + off
    bad = damaged_copy(folder, tmp_path, lambda d: d[:cut] + bytes(9) + d[cut + 9 :])
    flight = ingest(bad, "ros2", tmp_path / "f")
    rep = report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"] == f"unknown record type inside a chunk ({off}-{off + size})"
    assert (entry["bytes"], entry["first_offset"]) == (size, at)
    assert entry["time_range_from"] == "index records"
    ((topic, n),) = entry["messages_lost"].items()
    assert n == 1
    kept = {"/imu/data": 40, "/odom": 10}
    kept[topic] -= 1
    assert rep["messages_kept"] == kept
    assert len(flight.imu.t_ns) == kept["/imu/data"]
