"""Settling time, RMSE, SSE and rotation RMSE on signals with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from impc.metrics.attitude import (
    attitude_error_deg,
    attitude_metrics,
    rotation_angle_rad,
    rotation_rmse_rad,
    settling_time_s,
    wrap_deg,
)


def test_settling_time_of_a_decaying_exponential() -> None:
    t = np.arange(0.0, 3.0, 0.005)
    e = np.stack([20.0 * np.exp(-t / 0.1)] * 3, -1)
    # |20 e^{-t/0.1}| <= 1.5 from t = 0.1 ln(20/1.5) = 0.259 s (steady value ~0).
    assert settling_time_s(t, e) == pytest.approx(0.1 * math.log(20 / 1.5), abs=0.006)


def test_steady_offset_gives_sse_and_rmse() -> None:
    t = np.arange(0.0, 2.0, 0.005)
    euler = np.radians(np.tile([0.3, -0.3, 0.6], (len(t), 1)))
    q = Rotation.from_euler("ZYX", euler[:, ::-1]).as_quat(scalar_first=True)
    m = attitude_metrics(t, euler, np.zeros(3), q, q, lost_control=False)
    assert m.sse_deg == pytest.approx(0.4)
    assert m.rmse_deg == pytest.approx(math.sqrt((0.09 + 0.09 + 0.36) / 3))
    assert m.settling_time_s == 0.0
    assert m.imu_rmse_rad == pytest.approx(0.0, abs=1e-12)
    lost = attitude_metrics(t, euler, np.zeros(3), q, q, lost_control=True)
    assert lost.lost_control
    assert math.isnan(lost.sse_deg)


def test_wrapping_and_rotation_rmse() -> None:
    assert np.allclose(wrap_deg(np.array([190.0, -190.0, 180.0])), [-170.0, 170.0, 180.0])
    e = attitude_error_deg(np.radians([[179.0, 0.0, -179.0]]), np.radians([-179.0, 0.0, 179.0]))
    assert np.allclose(e, [[-2.0, 0.0, 2.0]])
    q_true = Rotation.identity(10).as_quat(scalar_first=True)
    q_est = Rotation.from_rotvec(np.tile([0.0, 0.0, 0.01], (10, 1))).as_quat(scalar_first=True)
    assert rotation_rmse_rad(q_est, q_true) == pytest.approx(0.01)


def test_rotation_angle_per_sample_against_scipy_and_a_known_angle() -> None:
    rng = np.random.default_rng(3)
    r_est, r_true = Rotation.random(50, random_state=rng), Rotation.random(50, random_state=rng)
    q_est, q_true = r_est.as_quat(scalar_first=True), r_true.as_quat(scalar_first=True)
    angle = rotation_angle_rad(q_est, q_true)
    # the angle of R_estᵀ R_true is the magnitude of the rotation vector of R_true R_estᵀ too
    want = np.linalg.norm((r_true * r_est.inv()).as_rotvec(), axis=-1)
    assert angle.shape == (50,)
    assert np.allclose(angle, want, atol=1e-12)
    assert rotation_rmse_rad(q_est, q_true) == pytest.approx(np.sqrt(np.mean(want**2)))
    # a 0.3 rad turn about x on top of each estimate, the quaternion's sign flipped: 0.3 rad
    turned = (r_est * Rotation.from_rotvec([0.3, 0.0, 0.0])).as_quat(scalar_first=True)
    assert np.allclose(rotation_angle_rad(q_est, -turned), 0.3, atol=1e-12)
