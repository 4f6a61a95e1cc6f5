"""Damaged but readable ULogs: what is kept, what quality.source_damage reports, strict."""

from __future__ import annotations

import dataclasses
import struct
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from impc.config import validate
from impc.errors import LogError
from impc.ingest.convert import ingest_source
from impc.ingest.sources import QualityConfig, SourceConfig
from impc.ingest.ulog_scan import scan_ulog
from impc.io.flight import FlightLog

LOG = "px4_sitl_mission_groundtruth.ulg"


def _ingest(path: Path, strict: bool = False) -> FlightLog:
    src = validate(
        SourceConfig, {"name": "x", "file": path, "kind": "ulog", "strict": strict}, path
    )
    return ingest_source(src, path, QualityConfig())


def _messages(raw: bytes) -> list[tuple[int, int, int]]:
    """(offset, size, type) of every message of a sound ULog."""
    out, pos = [], 16
    while pos < len(raw):
        size, typ = struct.unpack_from("<HB", raw, pos)
        out.append((pos, size, typ))
        pos += 3 + size
    return out


def _data_of(raw: bytes, name: str) -> tuple[int, list[int]]:
    """Message id of ``name`` (instance 0) and the offsets of its data messages."""
    msgs = _messages(raw)
    ids = [
        struct.unpack_from("<H", raw, p + 4)[0]
        for p, s, t in msgs
        if t == ord("A") and raw[p + 3] == 0 and raw[p + 6 : p + 3 + s] == name.encode()
    ]
    (mid,) = ids
    offs = [
        p for p, _, t in msgs if t == ord("D") and struct.unpack_from("<H", raw, p + 3)[0] == mid
    ]
    return mid, offs


def _series_equal(a: Any, b: Any) -> None:
    for f in dataclasses.fields(a):
        np.testing.assert_array_equal(getattr(a, f.name), getattr(b, f.name))


@pytest.fixture(scope="module")
def sound(samples_dir: Path) -> tuple[bytes, FlightLog]:
    path = samples_dir / LOG
    return path.read_bytes(), _ingest(path)


def test_unregistered_msg_id_in_the_middle(sound: tuple[bytes, FlightLog], tmp_path: Path) -> None:
    raw, good = sound
    scan = scan_ulog(raw)
    assert scan.damage == []  # the sample is sound
    _, imu_offsets = _data_of(raw, "sensor_combined")
    at = imu_offsets[len(imu_offsets) // 2]  # before the middle IMU message
    bad_id = max(scan.registered) + 17
    body = struct.pack("<HQ", bad_id, 123) + bytes(20)
    damaged = raw[:at] + struct.pack("<HB", len(body), ord("D")) + body + raw[at:]
    path = tmp_path / "damaged.ulg"
    path.write_bytes(damaged)

    flight = _ingest(path)
    for fld in ("imu", "ground_truth", "estimate", "control"):  # every sample kept
        ga, fa = getattr(good, fld), getattr(flight, fld)
        assert (ga is None) == (fa is None)
        if ga is not None:
            assert len(fa.t_ns) == len(ga.t_ns)
            _series_equal(fa, ga)
    report = flight.metadata["quality"].pop("source_damage")
    assert flight.metadata["quality"] == good.metadata["quality"]
    assert "source_damage" not in good.metadata["quality"]
    assert report["pieces_dropped"] == 1
    assert report["bytes_dropped"] == 3 + len(body)
    (entry,) = report["dropped"]
    assert entry["kind"] == "unregistered_msg_id"
    assert entry["msg_id"] == bad_id
    assert entry["count"] == 1
    assert entry["first_offset"] == entry["last_offset"] == at
    # The time range is bounded by the data messages around it, and holds the IMU sample
    # that follows it in the file.
    t0 = good.metadata["ingest"]["t0_ns"]
    ts = struct.unpack_from("<Q", raw, at + 5)[0] * 1000  # that IMU message's timestamp
    assert entry["from_s"] <= round((ts - t0) * 1e-9, 6) <= entry["to_s"]
    assert entry["to_s"] - entry["from_s"] < 0.05

    with pytest.raises(LogError) as err:
        _ingest(path, strict=True)
    msg = str(err.value)
    assert "\n" not in msg
    assert msg.startswith(f"{path}: damaged ULog (strict): 1 damaged pieces")
    assert f"unregistered_msg_id at byte {at}" in msg


def test_corrupted_size_drops_exactly_the_bytes_to_the_next_sound_message(
    sound: tuple[bytes, FlightLog], tmp_path: Path
) -> None:
    raw, good = sound
    _, imu_offsets = _data_of(raw, "sensor_combined")
    at = imu_offsets[len(imu_offsets) // 3]
    damaged = bytearray(raw)
    struct.pack_into("<H", damaged, at, 0xFFF0)  # the header now claims 65520 bytes
    path = tmp_path / "size.ulg"
    path.write_bytes(bytes(damaged))
    flight = _ingest(path)
    report = flight.metadata["quality"]["source_damage"]
    (entry,) = report["dropped"]
    assert entry["kind"] == "bad_header"
    assert entry["first_offset"] == at
    lost = [p for p in imu_offsets if at <= p < at + entry["bytes"]]
    assert lost[0] == at
    assert len(flight.imu.t_ns) == len(good.imu.t_ns) - len(lost)
    # What is left of the IMU is the sound samples, unchanged.
    assert np.isin(flight.imu.t_ns, good.imu.t_ns).all()
    # The next sound message after the dropped bytes is a message boundary of the original.
    assert at + entry["bytes"] in {p for p, _, _ in _messages(raw)}


def test_renamed_field(sound: tuple[bytes, FlightLog], tmp_path: Path) -> None:
    """A flipped byte in a format definition: the IMU is refused, a companion dropped."""
    raw, good = sound
    gt = raw.index(b"vehicle_attitude_groundtruth:")
    gt_end = raw.index(b"\x00", gt) if b"\x00" in raw[gt : gt + 2000] else gt + 2000
    q_at = raw.index(b"float[4] q;", gt, gt_end)
    for old, new, ok in (
        (b"float[3] accelerometer_m_s2;", b"float[3] accelerometer_m_q2;", False),
        (raw[gt : q_at + 11], raw[gt:q_at] + b"float[4] r;", True),
    ):
        assert raw.count(old) == 1
        path = tmp_path / "renamed.ulg"
        path.write_bytes(raw.replace(old, new))
        if not ok:
            with pytest.raises(LogError, match="ULog message sensor_combined: fields missing"):
                _ingest(path)
            continue
        flight = _ingest(path)
        assert flight.ground_truth is None
        _series_equal(flight.imu, good.imu)
        report = flight.metadata["quality"]["source_damage"]
        assert report["messages_unusable"] == ["vehicle_attitude_groundtruth"]
        assert report["bytes_dropped"] == 0
        with pytest.raises(LogError, match="vehicle_attitude_groundtruth"):
            _ingest(path, strict=True)


def test_ingest_strict_applies_to_every_source(samples_dir: Path, tmp_path: Path) -> None:
    """``ingest.strict: true`` refuses a damaged source listed without ``strict``; off, the
    same run writes the flight."""
    from impc.stages.ingest import IngestConfig, run
    from impc.stages.sections import Paths

    raw = (samples_dir / LOG).read_bytes()
    (tmp_path / "cut.ulg").write_bytes(raw[: len(raw) - 100])
    (tmp_path / "sources.yaml").write_text(
        "sources:\n  - {name: cut, file: cut.ulg, kind: ulog}\n", encoding="utf-8"
    )
    paths = Paths(sources_file=Path("sources.yaml"), real_dir=Path("real"))
    with pytest.raises(LogError, match="truncated ULog: the last message is cut off"):
        run(IngestConfig(strict=True), paths, tmp_path)
    assert not (tmp_path / "real").exists()
    (flight,) = run(IngestConfig(), paths, tmp_path)
    assert flight == tmp_path / "real" / "cut"
