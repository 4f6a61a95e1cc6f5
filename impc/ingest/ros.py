"""ROS 1 / ROS 2 bag adapter (rosbags ``AnyReader``): Imu, Odometry, Pose, Wrench -> series.

ROS data already follow REP 103 (world ENU, body FLU), so values are copied, not rotated,
with one exception: ``nav_msgs/Odometry`` twists are in the child (body) frame by REP 105,
while the schema keeps linear velocity in the world frame, so ``twist.linear`` is rotated by
the message's own attitude (``odom_twist_frame="child"``, the default; ``"world"`` copies it,
as for logs this project wrote). No TF is applied: an IMU mounted rotated stays rotated, and
the source ``frame_id`` values are recorded in the metadata.

What a message type can fill (source topic -> schema topic in the topic map):

========================  ===================================  =============================
ROS type                  fills                                lacks (zeros, listed in notes)
========================  ===================================  =============================
sensor_msgs/Imu           ``/imu`` (gyro, accel, covariances)  —
sensor_msgs/Imu           ``/estimate``, ``/ground_truth``     position, velocity
nav_msgs/Odometry         ``/estimate``, ``/ground_truth``     —
geometry_msgs/PoseStamped ``/reference``, ``/estimate``,       (state) velocity, rate
                          ``/ground_truth``
geometry_msgs/Wrench-     ``/control``, ``/disturbance``       —
Stamped
========================  ===================================  =============================

ROS 1 bags carry their message definitions; ``default_typestore`` (ROS 1 Noetic / ROS 2
Humble) covers ROS 2 bags that do not.
"""

from __future__ import annotations

from array import array
from pathlib import Path
from typing import Any, Literal

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore

from impc.arrays import F64, I64
from impc.errors import LogError
from impc.ingest.bag_check import DamagedBagError, check_bag
from impc.ingest.bag_repair import can_salvage, salvaged
from impc.ingest.bag_salvage import undecodable_report
from impc.ingest.record import Series, SourceRecord, check_finite
from impc.io import schema
from impc.io.flight import ImuSeries, PoseSeries, StateSeries, WrenchSeries

_IMU = schema.MSG_IMU
_ODOM = schema.MSG_ODOMETRY
_POSE = schema.MSG_POSE_STAMPED
_WRENCH = schema.MSG_WRENCH_STAMPED
#: Which FlightLog fields each ROS message type can fill.
ROS_TYPE_FIELDS: dict[str, tuple[str, ...]] = {
    _IMU: ("imu", "estimate", "ground_truth"),
    _ODOM: ("estimate", "ground_truth"),
    _POSE: ("reference", "estimate", "ground_truth"),
    _WRENCH: ("control", "disturbance"),
}
StampSource = Literal["header", "receive"]
TwistFrame = Literal["child", "world"]


def _xyz(v: Any) -> list[float]:
    return [v.x, v.y, v.z]


def _wxyz(q: Any) -> list[float]:
    return [q.w, q.x, q.y, q.z]


def _rotate(q_wxyz: F64, v: F64) -> F64:
    """Rotate body vectors by unit quaternions: (n, 4), (n, 3) -> (n, 3) world."""
    q = q_wxyz / np.linalg.norm(q_wxyz, axis=-1, keepdims=True)
    w, u = q[:, :1], q[:, 1:]
    t = 2.0 * np.cross(u, v)
    out: F64 = v + w * t + np.cross(u, t)
    return out


class _Collected:
    """Per-topic samples, filled message by message into flat typed arrays (8 bytes a value:
    a list of Python floats costs about 5 times that, 1.2 GB per hour of 200 Hz IMU)."""

    def __init__(self) -> None:
        self.t = array("q")
        self.rows = array("d")  # row after row, each of the message type's width
        self.frame_ids: set[str] = set()
        self.orientation_missing = False
        self.cov: list[float] | None = None
        self.cov_varies = False


def _row(msg: Any, msgtype: str, fld: str, col: _Collected) -> list[float]:
    if msgtype == _IMU:
        cov = [*msg.angular_velocity_covariance, *msg.linear_acceleration_covariance]
        if col.cov is None:
            col.cov = [float(c) for c in cov]
        elif not col.cov_varies and any(a != b for a, b in zip(col.cov, cov, strict=True)):
            col.cov_varies = True
        if fld != "imu" and msg.orientation_covariance[0] == -1.0:
            col.orientation_missing = True
        return [
            *_wxyz(msg.orientation),
            *_xyz(msg.angular_velocity),
            *_xyz(msg.linear_acceleration),
        ]
    if msgtype == _ODOM:
        p, tw = msg.pose.pose, msg.twist.twist
        return [*_xyz(p.position), *_wxyz(p.orientation), *_xyz(tw.linear), *_xyz(tw.angular)]
    if msgtype == _POSE:
        return [*_xyz(msg.pose.position), *_wxyz(msg.pose.orientation)]
    return [*_xyz(msg.wrench.force), *_xyz(msg.wrench.torque)]


def _series(
    msgtype: str, fld: str, t: I64, a: F64, col: _Collected, twist: TwistFrame
) -> tuple[Series, list[str]]:
    """Columns ``a`` (n, k) of one topic -> the series for ``fld`` and its lacking fields."""
    n = len(t)
    zero3 = np.zeros((n, 3))  # not provided: zeros (the writer takes finite values only)
    if msgtype == _WRENCH:
        return WrenchSeries(t_ns=t, force_n=a[:, 0:3], torque_nm=a[:, 3:6]), []
    if msgtype == _IMU and fld == "imu":
        cov = np.asarray(col.cov, dtype=np.float64)
        return ImuSeries(
            t_ns=t,
            gyro_rad_s=a[:, 4:7],
            accel_m_s2=a[:, 7:10],
            gyro_cov=cov[:9].reshape(3, 3),
            accel_cov=cov[9:].reshape(3, 3),
        ), []
    if msgtype == _IMU:
        return StateSeries(t, zero3, a[:, 0:4], zero3.copy(), a[:, 4:7]), [
            "position_m",
            "velocity_m_s",
        ]
    if msgtype == _POSE and fld == "reference":
        return PoseSeries(t_ns=t, position_m=a[:, 0:3], quat_wxyz=a[:, 3:7]), []
    if msgtype == _POSE:
        return StateSeries(t, a[:, 0:3], a[:, 3:7], zero3, zero3.copy()), [
            "velocity_m_s",
            "omega_rad_s",
        ]
    q = a[:, 3:7]
    vel = _rotate(q, a[:, 7:10]) if twist == "child" else a[:, 7:10]
    return StateSeries(t, a[:, 0:3], q, vel, a[:, 10:13]), []


def read_ros(
    path: Path,
    topic_fields: dict[str, str] | None,
    stamp: StampSource = "header",
    odom_twist_frame: TwistFrame = "child",
    strict: bool = False,
) -> SourceRecord:
    """Read a ROS 1 ``.bag`` or a ROS 2 bag (``.db3``, ``.mcap``, folder) into a record.

    A ROS 1 or MCAP bag that fails the framing check, or that rosbags cannot read, is
    salvaged unless ``strict`` (:mod:`impc.ingest.bag_salvage`): the records that validate
    are read and what was dropped goes to ``rec.damage`` (and ``rec.damage_kept``). A message
    whose framing validates but whose payload rosbags cannot deserialise is dropped and
    listed the same way (any bag kind), unless ``strict``.

    Args:
        path: The bag file or rosbag2 folder.
        topic_fields: Source topic -> FlightLog field. ``None``: the bag's only
            ``sensor_msgs/Imu`` topic -> ``imu``.
        stamp: Sample time from ``header.stamp`` or the bag's receive time (ns).
        odom_twist_frame: Frame of Odometry ``twist.linear`` in the source (see module doc).
        strict: Refuse a damaged bag instead of keeping what validates.

    Returns:
        The record, series in the bag's message order.

    Raises:
        LogError: Unreadable bag (or damaged and ``strict``), missing or unsupported topic,
            no IMU (also after salvage), zero header stamps, non-finite samples.
    """
    args = (topic_fields, stamp, odom_twist_frame, strict)
    try:
        check_bag(path)
        return _read_bag(path, path, *args)
    except DamagedBagError as exc:
        if strict or not can_salvage(path):
            raise
        first, framing = exc, "framing:" in str(exc)
    with salvaged(path) as (fixed, found):
        if not found.regions and not framing:
            raise first  # nothing the walk could drop: the damage is elsewhere
        if not found.regions:  # e.g. an index or summary that is missing or points nowhere
            why = str(first).removeprefix(f"{first.path}: ")
            found.drop(0, 0, f"index or summary unusable ({why})", True)
        try:
            rec = _read_bag(fixed, path, *args)
        except LogError as err:
            why = str(err).removeprefix(f"{path}: ")
            raise LogError(
                f"damaged bag: {len(found.regions)} regions dropped, first: "
                f"{found.regions[0].kind} at byte {found.regions[0].start}; "
                f"what is left cannot be used: {why}",
                path,
            ) from None
    kept = found.kept_counts()
    for d in rec.damage:  # messages the walk kept but rosbags could not deserialise
        for topic, n in d["messages_lost"].items():
            kept[topic] -= n
    rec.damage = found.report() + rec.damage
    rec.damage_kept = kept
    return rec


def _read_bag(
    bag: Path,
    path: Path,
    topic_fields: dict[str, str] | None,
    stamp: StampSource,
    twist: TwistFrame,
    strict: bool,
) -> SourceRecord:
    """Read ``bag`` with rosbags; errors name ``path`` (the source, when ``bag`` is repaired)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    try:
        with AnyReader([bag], default_typestore=store) as reader:
            return _read_open(reader, path, topic_fields, stamp, twist, strict)
    except LogError:
        raise
    except Exception as exc:  # third-party reader and deserialiser over untrusted bytes
        msg = f"not a readable bag ({type(exc).__name__}: {exc})"
        raise DamagedBagError(msg, path) from None


def _read_open(
    reader: AnyReader,
    path: Path,
    topic_fields: dict[str, str] | None,
    stamp: StampSource,
    twist: TwistFrame,
    strict: bool,
) -> SourceRecord:
    conns = {c.topic: c for c in reader.connections}
    if topic_fields is None:
        imus = sorted(t for t, c in conns.items() if c.msgtype == _IMU)
        if len(imus) != 1:
            raise LogError(f"need a topic map: {len(imus)} sensor_msgs/Imu topics {imus}", path)
        topic_fields = {imus[0]: "imu"}
    if absent := sorted(set(topic_fields) - set(conns)):
        raise LogError(f"topic map names topics not in the bag: {absent}", path)
    for topic, fld in topic_fields.items():
        mt = conns[topic].msgtype
        if fld not in ROS_TYPE_FIELDS.get(mt, ()):
            raise LogError(f"topic {topic} ({mt}) cannot fill {fld}", path)
    if "imu" not in topic_fields.values():
        raise LogError("no IMU topic in the topic map", path)
    cols = {t: _Collected() for t in topic_fields}
    wanted = [c for c in reader.connections if c.topic in topic_fields]
    bad: dict[str, list[tuple[int, int]]] = {}  # topic -> (receive time, bytes) undecodable
    for conn, recv_ns, raw in reader.messages(connections=wanted):
        try:
            msg: Any = reader.deserialize(raw, conn.msgtype)
        except Exception:  # rosbags' deserialiser over a damaged payload
            if strict:
                raise
            bad.setdefault(conn.topic, []).append((recv_ns, len(raw)))
            continue
        col = cols[conn.topic]
        st = msg.header.stamp
        col.t.append(st.sec * 1_000_000_000 + st.nanosec if stamp == "header" else recv_ns)
        col.frame_ids.add(msg.header.frame_id)
        col.rows.extend(_row(msg, conn.msgtype, topic_fields[conn.topic], col))
    rec = SourceRecord(series={}, source_topics={}, notes={"frames": "ROS REP 103, copied"})
    if bad:
        rec.damage = undecodable_report(bad)
        rec.damage_kept = {t: len(c.t) for t, c in sorted(cols.items())}
    missing: dict[str, list[str]] = {}
    for topic, fld in topic_fields.items():
        col, mt = cols[topic], conns[topic].msgtype
        if not col.t:
            raise LogError(f"topic {topic} has no messages", path)
        if col.orientation_missing:
            raise LogError(f"topic {topic} has no orientation (covariance[0] = -1)", path)
        t = np.frombuffer(col.t, dtype=np.int64).copy()
        if stamp == "header" and not t.all():
            raise LogError(f"topic {topic} has zero header stamps; use stamp: receive", path)
        a = np.frombuffer(col.rows, dtype=np.float64).reshape(len(t), -1).copy()
        del col.rows
        used = a[:, 4:10] if (mt == _IMU and fld == "imu") else a
        check_finite(used, f"topic {topic}", path)
        if fld in rec.series:
            raise LogError(f"two topics map to {fld}: {rec.source_topics[fld][0]}, {topic}", path)
        rec.series[fld], lacks = _series(mt, fld, t, a, col, twist)
        rec.source_topics[fld] = [topic]
        if lacks:
            missing[topic] = lacks
        rec.notes.setdefault("source_frame_ids", {})[topic] = sorted(col.frame_ids)
        if col.cov_varies:
            rec.notes.setdefault("covariance_varies", []).append(topic)
    if missing:
        rec.notes["missing_fields"] = missing
    rec.notes["time_source"] = f"{stamp} stamps"
    if any(conns[t].msgtype == _ODOM for t in topic_fields):
        rec.notes["odometry_twist_frame"] = twist
    return rec


__all__ = ["ROS_TYPE_FIELDS", "StampSource", "TwistFrame", "read_ros"]
