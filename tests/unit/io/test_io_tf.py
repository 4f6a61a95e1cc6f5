"""``/tf``: the estimate and the ground truth as transforms; version-1 logs still read."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from impc.io import read_flight_data, write_flight
from impc.io import writer as writer_module
from impc.io.flight import FlightLog
from impc.io.schema import (
    FRAME_BODY,
    FRAME_BODY_GROUND_TRUTH,
    FRAME_WORLD,
    MSG_TF,
    TOPIC_TF,
)
from impc.io.writer import typestore


def _tf_messages(folder: Path) -> list[tuple[int, Any]]:
    with AnyReader([folder], default_typestore=typestore()) as reader:
        conns = [c for c in reader.connections if c.topic == TOPIC_TF]
        assert [c.msgtype for c in conns] == [MSG_TF]
        return [(t, reader.deserialize(raw, MSG_TF)) for _, t, raw in reader.messages(conns)]


def test_tf_carries_estimate_and_ground_truth(tmp_path: Path, make_flight: Any) -> None:
    flight: FlightLog = make_flight(n_imu=40)
    write_flight(tmp_path / "f", flight)
    msgs = _tf_messages(tmp_path / "f")
    est, gt = flight.estimate, flight.ground_truth
    assert est is not None
    assert gt is not None
    assert len(msgs) == len(est.t_ns) + len(gt.t_ns)  # 10 + 40
    by_child: dict[str, list[tuple[int, Any]]] = {}
    for t, msg in msgs:
        assert len(msg.transforms) == 1
        tr = msg.transforms[0]
        assert tr.header.frame_id == FRAME_WORLD
        assert tr.header.stamp.sec * 1_000_000_000 + tr.header.stamp.nanosec == t
        by_child.setdefault(tr.child_frame_id, []).append((t, tr.transform))
    assert set(by_child) == {FRAME_BODY, FRAME_BODY_GROUND_TRUTH}
    for child, series in ((FRAME_BODY, est), (FRAME_BODY_GROUND_TRUTH, gt)):
        got = by_child[child]
        assert [t for t, _ in got] == series.t_ns.tolist()
        pos = np.array([[x.translation.x, x.translation.y, x.translation.z] for _, x in got])
        quat = np.array([[x.rotation.w, x.rotation.x, x.rotation.y, x.rotation.z] for _, x in got])
        np.testing.assert_array_equal(pos, series.position_m)
        np.testing.assert_array_equal(quat, series.quat_wxyz)


def test_no_odometry_no_tf(tmp_path: Path, make_flight: Any) -> None:
    flight: FlightLog = make_flight(n_imu=20)
    flight.estimate = None
    write_flight(tmp_path / "only_truth", flight)
    children = {m.transforms[0].child_frame_id for _, m in _tf_messages(tmp_path / "only_truth")}
    assert children == {FRAME_BODY_GROUND_TRUTH}
    flight.ground_truth = None
    write_flight(tmp_path / "none", flight)
    with AnyReader([tmp_path / "none"], default_typestore=typestore()) as reader:
        assert TOPIC_TF not in {c.topic for c in reader.connections}


def test_version_1_logs_still_read(
    tmp_path: Path, make_flight: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A log as the version-1 writer wrote it (no /tf) reads exactly as a version-2 one."""
    flight: FlightLog = make_flight(n_imu=40)
    write_flight(tmp_path / "v2", flight)
    monkeypatch.setattr(writer_module, "SCHEMA_VERSION", 1)
    monkeypatch.setattr(writer_module, "TF_SOURCES", ())
    write_flight(tmp_path / "v1", flight)
    v1, v2 = read_flight_data(tmp_path / "v1"), read_flight_data(tmp_path / "v2")
    assert (v1.metadata.schema_version, v2.metadata.schema_version) == (1, 2)
    with AnyReader([tmp_path / "v1"], default_typestore=typestore()) as reader:
        assert TOPIC_TF not in {c.topic for c in reader.connections}
    assert v1.topics.keys() == v2.topics.keys()
    for topic, frame in v2.topics.items():
        assert v1.topics[topic].equals(frame), topic
