"""In-memory flight record: what the writer serialises and ingest adapters produce.

Every array is numpy, time is integer nanoseconds since the start of the flight (or the
source's own clock for ingested logs), quantities are SI in the project's frames
(world ENU, body FLU; DESIGN §2). Quaternions are scalar-first ``(w, x, y, z)`` and rotate
body vectors into the world frame. A topic the source lacks is ``None``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from impc.arrays import F64, I64


@dataclass
class ImuSeries:
    """Raw IMU samples. ``gyro_rad_s`` and ``accel_m_s2`` (specific force) are (n, 3), body FLU.

    ``gyro_cov`` / ``accel_cov`` are the 3x3 covariances the messages carry (rad²/s², m²/s⁴).
    """

    t_ns: I64
    gyro_rad_s: F64
    accel_m_s2: F64
    gyro_cov: F64 = field(default_factory=lambda: np.zeros((3, 3)))
    accel_cov: F64 = field(default_factory=lambda: np.zeros((3, 3)))


@dataclass
class StateSeries:
    """A state trajectory (ground truth or estimate): pose in W, linear velocity in W,
    angular velocity in B. ``quat_wxyz`` is (n, 4); the others (n, 3)."""

    t_ns: I64
    position_m: F64
    quat_wxyz: F64
    velocity_m_s: F64
    omega_rad_s: F64


@dataclass
class WrenchSeries:
    """Force (N) and torque (N·m), each (n, 3). For ``/control`` force is (0, 0, T) in B."""

    t_ns: I64
    force_n: F64
    torque_nm: F64


@dataclass
class PoseSeries:
    """Desired pose: position in W (n, 3) and attitude ``quat_wxyz`` (n, 4)."""

    t_ns: I64
    position_m: F64
    quat_wxyz: F64


@dataclass
class FlightLog:
    """One flight: the schema's topics plus the flight metadata (a plain YAML-able dict)."""

    imu: ImuSeries
    metadata: dict[str, Any]
    control: WrenchSeries | None = None
    estimate: StateSeries | None = None
    ground_truth: StateSeries | None = None
    reference: PoseSeries | None = None
    disturbance: WrenchSeries | None = None


__all__ = ["FlightLog", "ImuSeries", "PoseSeries", "StateSeries", "WrenchSeries"]
