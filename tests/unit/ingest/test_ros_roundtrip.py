"""Synthetic ROS 1 / ROS 2 (sqlite3, MCAP) bags round-trip through ingest exactly."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from impc.io.reader import read_flight
from impc.stages.ingest import ingest_file

from .conftest import BagFactory, imu_values, odom_values

TOPICS = {"/imu/data": "/imu", "/odom": "/estimate"}


@pytest.mark.parametrize(
    ("kind", "cli_kind"), [("ros1", "ros1"), ("sqlite3", "ros2"), ("mcap", "ros2")]
)
def test_bag_round_trip_is_exact(
    make_bag: BagFactory, tmp_path: Path, kind: str, cli_kind: str
) -> None:
    src = make_bag(kind)
    out = tmp_path / "flight"
    ingest_file(src, cli_kind, out, TOPICS)
    flight = read_flight(out)
    iv, ov = imu_values(), odom_values()
    np.testing.assert_array_equal(flight.imu.t_ns, iv["t"])
    np.testing.assert_array_equal(flight.imu.gyro_rad_s, iv["gyro"])
    np.testing.assert_array_equal(flight.imu.accel_m_s2, iv["accel"])
    np.testing.assert_array_equal(flight.imu.gyro_cov, np.diag([1e-4, 2e-4, 3e-4]))
    np.testing.assert_array_equal(flight.imu.accel_cov, np.diag([2e-4, 4e-4, 6e-4]))
    est = flight.estimate
    assert est is not None
    np.testing.assert_array_equal(est.t_ns, ov["t"])
    np.testing.assert_array_equal(est.position_m, ov["pos"])
    np.testing.assert_array_equal(est.quat_wxyz, ov["quat"])
    np.testing.assert_array_equal(est.omega_rad_s, ov["omega"])
    # REP 105: twist (1, 0, 0) in the body, body yawed +90°, so world velocity is +y.
    np.testing.assert_allclose(est.velocity_m_s, np.tile([0.0, 1.0, 0.0], (10, 1)), atol=1e-15)
    meta = flight.metadata
    assert meta["source"]["kind"] == cli_kind
    assert meta["has_ground_truth"] is False
    assert "/ground_truth" in meta["topics_missing"]
    assert meta["ingest"]["topic_map"] == TOPICS
    assert meta["quality"]["/imu"]["rate_hz"] == pytest.approx(200.0)
    assert meta["quality"]["/imu"]["gaps"]["count"] == 0


def test_default_map_takes_the_only_imu_topic(make_bag: BagFactory, tmp_path: Path) -> None:
    ingest_file(make_bag("ros1"), "ros1", tmp_path / "f")
    flight = read_flight(tmp_path / "f")
    assert len(flight.imu.t_ns) == 40
    assert flight.estimate is None
    assert flight.metadata["ingest"]["topic_map"] == {"/imu/data": "/imu"}


def test_reingest_is_byte_identical(make_bag: BagFactory, tmp_path: Path) -> None:
    src = make_bag("mcap")
    ingest_file(src, "ros2", tmp_path / "a" / "f", TOPICS)
    ingest_file(src, "ros2", tmp_path / "b" / "f", TOPICS)
    for name in ("metadata.yaml", "flight.mcap"):
        assert (tmp_path / "a" / "f" / name).read_bytes() == (
            tmp_path / "b" / "f" / name
        ).read_bytes()
