"""The classic strapdown integrator as a numba kernel, for the simulator's inner loop.

Same scheme, bit-level conventions and Rodrigues/Taylor switch as
:mod:`impc.estimation.strapdown` (its module docstring has the maths); that torch version is
the differentiable one used in training, this one is ~20× faster at batch 1 and computes
each flight with the same scalar arithmetic whatever the batch size, so a flight estimated
in a batch equals the same flight alone, bit for bit. A unit test holds the two together.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from impc.arrays import F64
from impc.dynamics.state import GRAVITY_M_S2


@njit(cache=True)
def _integrate_block(
    R: F64, v: F64, p: F64, omega: F64, gyro: F64, accel: F64, dt: float, g: float
) -> None:  # fmt: skip
    """Integrate (B, n) samples in place: R (B,3,3), v (B,3), p (B,3), omega (B,3)."""
    B, n = gyro.shape[0], gyro.shape[1]
    Rn = np.empty((3, 3))
    E = np.empty((3, 3))
    for b in range(B):
        for k in range(n):
            fx, fy, fz = accel[b, k, 0], accel[b, k, 1], accel[b, k, 2]
            ax = R[b, 0, 0] * fx + R[b, 0, 1] * fy + R[b, 0, 2] * fz
            ay = R[b, 1, 0] * fx + R[b, 1, 1] * fy + R[b, 1, 2] * fz
            az = R[b, 2, 0] * fx + R[b, 2, 1] * fy + R[b, 2, 2] * fz - g
            dt2 = dt * dt
            p[b, 0] = p[b, 0] + v[b, 0] * dt + 0.5 * ax * dt2
            p[b, 1] = p[b, 1] + v[b, 1] * dt + 0.5 * ay * dt2
            p[b, 2] = p[b, 2] + v[b, 2] * dt + 0.5 * az * dt2
            v[b, 0] = v[b, 0] + ax * dt
            v[b, 1] = v[b, 1] + ay * dt
            v[b, 2] = v[b, 2] + az * dt
            # Exp(ω dt) by Rodrigues, Taylor below θ² < 1e-8 (as impc.dynamics.rotation.so3_exp).
            x, y, z = gyro[b, k, 0] * dt, gyro[b, k, 1] * dt, gyro[b, k, 2] * dt
            t2 = x * x + y * y + z * z
            if t2 < 1e-8:
                ca = 1 - t2 / 6 + t2 * t2 / 120
                cb = 0.5 - t2 / 24 + t2 * t2 / 720
            else:
                t = math.sqrt(t2)
                ca = math.sin(t) / t
                cb = (1 - math.cos(t)) / t2
            # K = hat(x, y, z); E = I + a K + b K².
            E[0, 0] = 1 + cb * (-(y * y) - z * z)
            E[0, 1] = ca * -z + cb * (x * y)
            E[0, 2] = ca * y + cb * (x * z)
            E[1, 0] = ca * z + cb * (x * y)
            E[1, 1] = 1 + cb * (-(x * x) - z * z)
            E[1, 2] = ca * -x + cb * (y * z)
            E[2, 0] = ca * -y + cb * (x * z)
            E[2, 1] = ca * x + cb * (y * z)
            E[2, 2] = 1 + cb * (-(x * x) - y * y)
            for i in range(3):
                for j in range(3):
                    Rn[i, j] = R[b, i, 0] * E[0, j] + R[b, i, 1] * E[1, j] + R[b, i, 2] * E[2, j]
            for i in range(3):  # element loops: a slice copy compiles numba's shape check
                for j in range(3):
                    R[b, i, j] = Rn[i, j]
            omega[b, 0], omega[b, 1], omega[b, 2] = gyro[b, k, 0], gyro[b, k, 1], gyro[b, k, 2]


class FastStrapdown:
    """Stateful classic integrator on numpy arrays; :meth:`state12` as in the torch version.

    Args:
        R0_wb: (B, 3, 3) initial attitude body→world.
        v0_w: (B, 3) initial velocity in W, m/s.
        p0_w: (B, 3) initial position in W, m.
        gravity_m_s2: gravity magnitude, m/s².
    """

    def __init__(
        self, R0_wb: F64, v0_w: F64, p0_w: F64, gravity_m_s2: float = GRAVITY_M_S2
    ) -> None:
        self.R = np.array(R0_wb, dtype=np.float64, copy=True)
        self.v = np.array(v0_w, dtype=np.float64, copy=True)
        self.p = np.array(p0_w, dtype=np.float64, copy=True)
        if self.R.shape[1:] != (3, 3) or self.v.shape != self.R.shape[:-1] != self.p.shape:
            raise ValueError(f"R0_wb/v0_w/p0_w: shapes {self.R.shape}, {self.v.shape}")
        self.omega = np.zeros_like(self.v)
        self.gravity_m_s2 = gravity_m_s2

    def update_block(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """Integrate n samples per flight: gyro, accel (B, n, 3) rad/s and m/s²."""
        if gyro.shape != accel.shape or gyro.shape[0] != self.R.shape[0] or gyro.ndim != 3:
            raise ValueError(f"gyro/accel: expected (B, n, 3), got {gyro.shape}, {accel.shape}")
        _integrate_block(self.R, self.v, self.p, self.omega, gyro, accel, dt_s, self.gravity_m_s2)

    def state12(self) -> F64:
        """``[r_W, (φ, θ, ψ), v_W, ω_B]`` (B, 12), Euler angles as in matrix_to_euler."""
        R = self.R
        euler = np.stack(
            (
                np.arctan2(R[:, 2, 1], R[:, 2, 2]),
                np.arcsin(np.clip(-R[:, 2, 0], -1.0, 1.0)),
                np.arctan2(R[:, 1, 0], R[:, 0, 0]),
            ),
            -1,
        )
        return np.concatenate((self.p, euler, self.v, self.omega), -1)


__all__ = ["FastStrapdown"]
