"""Attitude-control metrics of DESIGN §5 (paper §4.1): ST, RMSE, SSE and IMU attitude RMSE.

All on the true attitude error ``e(t) = Θ(t) − Θ_d`` per Euler axis, wrapped to (−180°, 180°],
in degrees. *Steady attitude*: the mean over the last ``steady_window_s`` (0.5 s). *ST*: the
first time after which every axis stays within ±``band_deg`` (1.5°) of its steady value.
*SSE*: |steady − desired| averaged over the three axes. *RMSE*: √(mean over time and axes
of e²), over the whole flight and from ST on. *IMU*: RMS over time of the rotation angle
between estimated and true attitude, rad.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from impc.arrays import F64


@dataclass(frozen=True)
class AttitudeMetrics:
    """Metrics of one flight (NaN where undefined, e.g. never settles)."""

    settling_time_s: float
    rmse_deg: float
    rmse_after_settle_deg: float
    sse_deg: float
    imu_rmse_rad: float
    lost_control: bool

    def as_dict(self) -> dict[str, float | bool]:
        """Plain dict for tables and JSON."""
        return asdict(self)


def wrap_deg(angle_deg: F64) -> F64:
    """Wrap angles to (−180, 180] degrees."""
    return -((-np.asarray(angle_deg) + 180.0) % 360.0 - 180.0)


def attitude_error_deg(euler_rad: F64, desired_rad: F64) -> F64:
    """Per-axis error (n, 3) in degrees between Euler angles (n, 3) and desired (3,) or (n, 3)."""
    return wrap_deg(np.degrees(np.asarray(euler_rad) - np.asarray(desired_rad)))


def settling_time_s(
    t_s: F64, error_deg: F64, steady_window_s: float = 0.5, band_deg: float = 1.5
) -> float:
    """First time after which every axis stays within ±band of its steady value.

    Args:
        t_s: (n,) sample times, s, increasing.
        error_deg: (n, 3) attitude error, degrees.
        steady_window_s: the final window whose mean is the steady value, s.
        band_deg: half-width of the settling band, degrees.

    Returns:
        The settling time in s (``t_s[0]`` if always inside the band); NaN if the last
        sample is outside it (cannot happen for the steady mean unless the window is noisy).
    """
    steady = error_deg[t_s >= t_s[-1] - steady_window_s].mean(0)
    outside = (np.abs(error_deg - steady) > band_deg).any(-1)  # (n,)
    if not outside.any():
        return float(t_s[0])
    last_out = int(np.flatnonzero(outside)[-1])
    if last_out + 1 >= len(t_s):
        return float("nan")
    return float(t_s[last_out + 1])


def rotation_angle_rad(q_est_wxyz: F64, q_true_wxyz: F64) -> F64:
    """Per-sample angle (n,) of ``R_estᵀ R_true``, rad, in [0, π] (quaternions (n, 4), w x y z;
    :meth:`scipy.spatial.transform.Rotation.magnitude`)."""
    r_est = Rotation.from_quat(np.asarray(q_est_wxyz), scalar_first=True)
    r_true = Rotation.from_quat(np.asarray(q_true_wxyz), scalar_first=True)
    angle: F64 = np.asarray((r_est.inv() * r_true).magnitude(), dtype=np.float64)
    return angle


def rotation_rmse_rad(q_est_wxyz: F64, q_true_wxyz: F64) -> float:
    """RMS over time of the angle of ``R_estᵀ R_true`` (n samples of quaternions (n, 4))."""
    angle = rotation_angle_rad(q_est_wxyz, q_true_wxyz)
    return float(np.sqrt(np.mean(angle**2)))


def attitude_metrics(
    t_s: F64,
    euler_true_rad: F64,
    desired_rad: F64,
    q_est_wxyz: F64,
    q_true_wxyz: F64,
    lost_control: bool,
    steady_window_s: float = 0.5,
    band_deg: float = 1.5,
) -> AttitudeMetrics:
    """All metrics of one flight.

    Args:
        t_s: (n,) times of the truth samples, s.
        euler_true_rad: (n, 3) true Euler angles.
        desired_rad: (3,) desired Euler angles.
        q_est_wxyz: (m, 4) estimated attitude at its own sample times.
        q_true_wxyz: (m, 4) true attitude at those same times.
        lost_control: whether the flight was lost (its control metrics are then NaN).
    """
    if lost_control:
        nan = float("nan")
        return AttitudeMetrics(nan, nan, nan, nan, nan, True)
    e = attitude_error_deg(euler_true_rad, desired_rad)
    st = settling_time_s(t_s, e, steady_window_s, band_deg)
    steady = e[t_s >= t_s[-1] - steady_window_s].mean(0)
    after = e[t_s >= st] if np.isfinite(st) else e[:0]
    return AttitudeMetrics(
        settling_time_s=st,
        rmse_deg=float(np.sqrt(np.mean(e**2))),
        rmse_after_settle_deg=float(np.sqrt(np.mean(after**2))) if len(after) else float("nan"),
        sse_deg=float(np.mean(np.abs(steady))),
        imu_rmse_rad=rotation_rmse_rad(q_est_wxyz, q_true_wxyz),
        lost_control=False,
    )


__all__ = [
    "AttitudeMetrics",
    "attitude_error_deg",
    "attitude_metrics",
    "rotation_angle_rad",
    "rotation_rmse_rad",
    "settling_time_s",
    "wrap_deg",
]
