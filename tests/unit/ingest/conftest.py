"""Factories for tiny synthetic bags (ROS 1, ROS 2 sqlite3, ROS 2 MCAP) written with rosbags."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Writer1
from rosbags.rosbag2 import StoragePlugin
from rosbags.rosbag2 import Writer as Writer2
from rosbags.typesys import Stores, get_typestore

from impc.io import schema

T0_NS = 1_700_000_000_000_000_000  # epoch-like header stamps
N = 40


def imu_values(n: int = N) -> dict[str, Any]:
    """Deterministic IMU samples: t (n,), gyro (n, 3), accel (n, 3), 5 ms apart."""
    rng = np.random.default_rng(7)
    return {
        "t": T0_NS + np.arange(n, dtype=np.int64) * 5_000_000,
        "gyro": rng.normal(0.0, 0.1, (n, 3)),
        "accel": rng.normal(0.0, 0.2, (n, 3)) + np.array([0.0, 0.0, 9.81]),
    }


def odom_values(n: int = N // 4) -> dict[str, Any]:
    """Odometry samples at 50 Hz: yaw 90° so a body-frame twist (1, 0, 0) is world (0, 1, 0)."""
    s = float(np.sqrt(0.5))
    return {
        "t": T0_NS + np.arange(n, dtype=np.int64) * 20_000_000 + 1_000,
        "pos": np.column_stack((np.arange(n) * 0.1, np.zeros(n), np.ones(n))),
        "quat": np.tile([s, 0.0, 0.0, s], (n, 1)),
        "twist": np.tile([1.0, 0.0, 0.0], (n, 1)),
        "omega": np.tile([0.0, 0.0, 0.3], (n, 1)),
    }


def _header(ts: Any, i: int, t_ns: int, frame_id: str) -> Any:
    T = ts.types
    stamp = T["builtin_interfaces/msg/Time"](sec=t_ns // 10**9, nanosec=t_ns % 10**9)
    H = T["std_msgs/msg/Header"]
    extra = {"seq": i} if "seq" in H.__dataclass_fields__ else {}  # ROS 1 only
    return H(stamp=stamp, frame_id=frame_id, **extra)


def _imu_msg(ts: Any, i: int, v: dict[str, Any], nan_at: int | None) -> Any:
    T = ts.types
    g = v["gyro"][i].copy()
    if nan_at == i:
        g[1] = np.nan
    V3 = T["geometry_msgs/msg/Vector3"]
    cov = np.diag([1e-4, 2e-4, 3e-4]).ravel()
    return T[schema.MSG_IMU](
        header=_header(ts, i, int(v["t"][i]), "imu_link"),
        orientation=T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=np.zeros(9),
        angular_velocity=V3(x=g[0], y=g[1], z=g[2]),
        angular_velocity_covariance=cov,
        linear_acceleration=V3(x=v["accel"][i][0], y=v["accel"][i][1], z=v["accel"][i][2]),
        linear_acceleration_covariance=2 * cov,
    )


def _odom_msg(ts: Any, i: int, v: dict[str, Any]) -> Any:
    T = ts.types
    P, Q, V3 = (
        T["geometry_msgs/msg/Point"],
        T["geometry_msgs/msg/Quaternion"],
        T["geometry_msgs/msg/Vector3"],
    )
    q = v["quat"][i]
    pose = T["geometry_msgs/msg/Pose"](
        position=P(*v["pos"][i]), orientation=Q(x=q[1], y=q[2], z=q[3], w=q[0])
    )
    twist = T["geometry_msgs/msg/Twist"](linear=V3(*v["twist"][i]), angular=V3(*v["omega"][i]))
    return T[schema.MSG_ODOMETRY](
        header=_header(ts, i, int(v["t"][i]), "odom"),
        child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose, covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)),
    )


def _rechunk(mcap_file: Path, chunk_bytes: int) -> None:
    """Rewrite an MCAP file with chunks of about ``chunk_bytes`` (same records otherwise)."""
    from mcap.reader import make_reader
    from mcap.writer import CompressionType, Writer

    with mcap_file.open("rb") as fh:
        reader = make_reader(fh)
        summary = reader.get_summary()
        assert summary is not None
        items = list(reader.iter_messages(log_time_order=False))
    with mcap_file.open("wb") as fh:
        w = Writer(fh, chunk_size=chunk_bytes, compression=CompressionType.NONE)
        w.start(profile="ros2", library="test")
        sids = {
            s.id: w.register_schema(s.name, s.encoding, s.data) for s in summary.schemas.values()
        }
        cids = {
            c.id: w.register_channel(c.topic, c.message_encoding, sids[c.schema_id], c.metadata)
            for c in summary.channels.values()
        }
        for _, channel, m in items:
            w.add_message(cids[channel.id], m.log_time, m.data, m.publish_time, m.sequence)
        w.finish()


BagFactory = Callable[..., Path]


@pytest.fixture
def make_bag(tmp_path: Path) -> BagFactory:
    """``make_bag(kind, imu_topic="/imu/data", odom=True, nan_at=None, imu=True, n=N,
    chunk_bytes=None, bz2=False) -> path``.

    ``kind``: ``ros1`` (.bag), ``sqlite3`` or ``mcap`` (rosbag2 folders). ``n`` IMU samples
    (200 Hz) and ``n // 4`` odometry samples (50 Hz). ``chunk_bytes``: chunks of about that
    many uncompressed bytes (ROS 1: the writer's threshold; MCAP: the file rewritten by
    ``mcap``'s writer, uncompressed, with CRCs); ``bz2``: ROS 1 chunks bz2-compressed.
    """

    def make(
        kind: str,
        imu_topic: str = "/imu/data",
        odom: bool = True,
        nan_at: int | None = None,
        imu: bool = True,
        n: int = N,
        chunk_bytes: int | None = None,
        bz2: bool = False,
    ) -> Path:
        iv, ov = imu_values(n), odom_values(n // 4)
        if kind == "ros1":
            ts = get_typestore(Stores.ROS1_NOETIC)
            path = tmp_path / "synthetic.bag"
            writer: Any = Writer1(path)
            if chunk_bytes is not None:
                writer.chunk_threshold = chunk_bytes
            if bz2:
                writer.set_compression(Writer1.CompressionFormat.BZ2)
            ser = ts.serialize_ros1
        else:
            ts = get_typestore(Stores.ROS2_HUMBLE)
            path = tmp_path / f"synthetic_{kind}"
            plugin = StoragePlugin.MCAP if kind == "mcap" else StoragePlugin.SQLITE3
            writer = Writer2(path, version=8, storage_plugin=plugin)
            ser = ts.serialize_cdr
        with writer:
            msgs: list[tuple[int, Any, Any]] = []
            if imu:
                c = writer.add_connection(imu_topic, schema.MSG_IMU, typestore=ts)
                msgs += [(int(iv["t"][i]), c, _imu_msg(ts, i, iv, nan_at)) for i in range(n)]
            else:  # an Imu-less bag: only a wrench topic
                c = writer.add_connection("/wrench", schema.MSG_WRENCH_STAMPED, typestore=ts)
            if odom:
                c = writer.add_connection("/odom", schema.MSG_ODOMETRY, typestore=ts)
                msgs += [(int(ov["t"][i]), c, _odom_msg(ts, i, ov)) for i in range(len(ov["t"]))]
            for t, conn, msg in sorted(msgs, key=lambda m: m[0]):
                writer.write(conn, t, ser(msg, conn.msgtype))
        if kind == "mcap" and chunk_bytes is not None:
            _rechunk(next(path.glob("*.mcap")), chunk_bytes)
        return path

    return make
