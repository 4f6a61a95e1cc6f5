"""The filters as the simulator's onboard estimators, and one flight through a filter."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import torch

from impc.arrays import F64
from impc.dynamics.rotation import matrix_to_euler, matrix_to_quat, quat_to_matrix
from impc.dynamics.state import GRAVITY_M_S2
from impc.estimation.ahrs.config import AhrsConfig, FilterKind
from impc.estimation.ahrs.filters import make_filter, row_norm


def quat_of(R_wb: F64) -> F64:
    """(B, 3, 3) body→world -> (B, 4) (w, x, y, z)."""
    return matrix_to_quat(torch.from_numpy(np.ascontiguousarray(R_wb, np.float64))).numpy()


def matrix_of(q: F64) -> F64:
    """(B, 4) (w, x, y, z) -> (B, 3, 3) body→world (normalised first)."""
    return quat_to_matrix(torch.from_numpy(q / row_norm(q))).numpy()


class FilteredStrapdown:
    """An attitude filter's attitude, gyro rate, and velocity/position from the accelerometer
    rotated by that attitude (module docstring), numpy in and out.

    Args:
        kind: the filter.
        R0_wb, v0_w, p0_w: (B, 3, 3), (B, 3), (B, 3) true initial state.
        cfg: gains and engine.
        gravity_m_s2: gravity of the velocity integration, m/s².
    """

    def __init__(
        self,
        kind: FilterKind,
        R0_wb: F64,
        v0_w: F64,
        p0_w: F64,
        cfg: AhrsConfig | None = None,
        gravity_m_s2: float = GRAVITY_M_S2,
    ) -> None:
        R0 = np.asarray(R0_wb, dtype=np.float64)
        self.v = np.array(v0_w, dtype=np.float64, copy=True)
        self.p = np.array(p0_w, dtype=np.float64, copy=True)
        if R0.ndim != 3 or R0.shape[1:] != (3, 3) or self.v.shape != (R0.shape[0], 3):
            raise ValueError(f"R0_wb/v0_w: expected (B, 3, 3) and (B, 3), got {R0.shape}, "
                             f"{self.v.shape}")  # fmt: skip
        if self.p.shape != self.v.shape:
            raise ValueError(f"p0_w: expected {self.v.shape}, got {self.p.shape}")
        self.filter = make_filter(kind, quat_of(R0), cfg or AhrsConfig())
        self.R = R0.copy()
        self.omega = np.zeros_like(self.v)
        self.g_w = np.array((0.0, 0.0, -gravity_m_s2))

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """Consume (B, n, 3) gyro (rad/s) and accelerometer (m/s²) samples."""
        if gyro.shape != accel.shape or gyro.ndim != 3 or gyro.shape[0] != self.v.shape[0]:
            raise ValueError(f"gyro/accel: expected (B, n, 3), got {gyro.shape}, {accel.shape}")
        for k in range(gyro.shape[1]):
            a = np.einsum("bij,bj->bi", self.R, accel[:, k]) + self.g_w
            self.p = self.p + self.v * dt_s + 0.5 * a * (dt_s * dt_s)
            self.v = self.v + a * dt_s
            self.filter.step(gyro[:, k], accel[:, k], dt_s)
            self.R = matrix_of(self.filter.quaternion)
            self.omega = np.array(gyro[:, k], copy=True)

    def state12(self) -> F64:
        """``[r_W, (φ, θ, ψ), v_W, ω_B]`` (B, 12), Euler angles as in matrix_to_euler."""
        euler = matrix_to_euler(torch.from_numpy(self.R)).numpy()
        return np.concatenate((self.p, euler, self.v, self.omega), -1)


def filter_rotations(kind: FilterKind, R0_wb: F64, gyro: F64, accel: F64, dt_s: F64,
                     cfg: AhrsConfig | None = None) -> F64:  # fmt: skip
    """One flight through a filter sample by sample, each held over its own period.

    Args:
        kind: the filter.
        R0_wb: (3, 3) attitude before the first sample.
        gyro, accel: (n, 3) rad/s and m/s².
        dt_s: (n,) periods, s.

    Returns:
        (n, 3, 3) the attitude after each sample.
    """
    rate_hz = 1.0 / float(np.median(dt_s))
    filt = make_filter(kind, quat_of(R0_wb[None]), cfg or AhrsConfig(), rate_hz)
    q = np.empty((gyro.shape[0], 4))
    for k in range(gyro.shape[0]):
        filt.step(gyro[k : k + 1], accel[k : k + 1], float(dt_s[k]))
        q[k] = filt.quaternion[0]
    return matrix_of(q)


def filter_estimator(
    kind: FilterKind, cfg: AhrsConfig | None = None
) -> Callable[[F64, F64, F64], FilteredStrapdown]:
    """An :data:`~impc.sim.plant.EstimatorFactory` flying ``kind`` with ``cfg``."""
    conf = cfg or AhrsConfig()

    def make(R0: F64, v0: F64, p0: F64) -> FilteredStrapdown:
        return FilteredStrapdown(kind, R0, v0, p0, conf)

    return make


__all__ = ["FilteredStrapdown", "filter_estimator", "filter_rotations", "matrix_of", "quat_of"]
