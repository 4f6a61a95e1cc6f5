"""The vectorised CDR codec against rosbags' typestore (the oracle)."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest

from impc.io import cdr
from impc.io.schema import FLOAT_COUNT, MsgKind
from impc.io.writer import typestore

FRAMES = [("world", "base_link"), ("", ""), ("abc", "x"), ("base_link", "a_much_longer_child")]


def _msg(kind: MsgKind, t_ns: int, f: np.ndarray, frame: str, child: str) -> Any:
    T = typestore().types
    sec, nsec = divmod(t_ns, 1_000_000_000)
    header = T["std_msgs/msg/Header"](
        stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=frame
    )
    V, P, Q = (T[f"geometry_msgs/msg/{n}"] for n in ("Vector3", "Point", "Quaternion"))

    def quat(i: int) -> Any:
        return Q(x=f[i], y=f[i + 1], z=f[i + 2], w=f[i + 3])

    def pose(i: int) -> Any:
        return T["geometry_msgs/msg/Pose"](
            position=P(x=f[i], y=f[i + 1], z=f[i + 2]), orientation=quat(i + 3)
        )

    def vec(i: int) -> Any:
        return V(x=f[i], y=f[i + 1], z=f[i + 2])

    if kind is MsgKind.IMU:
        return T[kind.value](
            header=header,
            orientation=quat(0),
            orientation_covariance=f[4:13].copy(),
            angular_velocity=vec(13),
            angular_velocity_covariance=f[16:25].copy(),
            linear_acceleration=vec(25),
            linear_acceleration_covariance=f[28:37].copy(),
        )
    if kind is MsgKind.ODOMETRY:
        return T[kind.value](
            header=header,
            child_frame_id=child,
            pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(0), covariance=f[7:43].copy()),
            twist=T["geometry_msgs/msg/TwistWithCovariance"](
                twist=T["geometry_msgs/msg/Twist"](linear=vec(43), angular=vec(46)),
                covariance=f[49:85].copy(),
            ),
        )
    if kind is MsgKind.WRENCH:
        return T[kind.value](
            header=header, wrench=T["geometry_msgs/msg/Wrench"](force=vec(0), torque=vec(3))
        )
    if kind is MsgKind.TF:
        transform = T["geometry_msgs/msg/Transform"](translation=vec(0), rotation=quat(3))
        stamped = T["geometry_msgs/msg/TransformStamped"](
            header=header, child_frame_id=child, transform=transform
        )
        return T[kind.value](transforms=[stamped])
    return T[kind.value](header=header, pose=pose(0))


def _flatten(kind: MsgKind, msg: Any) -> np.ndarray:
    """The float block of a deserialised message, field by field (inverse of _msg)."""

    def v(x: Any) -> list[float]:
        return [x.x, x.y, x.z]

    def q(x: Any) -> list[float]:
        return [x.x, x.y, x.z, x.w]

    if kind is MsgKind.IMU:
        parts = [q(msg.orientation), msg.orientation_covariance, v(msg.angular_velocity),
                 msg.angular_velocity_covariance, v(msg.linear_acceleration),
                 msg.linear_acceleration_covariance]  # fmt: skip
    elif kind is MsgKind.ODOMETRY:
        p, t = msg.pose, msg.twist
        parts = [v(p.pose.position), q(p.pose.orientation), p.covariance, v(t.twist.linear),
                 v(t.twist.angular), t.covariance]  # fmt: skip
    elif kind is MsgKind.WRENCH:
        parts = [v(msg.wrench.force), v(msg.wrench.torque)]
    elif kind is MsgKind.TF:
        tr = msg.transforms[0].transform
        parts = [v(tr.translation), q(tr.rotation)]
    else:
        parts = [v(msg.pose.position), q(msg.pose.orientation)]
    return np.concatenate([np.asarray(x, float) for x in parts])


@pytest.mark.parametrize("kind", list(MsgKind))
@pytest.mark.parametrize(("frame", "child"), FRAMES)
def test_encode_equals_typestore_serialize(kind: MsgKind, frame: str, child: str) -> None:
    rng = np.random.default_rng(1)
    n = 5
    t_ns = np.array([0, 1, 999_999_999, 1_000_000_000, 1_700_000_000_123_456_789], np.int64)
    floats = rng.normal(size=(n, FLOAT_COUNT[kind]))
    child = child if kind in (MsgKind.ODOMETRY, MsgKind.TF) else ""
    ours = cdr.encode(kind, t_ns, floats, frame, child)
    size = ours.dtype.itemsize
    raw = ours.tobytes()
    for i in range(n):
        ref = bytes(
            typestore().serialize_cdr(_msg(kind, int(t_ns[i]), floats[i], frame, child), kind.value)
        )
        assert raw[i * size : (i + 1) * size] == ref


@pytest.mark.parametrize("kind", list(MsgKind))
def test_decode_equals_typestore_deserialize_mixed_frame_lengths(kind: MsgKind) -> None:
    rng = np.random.default_rng(2)
    blobs, stamps = [], []
    for i in range(12):
        frame, child = FRAMES[i % len(FRAMES)]
        f = rng.normal(size=FLOAT_COUNT[kind])
        t = 1_000_000_007 * (i + 1)
        blobs.append(bytes(typestore().serialize_cdr(_msg(kind, t, f, frame, child), kind.value)))
        stamps.append(t)
    t_ns, floats = cdr.decode(kind, b"".join(blobs), np.array([len(b) for b in blobs]))
    assert t_ns.tolist() == stamps
    for i, blob in enumerate(blobs):
        ref: Any = typestore().deserialize_cdr(blob, kind.value)
        assert np.array_equal(floats[i], _flatten(kind, ref))
        header = ref.transforms[0].header if kind is MsgKind.TF else ref.header
        assert header.stamp.sec * 1_000_000_000 + header.stamp.nanosec == t_ns[i]


def test_decode_rejects_bad_layouts() -> None:
    good = cdr.encode(MsgKind.WRENCH, np.array([5]), np.zeros((1, 6)), "world").tobytes()
    with pytest.raises(cdr.CdrLayoutError, match="layout needs"):
        cdr.decode(MsgKind.WRENCH, good + b"\0" * 8, np.array([len(good) + 8]))
    with pytest.raises(cdr.CdrLayoutError, match="little-endian"):
        cdr.decode(MsgKind.WRENCH, b"\0\0" + good[2:], np.array([len(good)]))
    with pytest.raises(cdr.CdrLayoutError, match="shorter"):
        cdr.decode(MsgKind.WRENCH, good[:10], np.array([10]))
    t, f = cdr.decode(MsgKind.IMU, b"", np.zeros(0, np.int64))
    assert t.shape == (0,)
    assert f.shape == (0, 37)
