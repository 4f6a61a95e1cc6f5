"""Damaged but readable bags: what salvage keeps, what quality.source_damage reports, strict.

Bags of 2,000 IMU (200 Hz) and 500 odometry (50 Hz) messages in about 30 chunks, written
with rosbags (ROS 1: bz2 chunks; MCAP: rewritten by ``mcap``'s writer with CRCs). What each
chunk holds is read from the sound bag with the libraries (rosbags' ROS 1 index, ``mcap``'s
stream reader), not with the salvage walk under test.
"""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from mcap.records import Chunk, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.rosbag1 import Reader as Reader1

from impc.errors import LogError
from impc.ingest.inspect import inspect_log
from impc.io.flight import FlightLog
from impc.io.reader import read_flight
from impc.stages.ingest import ingest_file

from .conftest import BagFactory

TOPICS = {"/imu/data": "/imu", "/odom": "/estimate"}
N_IMU = 2000
CHUNK_BYTES = 32 << 10


def _ingest(src: Path, kind: str, out: Path, strict: bool = False) -> FlightLog:
    ingest_file(src, kind, out, TOPICS, strict=strict)
    return read_flight(out)


def _s(t_ns: int, t0: int) -> float:
    return round((t_ns - t0) * 1e-9, 6)


def _kept_equal(flight: FlightLog, good: FlightLog, lost: dict[str, set[int]]) -> None:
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


def _ros1_chunks(bag: Path) -> list[tuple[int, dict[str, set[int]]]]:
    """(file offset, topic -> message times) of every chunk, from rosbags' index."""
    with Reader1(bag) as r:
        topic = {c.id: c.topic for c in r.connections}
        out = {ci.pos: dict[str, set[int]]() for ci in r.chunk_infos}
        for cid, entries in r.indexes.items():
            for e in entries:
                out[e.chunk_pos].setdefault(topic[cid], set()).add(e.time)
    return sorted(out.items())


def _mcap_chunks(mcap_file: Path) -> list[tuple[int, dict[str, set[int]]]]:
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
    topics = {c.id: c.topic for c in _summary_channels(mcap_file)}
    out = []
    for at, ch in zip(chunks, [r for r in recs if isinstance(r, Chunk)], strict=True):
        times: dict[str, set[int]] = {}
        for m in breakup_chunk(ch, validate_crc=True):
            if isinstance(m, Message):
                times.setdefault(topics[m.channel_id], set()).add(m.log_time)
        out.append((at, times))
    return out


def _summary_channels(mcap_file: Path) -> list[Any]:
    from mcap.reader import make_reader

    with mcap_file.open("rb") as fh:
        summary = make_reader(fh).get_summary()
    assert summary is not None
    return list(summary.channels.values())


@pytest.fixture
def ros1(make_bag: BagFactory, tmp_path: Path) -> tuple[Path, FlightLog, list[Any]]:
    bag = make_bag("ros1", n=N_IMU, chunk_bytes=CHUNK_BYTES, bz2=True)
    chunks = _ros1_chunks(bag)
    assert len(chunks) >= 20
    return bag, _ingest(bag, "ros1", tmp_path / "good"), chunks


def _report(flight: FlightLog) -> dict[str, Any]:
    rep: dict[str, Any] = flight.metadata["quality"]["source_damage"]
    return rep


def _check_lost(entry: dict[str, Any], lost: dict[str, set[int]], t0: int) -> None:
    assert entry["messages_lost"] == {k: len(v) for k, v in sorted(lost.items())}
    every = set().union(*lost.values())
    assert entry["from_s"] == _s(min(every), t0)
    assert entry["to_s"] == _s(max(every), t0)
    assert entry["time_range_from"] == "index records"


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
    flight = _ingest(bad, "ros1", tmp_path / "f")
    assert sum(len(v) for v in lost.values()) > 50
    _kept_equal(flight, good, lost)
    rep = _report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"] == "chunk does not decompress (bz2)"
    assert entry["first_offset"] == at
    assert entry["after"] == "resynchronised at the next valid record"
    _check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
    assert rep["messages_kept"] == {
        "/imu/data": N_IMU - len(lost["/imu/data"]),
        "/odom": N_IMU // 4 - len(lost["/odom"]),
    }
    assert rep["pieces_dropped"] == 1
    with pytest.raises(LogError) as err:
        _ingest(bad, "ros1", tmp_path / "s", strict=True)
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
    flight = _ingest(bad, "ros1", tmp_path / "f")
    _kept_equal(flight, good, lost)
    (entry,) = _report(flight)["dropped"]
    assert entry["kind"] == "chunk's data length runs past the end of the file"
    assert entry["first_offset"] == at
    assert entry["end_offset"] == at + 8 + hlen + dlen  # the chunk record, exactly
    _check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
    with pytest.raises(LogError) as err:
        _ingest(bad, "ros1", tmp_path / "s", strict=True)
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
    flight = _ingest(bad, "ros1", tmp_path / "f")
    lost: dict[str, set[int]] = {}
    for _, times in chunks[k:]:
        for topic, ts in times.items():
            lost.setdefault(topic, set()).update(ts)
    _kept_equal(flight, good, lost)
    (entry,) = _report(flight)["dropped"]
    assert entry["kind"] == "truncated (last record cut off)"
    assert entry["after"] == "end of file"
    assert (entry["first_offset"], entry["end_offset"]) == (at, at + 300)
    assert entry["messages_lost"] is None  # the index that would say is gone with it
    t0 = good.metadata["ingest"]["t0_ns"]
    last_kept = max(max(ts) for _, times in chunks[:k] for ts in times.values())
    assert (entry["from_s"], entry["to_s"]) == (_s(last_kept, t0), None)
    assert entry["time_range_from"] == "kept messages before and after"
    summary = inspect_log(bad)  # inspect shows the salvageable part
    counts = {t.topic: t.count for t in summary.topics}
    kept = {"/imu/data": N_IMU - len(lost["/imu/data"]), "/odom": N_IMU // 4 - len(lost["/odom"])}
    assert counts == _report(flight)["messages_kept"] == kept
    assert len(flight.imu.t_ns) == kept["/imu/data"]
    assert summary.regions_dropped == 1


def test_ros1_with_nothing_left_is_a_one_line_error(make_bag: BagFactory, tmp_path: Path) -> None:
    bag = make_bag("ros1", n=N_IMU, chunk_bytes=CHUNK_BYTES, bz2=True)
    at = _ros1_chunks(bag)[0][0]
    bad = tmp_path / "head.bag"
    bad.write_bytes(bag.read_bytes()[: at + 100])
    with pytest.raises(LogError) as err:
        _ingest(bad, "ros1", tmp_path / "f")
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{bad}: damaged bag: 1 regions dropped, first: truncated")
    assert msg.endswith(
        "what is left cannot be used: topic map names topics not in the bag: ['/imu/data', '/odom']"
    )


@pytest.fixture
def mcap(make_bag: BagFactory, tmp_path: Path) -> tuple[Path, FlightLog, list[Any]]:
    folder = make_bag("mcap", n=N_IMU, chunk_bytes=CHUNK_BYTES)
    chunks = _mcap_chunks(next(folder.glob("*.mcap")))
    assert len(chunks) >= 20
    return folder, _ingest(folder, "ros2", tmp_path / "good"), chunks


def _damaged_copy(folder: Path, tmp_path: Path, change: Any) -> Path:
    out = tmp_path / "damaged"
    out.mkdir()
    for f in folder.iterdir():
        data = f.read_bytes()
        (out / f.name).write_bytes(change(data) if f.suffix == ".mcap" else data)
    return out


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

    bad = _damaged_copy(folder, tmp_path, flip)
    flight = _ingest(bad, "ros2", tmp_path / "f")
    _kept_equal(flight, good, lost)
    rep = _report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"] == "chunk CRC mismatch"
    assert entry["first_offset"] == at
    _check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
    assert rep["messages_kept"] == {
        "/imu/data": N_IMU - len(lost["/imu/data"]),
        "/odom": N_IMU // 4 - len(lost["/odom"]),
    }
    with pytest.raises(LogError) as err:
        _ingest(bad, "ros2", tmp_path / "s", strict=True)
    assert "\n" not in str(err.value)
    assert "checksum mismatch" in str(err.value)


def test_mcap_truncated_mid_chunk_without_summary(
    mcap: tuple[Path, FlightLog, list[Any]], tmp_path: Path
) -> None:
    folder, good, chunks = mcap
    k = 2 * len(chunks) // 3
    at = chunks[k][0]
    bad = _damaged_copy(folder, tmp_path, lambda d: d[: at + 500])
    flight = _ingest(bad, "ros2", tmp_path / "f")
    lost: dict[str, set[int]] = {}
    for _, times in chunks[k:]:
        for topic, ts in times.items():
            lost.setdefault(topic, set()).update(ts)
    _kept_equal(flight, good, lost)
    (entry,) = _report(flight)["dropped"]
    assert entry["kind"] == "truncated (record runs past the end)"
    assert (entry["first_offset"], entry["end_offset"]) == (at, at + 500)
    assert entry["after"] == "end of file"
    t0 = good.metadata["ingest"]["t0_ns"]
    last_kept = max(max(ts) for _, times in chunks[:k] for ts in times.values())
    assert (entry["from_s"], entry["to_s"]) == (_s(last_kept, t0), None)
    with pytest.raises(LogError) as err:
        _ingest(bad, "ros2", tmp_path / "s", strict=True)
    victim = next(bad.glob("*.mcap"))
    length = struct.unpack_from("<Q", victim.read_bytes(), at + 1)[0]
    assert str(err.value) == (
        f"{victim}: not a readable bag (framing: record at byte {at} states {length} bytes, "
        "past the end of the file)"
    )


def test_real_ros1_bag_with_a_zeroed_block(samples_dir: Path, tmp_path: Path) -> None:
    """The sample Husky bag (bz2 chunks), 4 KiB zeroed in the middle of its middle chunk."""
    src = samples_dir / "ros1_husky_imu.bag"
    topics = {"/imu/data": "/imu", "/husky_velocity_controller/odom": "/estimate"}
    chunks = _ros1_chunks(src)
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
    rep = _report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"] == "chunk does not decompress (bz2)"
    assert (entry["first_offset"], entry["bytes"]) == (at, 126979)
    _check_lost(entry, lost, good.metadata["ingest"]["t0_ns"])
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
    good = _ingest(src, "ros1" if kind == "ros1" else "ros2", tmp_path / "good")
    if kind == "ros1":
        bad = tmp_path / "killed.bag"
        bad.write_bytes(raw[:cut])
    else:
        bad = _damaged_copy(src, tmp_path, lambda d: d[:cut])
    flight = _ingest(bad, "ros1" if kind == "ros1" else "ros2", tmp_path / "f")
    _kept_equal(flight, good, {})
    rep = _report(flight)
    (entry,) = rep["dropped"]
    assert entry["kind"].startswith("index or summary unusable (not a readable bag (framing: ")
    assert (entry["bytes"], entry["messages_lost"], entry["from_s"]) == (0, {}, None)
    assert rep["messages_kept"] == {"/imu/data": N_IMU, "/odom": N_IMU // 4}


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
    good = _ingest(bag, "ros1", tmp_path / "good")
    flight = _ingest(bad, "ros1", tmp_path / "f")
    _kept_equal(flight, good, {"/imu/data": {entry17.time}})
    rep = _report(flight)
    (entry,) = rep["dropped"]
    t0 = good.metadata["ingest"]["t0_ns"]
    assert (entry["kind"], entry["count"], entry["messages_lost"]) == (
        "message does not deserialise",
        1,
        {"/imu/data": 1},
    )
    assert entry["from_s"] == entry["to_s"] == _s(entry17.time, t0) == 0.085
    assert rep["messages_kept"] == {"/imu/data": 39, "/odom": 10}
    with pytest.raises(LogError) as err:
        _ingest(bad, "ros1", tmp_path / "s", strict=True)
    assert "\n" not in str(err.value)
    assert str(err.value).startswith(f"{bad}: not a readable bag (")


def test_mcap_zeroed_record_header_inside_a_chunk_without_crc(
    make_bag: BagFactory, tmp_path: Path
) -> None:
    """rosbags' own MCAP writer leaves the chunk CRC zero: a zeroed record header inside the
    chunk is caught by the record walk inside it, which resynchronises on the next record."""
    folder = make_bag("mcap")  # 40 IMU + 10 odometry messages in one chunk
    ((at, _),) = _mcap_chunks(next(folder.glob("*.mcap")))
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
    bad = _damaged_copy(folder, tmp_path, lambda d: d[:cut] + bytes(9) + d[cut + 9 :])
    flight = _ingest(bad, "ros2", tmp_path / "f")
    rep = _report(flight)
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
