"""Write a synthetic flight, read it with our reader, rosbags AnyReader and mcap_ros2."""

from __future__ import annotations

import hashlib
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from impc.io import (
    read_flight,
    read_flight_data,
    read_flights,
    read_metadata,
    read_topics,
    write_flight,
)
from impc.io.flight import FlightLog
from impc.io.schema import (
    CUSTOM_DATA_KEY,
    FRAME_BODY,
    FRAME_WORLD,
    MCAP_FILE_NAME,
    MCAP_METADATA_NAME,
    MSG_TF,
    ROSBAG2_METADATA_FILE,
    ROSBAG2_METADATA_VERSION,
    SCHEMA_VERSION,
    TOPIC_IMU,
    TOPIC_SPECS,
    TOPIC_TF,
    TOPICS,
)
from impc.io.writer import typestore


@pytest.fixture
def written(tmp_path: Path, make_flight: Any) -> tuple[Path, FlightLog]:
    flight = make_flight()
    out = tmp_path / "flight_000"
    write_flight(out, flight)
    return out, flight


def _series_equal(a: Any, b: Any) -> None:
    assert type(a) is type(b)
    for name in a.__dataclass_fields__:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype, name
        assert np.array_equal(x, y), name


def test_layout_is_rosbag2_folder_with_one_zstd_chunked_mcap(
    written: tuple[Path, FlightLog],
) -> None:
    out, _ = written
    assert sorted(p.name for p in out.iterdir()) == [MCAP_FILE_NAME, ROSBAG2_METADATA_FILE]
    info = yaml.safe_load((out / ROSBAG2_METADATA_FILE).read_text())["rosbag2_bagfile_information"]
    assert info["version"] == ROSBAG2_METADATA_VERSION
    assert info["storage_identifier"] == "mcap"
    assert info["relative_file_paths"] == [MCAP_FILE_NAME]
    with (out / MCAP_FILE_NAME).open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    assert summary.chunk_indexes
    assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
    assert len(list(out.parent.iterdir())) == 1  # no temp siblings left


def test_round_trip_is_exact(written: tuple[Path, FlightLog]) -> None:
    out, flight = written
    for path in (out, out / MCAP_FILE_NAME):
        back = read_flight(path, require=[t.topic for t in TOPICS])
        for spec in TOPICS:
            _series_equal(getattr(flight, spec.field), getattr(back, spec.field))
        assert back.metadata == {**flight.metadata, "schema_version": SCHEMA_VERSION}


def test_read_topics_frames_have_unit_named_columns(written: tuple[Path, FlightLog]) -> None:
    out, flight = written
    frames = read_topics(out)
    assert set(frames) == {s.topic for s in TOPICS}
    for spec in TOPICS:
        df = frames[spec.topic]
        assert df.columns == list(spec.column_names)
        assert df.schema["t_ns"] == pl.Int64
        assert all(df.schema[c.name] == pl.Float64 for c in spec.columns)
    imu = frames[TOPIC_IMU]
    assert np.array_equal(imu["gyro_y_rad_s"].to_numpy(), flight.imu.gyro_rad_s[:, 1])
    gt = frames["/ground_truth"]
    assert flight.ground_truth is not None
    assert np.array_equal(gt["qw"].to_numpy(), flight.ground_truth.quat_wxyz[:, 0])
    assert np.array_equal(gt["vz_m_s"].to_numpy(), flight.ground_truth.velocity_m_s[:, 2])
    data = read_flight_data(out)
    assert data.metadata.schema_version == SCHEMA_VERSION
    assert data.metadata == read_metadata(out)


def test_optional_topics_may_be_absent(tmp_path: Path, make_flight: Any) -> None:
    flight = make_flight()
    flight.control = flight.estimate = flight.reference = flight.disturbance = None
    write_flight(tmp_path / "f", flight)
    back = read_flight(tmp_path / "f")
    assert back.control is None
    assert back.reference is None
    assert back.ground_truth is not None
    assert set(read_topics(tmp_path / "f")) == {TOPIC_IMU, "/ground_truth"}


def _check_ros_message(flight: FlightLog, topic: str, i: int, msg: Any) -> None:
    def v(x: Any) -> list[float]:
        return [x.x, x.y, x.z]

    def q(x: Any) -> list[float]:
        return [x.w, x.x, x.y, x.z]

    spec = TOPIC_SPECS[topic]
    series = getattr(flight, spec.field)
    stamp = msg.header.stamp
    assert stamp.sec * 1_000_000_000 + stamp.nanosec == series.t_ns[i]
    assert msg.header.frame_id == spec.frame_id
    if topic == "/imu":
        assert v(msg.angular_velocity) == series.gyro_rad_s[i].tolist()
        assert v(msg.linear_acceleration) == series.accel_m_s2[i].tolist()
        assert list(msg.angular_velocity_covariance) == series.gyro_cov.ravel().tolist()
        assert list(msg.linear_acceleration_covariance) == series.accel_cov.ravel().tolist()
        assert msg.orientation_covariance[0] == -1.0
        assert q(msg.orientation) == [1.0, 0.0, 0.0, 0.0]
    elif spec.msgtype == "nav_msgs/msg/Odometry":
        assert msg.child_frame_id == FRAME_BODY
        assert spec.frame_id == FRAME_WORLD
        assert v(msg.pose.pose.position) == series.position_m[i].tolist()
        assert q(msg.pose.pose.orientation) == series.quat_wxyz[i].tolist()
        assert v(msg.twist.twist.linear) == series.velocity_m_s[i].tolist()
        assert v(msg.twist.twist.angular) == series.omega_rad_s[i].tolist()
    elif spec.msgtype == "geometry_msgs/msg/WrenchStamped":
        assert v(msg.wrench.force) == series.force_n[i].tolist()
        assert v(msg.wrench.torque) == series.torque_nm[i].tolist()
    else:
        assert v(msg.pose.position) == series.position_m[i].tolist()
        assert q(msg.pose.orientation) == series.quat_wxyz[i].tolist()


def test_rosbags_anyreader_reads_every_message_exactly(written: tuple[Path, FlightLog]) -> None:
    out, flight = written
    seen: dict[str, int] = {}
    with AnyReader([out], default_typestore=typestore()) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == {
            **{s.topic: s.msgtype for s in TOPICS},
            TOPIC_TF: MSG_TF,
        }
        last = -1
        for conn, t_log, raw in reader.messages():
            if conn.topic == TOPIC_TF:
                continue  # derived from /estimate and /ground_truth: test_io_tf.py
            msg = reader.deserialize(raw, conn.msgtype)
            i = seen.get(conn.topic, 0)
            _check_ros_message(flight, conn.topic, i, msg)
            assert t_log == getattr(flight, TOPIC_SPECS[conn.topic].field).t_ns[i] >= last
            last = t_log
            seen[conn.topic] = i + 1
    assert seen == {s.topic: len(getattr(flight, s.field).t_ns) for s in TOPICS}


def test_mcap_ros2_decoder_reads_every_message_exactly(written: tuple[Path, FlightLog]) -> None:
    out, flight = written
    seen: dict[str, int] = {}
    with (out / MCAP_FILE_NAME).open("rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        for _, channel, message, msg in reader.iter_decoded_messages(log_time_order=False):
            if channel.topic == TOPIC_TF:
                continue
            i = seen.get(channel.topic, 0)
            _check_ros_message(flight, channel.topic, i, msg)
            assert message.log_time == message.publish_time
            seen[channel.topic] = i + 1
    assert seen == {s.topic: len(getattr(flight, s.field).t_ns) for s in TOPICS}


def test_metadata_is_in_custom_data_and_mcap_record(written: tuple[Path, FlightLog]) -> None:
    out, flight = written
    info = yaml.safe_load((out / ROSBAG2_METADATA_FILE).read_text())["rosbag2_bagfile_information"]
    text = info["custom_data"][CUSTOM_DATA_KEY]
    with (out / MCAP_FILE_NAME).open("rb") as f:
        records = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert records[MCAP_METADATA_NAME] == {CUSTOM_DATA_KEY: text}
    assert "rosbag2" in records  # rosbag2's own serialized_metadata record
    assert yaml.safe_load(text) == {**flight.metadata, "schema_version": SCHEMA_VERSION}


def _digests(folder: Path) -> dict[str, str]:
    return {p.name: hashlib.sha256(p.read_bytes()).hexdigest() for p in sorted(folder.iterdir())}


def test_writing_twice_gives_identical_bytes(tmp_path: Path, make_flight: Any) -> None:
    write_flight(tmp_path / "a", make_flight())
    write_flight(tmp_path / "b", make_flight())
    write_flight(tmp_path / "a", make_flight())  # overwrite in place
    assert _digests(tmp_path / "a") == _digests(tmp_path / "b")


def test_read_flights_sorted_and_skips_hidden(tmp_path: Path, make_flight: Any) -> None:
    for name, seed in (("f10", 2), ("f02", 1), ("f01", 0)):
        write_flight(tmp_path / name, make_flight(n_imu=8, seed=seed))
    (tmp_path / ".f00.tmp-1").mkdir()
    (tmp_path / "notes").mkdir()
    flights = read_flights(tmp_path)
    assert [f.metadata["seed"] for f in flights] == [0, 1, 2]
