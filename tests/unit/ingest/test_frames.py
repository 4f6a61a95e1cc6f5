"""PX4 NED/FRD -> ENU/FLU: known rotations, vectors, and a scipy oracle."""

from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from impc.ingest.frames import quat_ned_frd_to_enu_flu, vec_frd_to_flu, vec_ned_to_enu

P = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])  # ENU <- NED
F = np.diag([1.0, -1.0, -1.0])  # FRD <-> FLU


def _yaw_ned(psi: float) -> np.ndarray:
    return np.array([np.cos(psi / 2), 0.0, 0.0, np.sin(psi / 2)])


def test_px4_yaw_90_faces_east_is_enu_yaw_0() -> None:
    q = quat_ned_frd_to_enu_flu(_yaw_ned(np.pi / 2)[None])
    np.testing.assert_allclose(q, [[1.0, 0.0, 0.0, 0.0]], atol=1e-15)


def test_px4_yaw_0_faces_north_is_enu_yaw_90() -> None:
    q = quat_ned_frd_to_enu_flu(_yaw_ned(0.0)[None])[0]
    yaw = Rotation.from_quat(q[[1, 2, 3, 0]]).as_euler("ZYX")[0]
    assert yaw == np.float64(np.pi / 2) or abs(yaw - np.pi / 2) < 1e-15


def test_px4_roll_right_is_flu_roll_right() -> None:
    # PX4 roll +10° (right wing down, about FRD x) is roll +10° about FLU x as well.
    q = np.array([np.cos(np.radians(5)), np.sin(np.radians(5)), 0.0, 0.0])
    q_enu = quat_ned_frd_to_enu_flu(q[None])[0]
    roll, pitch, yaw = Rotation.from_quat(q_enu[[1, 2, 3, 0]]).as_euler("xyz")
    np.testing.assert_allclose(
        [np.degrees(roll), np.degrees(pitch), np.degrees(yaw)], [10, 0, 90], atol=1e-12
    )


def test_random_attitudes_match_matrix_oracle() -> None:
    rng = np.random.default_rng(3)
    q = rng.normal(size=(200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    R_ned = Rotation.from_quat(q[:, [1, 2, 3, 0]]).as_matrix()
    got = Rotation.from_quat(quat_ned_frd_to_enu_flu(q)[:, [1, 2, 3, 0]]).as_matrix()
    np.testing.assert_allclose(got, P @ R_ned @ F, atol=1e-14)
    # And a body vector maps consistently: P (R_ned v_frd) == R_enu (F v_frd).
    v = rng.normal(size=(200, 3))
    np.testing.assert_allclose(
        vec_ned_to_enu(np.einsum("nij,nj->ni", R_ned, v)),
        np.einsum("nij,nj->ni", got, vec_frd_to_flu(v)),
        atol=1e-13,
    )


def test_vectors() -> None:
    # gyro / accel (body): FRD (p, q, r) -> FLU (p, -q, -r); hovering accel FRD (0, 0, -g) -> +g up.
    np.testing.assert_array_equal(vec_frd_to_flu(np.array([[0.1, 0.2, 0.3]])), [[0.1, -0.2, -0.3]])
    np.testing.assert_array_equal(vec_frd_to_flu(np.array([[0.0, 0.0, -9.81]])), [[0.0, 0.0, 9.81]])
    # position / velocity (world): NED (n, e, d) -> ENU (e, n, -d); 3 m up is d = -3, z = +3.
    np.testing.assert_array_equal(vec_ned_to_enu(np.array([[1.0, 2.0, -3.0]])), [[2.0, 1.0, 3.0]])
    np.testing.assert_array_equal(
        vec_ned_to_enu(np.array([[0.5, -1.5, 0.25]])), [[-1.5, 0.5, -0.25]]
    )
