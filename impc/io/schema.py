"""The flight-log schema, defined once: topics, message types, frames, rates, columns.

Nothing else in the code base spells a topic name, a ROS message type or a column name;
they import the constants below (DESIGN §3).

A flight is a rosbag2 folder holding ``metadata.yaml`` and one MCAP file
(:data:`MCAP_FILE_NAME`), ROS 2 profile, CDR encoding, zstd-compressed chunks.

Message contents (frames per DESIGN §2: world W is ENU, body B is FLU):

* ``/imu`` (``sensor_msgs/msg/Imu``, frame ``base_link``): raw gyro (rad/s) and accelerometer
  specific force (m/s²) in B, their 3x3 covariances (rad²/s², m²/s⁴) row-major. The IMU gives
  no orientation: ``orientation`` is the identity and ``orientation_covariance[0] = -1``
  (the ``sensor_msgs/Imu`` convention for "not provided").
* ``/estimate``, ``/ground_truth`` (``nav_msgs/msg/Odometry``, frame ``world``, child frame
  ``base_link``): pose = position r_W (m) and attitude (quaternion, B→W); twist.linear =
  v_W in **W** (m/s) and twist.angular = ω_B in B (rad/s). Keeping v in W (the state's own
  frame, DESIGN §2) deviates from the REP 105 habit of a twist in the child frame; it keeps
  the round trip exact (no rotation in the writer or reader). Covariances are zero (unknown).
* ``/control`` (``geometry_msgs/msg/WrenchStamped``, frame ``base_link``): force = (0, 0, T)
  in N, torque = τ in N·m, both in B.
* ``/disturbance`` (``geometry_msgs/msg/WrenchStamped``, frame ``base_link``): the wind
  wrench actually applied, force (N) and torque about the centre of mass (N·m), both in B.
* ``/reference`` (``geometry_msgs/msg/PoseStamped``, frame ``world``): desired position r_W
  (m) and attitude (quaternion, B→W).
* ``/tf`` (``tf2_msgs/msg/TFMessage``, one transform per message; schema version 2): the
  pose of ``/estimate`` as ``world → base_link`` at the estimate's rate and, where a flight
  has ground truth, its pose as ``world → base_link_ground_truth`` at the truth's rate, so
  that Foxglove's 3D panel and RViz show the vehicle without configuration. It is derived
  from those topics by the writer (never a separate series) and the reader skips it.

Times: ``header.stamp`` and the MCAP log and publish times all equal ``t_ns`` (integer ns).
Quaternions are scalar-first ``(qw, qx, qy, qz)`` in columns and :class:`~impc.io.flight.
FlightLog`, ``(x, y, z, w)`` in the ROS messages.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from types import MappingProxyType
from typing import Literal

SCHEMA_VERSION = 2
"""Version of this schema; readers reject logs from a newer one and read every older one.

1: the six topics below. 2: adds ``/tf`` (derived, see above); nothing else changed, so a
version-1 log reads exactly as before.
"""

# --- frames -------------------------------------------------------------------------------
FRAME_WORLD = "world"
FRAME_BODY = "base_link"
FRAME_BODY_GROUND_TRUTH = "base_link_ground_truth"
"""Child frame of the ground-truth pose on ``/tf`` (the estimate's is :data:`FRAME_BODY`)."""

# --- topics -------------------------------------------------------------------------------
TOPIC_IMU = "/imu"
TOPIC_CONTROL = "/control"
TOPIC_ESTIMATE = "/estimate"
TOPIC_GROUND_TRUTH = "/ground_truth"
TOPIC_REFERENCE = "/reference"
TOPIC_DISTURBANCE = "/disturbance"
TOPIC_TF = "/tf"

# --- ROS 2 message types ------------------------------------------------------------------
MSG_IMU = "sensor_msgs/msg/Imu"
MSG_ODOMETRY = "nav_msgs/msg/Odometry"
MSG_WRENCH_STAMPED = "geometry_msgs/msg/WrenchStamped"
MSG_POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
MSG_TF = "tf2_msgs/msg/TFMessage"

# --- storage ------------------------------------------------------------------------------
MCAP_FILE_NAME = "flight.mcap"
"""Fixed name of the one MCAP file, so a flight's bytes do not depend on where it lies."""
ROSBAG2_METADATA_FILE = "metadata.yaml"
ROSBAG2_METADATA_VERSION: Literal[8] = 8
"""rosbag2 ``metadata.yaml`` version written; see :mod:`impc.io.writer` for why 8."""
MCAP_PROFILE = "ros2"
MESSAGE_ENCODING = "cdr"

# --- flight metadata ----------------------------------------------------------------------
CUSTOM_DATA_KEY = "impc.metadata"
"""rosbag2 ``custom_data`` key whose value is the flight metadata as YAML text."""
MCAP_METADATA_NAME = "impc.flight"
"""Name of the MCAP metadata record; its map holds ``{CUSTOM_DATA_KEY: yaml_text}``."""
META_SCHEMA_VERSION = "schema_version"
"""Key of the schema version inside the flight metadata dict (set by the writer)."""


class MsgKind(enum.Enum):
    """The fixed CDR layouts the schema uses; the value is the ROS message type."""

    IMU = MSG_IMU
    ODOMETRY = MSG_ODOMETRY
    WRENCH = MSG_WRENCH_STAMPED
    POSE = MSG_POSE_STAMPED
    TF = MSG_TF
    """A ``TFMessage`` holding exactly one ``TransformStamped``."""


FLOAT_COUNT: MappingProxyType[MsgKind, int] = MappingProxyType(
    {MsgKind.IMU: 37, MsgKind.ODOMETRY: 85, MsgKind.WRENCH: 6, MsgKind.POSE: 7, MsgKind.TF: 7}
)
"""Number of float64 values after the header strings of each message type."""


@dataclass(frozen=True)
class Column:
    """A polars column and where its value sits in the message's float64 block."""

    name: str
    index: int


def _cols(*pairs: tuple[str, int]) -> tuple[Column, ...]:
    return tuple(Column(name, index) for name, index in pairs)


# Float-block indices follow the message definitions field by field (all float64):
# Imu: orientation xyzw 0-3, orientation_cov 4-12, angular_velocity 13-15, its cov 16-24,
#      linear_acceleration 25-27, its cov 28-36.
# Odometry: position 0-2, orientation xyzw 3-6, pose cov 7-42, twist linear 43-45,
#      twist angular 46-48, twist cov 49-84.
# WrenchStamped: force 0-2, torque 3-5.  PoseStamped: position 0-2, orientation xyzw 3-6.
# TFMessage (one transform): translation 0-2, rotation xyzw 3-6 (= Odometry's pose 0-6).
IMU_COLUMNS = _cols(
    ("gyro_x_rad_s", 13),
    ("gyro_y_rad_s", 14),
    ("gyro_z_rad_s", 15),
    ("accel_x_m_s2", 25),
    ("accel_y_m_s2", 26),
    ("accel_z_m_s2", 27),
)
STATE_COLUMNS = _cols(
    ("px_m", 0),
    ("py_m", 1),
    ("pz_m", 2),
    ("qw", 6),
    ("qx", 3),
    ("qy", 4),
    ("qz", 5),
    ("vx_m_s", 43),
    ("vy_m_s", 44),
    ("vz_m_s", 45),
    ("wx_rad_s", 46),
    ("wy_rad_s", 47),
    ("wz_rad_s", 48),
)
WRENCH_COLUMNS = _cols(
    ("fx_n", 0), ("fy_n", 1), ("fz_n", 2), ("tx_nm", 3), ("ty_nm", 4), ("tz_nm", 5)
)
POSE_COLUMNS = _cols(
    ("px_m", 0), ("py_m", 1), ("pz_m", 2), ("qw", 6), ("qx", 3), ("qy", 4), ("qz", 5)
)
TIME_COLUMN = "t_ns"

SERIES_FIELDS: MappingProxyType[MsgKind, tuple[tuple[str, tuple[str, ...]], ...]] = (
    MappingProxyType(
        {
            MsgKind.IMU: (
                ("gyro_rad_s", ("gyro_x_rad_s", "gyro_y_rad_s", "gyro_z_rad_s")),
                ("accel_m_s2", ("accel_x_m_s2", "accel_y_m_s2", "accel_z_m_s2")),
            ),
            MsgKind.ODOMETRY: (
                ("position_m", ("px_m", "py_m", "pz_m")),
                ("quat_wxyz", ("qw", "qx", "qy", "qz")),
                ("velocity_m_s", ("vx_m_s", "vy_m_s", "vz_m_s")),
                ("omega_rad_s", ("wx_rad_s", "wy_rad_s", "wz_rad_s")),
            ),
            MsgKind.WRENCH: (
                ("force_n", ("fx_n", "fy_n", "fz_n")),
                ("torque_nm", ("tx_nm", "ty_nm", "tz_nm")),
            ),
            MsgKind.POSE: (
                ("position_m", ("px_m", "py_m", "pz_m")),
                ("quat_wxyz", ("qw", "qx", "qy", "qz")),
            ),
        }
    )
)
"""Per layout: each array attribute of the FlightLog series and the columns of its axes."""

IMU_ORIENTATION_COV_INDEX = 4
"""Float index of ``orientation_covariance[0]`` (set to -1: orientation not provided)."""
IMU_GYRO_COV = slice(16, 25)
IMU_ACCEL_COV = slice(28, 37)
IMU_ORIENTATION_W_INDEX = 3


@dataclass(frozen=True)
class TopicSpec:
    """One topic of the schema.

    Attributes:
        topic: ROS topic name.
        kind: Message layout (its value is the ROS message type).
        field: Attribute of :class:`~impc.io.flight.FlightLog` holding the series.
        rate_hz: Nominal rate (Hz); informative, the logs carry the real times.
        frame_id: ``header.frame_id``.
        child_frame_id: ``child_frame_id`` (Odometry only, else empty).
        columns: Value columns of the polars frame, after :data:`TIME_COLUMN`.
    """

    topic: str
    kind: MsgKind
    field: str
    rate_hz: float
    frame_id: str
    child_frame_id: str
    columns: tuple[Column, ...]

    @property
    def msgtype(self) -> str:
        """ROS 2 message type name, e.g. ``sensor_msgs/msg/Imu``."""
        return self.kind.value

    @property
    def column_names(self) -> tuple[str, ...]:
        """All polars column names, time first."""
        return (TIME_COLUMN, *(c.name for c in self.columns))


TOPICS: tuple[TopicSpec, ...] = (
    TopicSpec(TOPIC_IMU, MsgKind.IMU, "imu", 200.0, FRAME_BODY, "", IMU_COLUMNS),
    TopicSpec(TOPIC_CONTROL, MsgKind.WRENCH, "control", 50.0, FRAME_BODY, "", WRENCH_COLUMNS),
    TopicSpec(
        TOPIC_ESTIMATE, MsgKind.ODOMETRY, "estimate", 50.0, FRAME_WORLD, FRAME_BODY, STATE_COLUMNS
    ),
    TopicSpec(
        TOPIC_GROUND_TRUTH,
        MsgKind.ODOMETRY,
        "ground_truth",
        200.0,
        FRAME_WORLD,
        FRAME_BODY,
        STATE_COLUMNS,
    ),
    TopicSpec(TOPIC_REFERENCE, MsgKind.POSE, "reference", 50.0, FRAME_WORLD, "", POSE_COLUMNS),
    TopicSpec(
        TOPIC_DISTURBANCE, MsgKind.WRENCH, "disturbance", 200.0, FRAME_BODY, "", WRENCH_COLUMNS
    ),
)
"""Every topic, in the order the writer registers them."""

TOPIC_SPECS: MappingProxyType[str, TopicSpec] = MappingProxyType({s.topic: s for s in TOPICS})
REQUIRED_TOPICS: tuple[str, ...] = (TOPIC_IMU,)
"""Topics every flight has; the reader's default ``require``."""
TF_SOURCES: tuple[tuple[str, str], ...] = (
    (TOPIC_ESTIMATE, FRAME_BODY),
    (TOPIC_GROUND_TRUTH, FRAME_BODY_GROUND_TRUTH),
)
"""The odometry topics ``/tf`` is derived from, each with the child frame it gets there."""
TF_POSE = slice(0, 7)
"""Odometry float-block indices of the pose (translation, rotation xyzw) that ``/tf`` carries."""

__all__ = [
    "CUSTOM_DATA_KEY",
    "FLOAT_COUNT",
    "FRAME_BODY",
    "FRAME_BODY_GROUND_TRUTH",
    "FRAME_WORLD",
    "IMU_ACCEL_COV",
    "IMU_COLUMNS",
    "IMU_GYRO_COV",
    "IMU_ORIENTATION_COV_INDEX",
    "IMU_ORIENTATION_W_INDEX",
    "MCAP_FILE_NAME",
    "MCAP_METADATA_NAME",
    "MCAP_PROFILE",
    "MESSAGE_ENCODING",
    "META_SCHEMA_VERSION",
    "MSG_IMU",
    "MSG_ODOMETRY",
    "MSG_POSE_STAMPED",
    "MSG_TF",
    "MSG_WRENCH_STAMPED",
    "POSE_COLUMNS",
    "REQUIRED_TOPICS",
    "ROSBAG2_METADATA_FILE",
    "ROSBAG2_METADATA_VERSION",
    "SCHEMA_VERSION",
    "SERIES_FIELDS",
    "STATE_COLUMNS",
    "TF_POSE",
    "TF_SOURCES",
    "TIME_COLUMN",
    "TOPICS",
    "TOPIC_CONTROL",
    "TOPIC_DISTURBANCE",
    "TOPIC_ESTIMATE",
    "TOPIC_GROUND_TRUTH",
    "TOPIC_IMU",
    "TOPIC_REFERENCE",
    "TOPIC_SPECS",
    "TOPIC_TF",
    "WRENCH_COLUMNS",
    "Column",
    "MsgKind",
    "TopicSpec",
]
