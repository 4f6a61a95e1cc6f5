"""The filters, stepped one sample at a time over a batch of B flights (numpy in and out).

:class:`MadgwickBatch` and :class:`MahonyBatch` are the ``ahrs`` 0.4.0 updates vectorised;
:class:`LibraryFilter` runs the library itself; :class:`FusionFilter` runs x-io's C code.
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from impc.arrays import F64
from impc.dynamics.state import GRAVITY_M_S2
from impc.estimation.ahrs.config import (
    AhrsConfig,
    Engine,
    FilterKind,
    FusionConfig,
    MadgwickConfig,
    MahonyConfig,
)


class AttitudeFilter(Protocol):
    """A batch of B attitude filters stepped one sample at a time."""

    @property
    def quaternion(self) -> F64:
        """(B, 4) attitude (w, x, y, z) body→world."""

    def step(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """One sample: gyro (B, 3) rad/s, accelerometer (B, 3) m/s², period s."""


def _qmul_pure(q: F64, w: F64) -> F64:
    """Hamilton product ``q ⊗ (0, w)``: q (B, 4) (w, x, y, z), w (B, 3) -> (B, 4)."""
    qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
    x, y, z = w[:, 0], w[:, 1], w[:, 2]
    return np.stack((-qx * x - qy * y - qz * z, qw * x + qy * z - qz * y,
                     qw * y - qx * z + qz * x, qw * z + qx * y - qy * x), -1)  # fmt: skip


def row_norm(x: F64) -> F64:
    """Row norms of (B, k), (B, 1)."""
    out: F64 = np.sqrt(np.sum(x * x, -1, keepdims=True))
    return out


def _unit(x: F64, n: F64) -> F64:
    """``x / n`` where ``n > 0``, else ``x`` (no division by zero)."""
    return x / np.where(n > 0, n, 1.0)


class MadgwickBatch:
    """``ahrs.filters.Madgwick.updateIMU`` (0.4.0) vectorised over B flights.

    As the library: no update at all for a zero gyro sample; no correction for a zero
    accelerometer sample; the gradient normalised before ``q̇ −= β ∇f/‖∇f‖``.
    """

    def __init__(self, q0: F64, cfg: MadgwickConfig) -> None:
        self.q = np.array(q0, dtype=np.float64, copy=True)
        self.beta = cfg.beta_rad_s

    @property
    def quaternion(self) -> F64:
        """(B, 4) attitude (w, x, y, z) body→world."""
        return self.q

    def step(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """One sample of each flight (library eqs. 12, 25, 26, 33, 34, 13)."""
        q = self.q / row_norm(self.q)
        q_dot = 0.5 * _qmul_pure(q, gyro)
        an = row_norm(accel)
        a = _unit(accel, an)
        qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        f = np.stack((2.0 * (qx * qz - qw * qy) - a[:, 0], 2.0 * (qw * qx + qy * qz) - a[:, 1],
                      2.0 * (0.5 - qx**2 - qy**2) - a[:, 2]), -1)  # fmt: skip
        f0, f1, f2 = f[:, 0], f[:, 1], f[:, 2]
        grad = np.stack(
            (
                -2.0 * qy * f0 + 2.0 * qx * f1,
                2.0 * qz * f0 + 2.0 * qw * f1 - 4.0 * qx * f2,
                -2.0 * qw * f0 + 2.0 * qz * f1 - 4.0 * qy * f2,
                2.0 * qx * f0 + 2.0 * qy * f1,
            ),
            -1,
        )  # Jᵀ f
        gn = row_norm(grad)
        use = (an > 0) & (row_norm(f) > 0) & (gn > 0)
        q_dot = q_dot - np.where(use, self.beta * _unit(grad, gn), 0.0)
        q_new = q + q_dot * dt_s
        q_new = q_new / row_norm(q_new)
        self.q = np.where(row_norm(gyro) == 0, q, q_new)


class MahonyBatch:
    """``ahrs.filters.Mahony.updateIMU`` (0.4.0) vectorised over B flights, bias state kept.

    As the library: no update (nor bias change) for a zero gyro sample; no correction for a
    zero accelerometer sample.
    """

    def __init__(self, q0: F64, cfg: MahonyConfig) -> None:
        self.q = np.array(q0, dtype=np.float64, copy=True)
        self.b = np.zeros((self.q.shape[0], 3))
        self.k_p, self.k_i = cfg.k_p_1_s, cfg.k_i_1_s2

    @property
    def quaternion(self) -> F64:
        """(B, 4) attitude (w, x, y, z) body→world."""
        return self.q

    def step(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """One sample of each flight (library eqs. 32, 45, 48)."""
        q = self.q / row_norm(self.q)
        qw, qx, qy, qz = q[:, 0], q[:, 1], q[:, 2], q[:, 3]
        v_a = np.stack((2.0 * (qx * qz - qw * qy), 2.0 * (qw * qx + qy * qz),
                        1.0 - 2.0 * (qx * qx + qy * qy)), -1)  # Rᵀ e_z  # fmt: skip
        an = row_norm(accel)
        omega_mes = np.cross(_unit(accel, an), v_a)
        moving = row_norm(gyro) > 0
        corrected = (an > 0) & moving
        self.b = np.where(corrected, self.b - self.k_i * omega_mes * dt_s, self.b)
        omega = np.where(corrected, gyro - self.b + self.k_p * omega_mes, gyro)
        q_new = q + 0.5 * _qmul_pure(q, omega) * dt_s
        self.q = np.where(moving, q_new / row_norm(q_new), q)


class LibraryFilter:
    """The ``ahrs`` library's own Madgwick or Mahony, one filter object per flight."""

    def __init__(self, kind: FilterKind, q0: F64, cfg: AhrsConfig) -> None:
        from ahrs.filters import Madgwick, Mahony

        self.q = np.array(q0, dtype=np.float64, copy=True)
        if kind is FilterKind.MADGWICK:
            self.filters: list[Any] = [Madgwick(gain=cfg.madgwick.beta_rad_s) for _ in self.q]
        elif kind is FilterKind.MAHONY:
            m = cfg.mahony
            self.filters = [Mahony(k_P=m.k_p_1_s, k_I=m.k_i_1_s2) for _ in self.q]
        else:
            raise ValueError(f"kind: the ahrs library has no {kind.value} filter here")

    @property
    def quaternion(self) -> F64:
        """(B, 4) attitude (w, x, y, z) body→world."""
        return self.q

    def step(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """One ``updateIMU`` per flight."""
        for b, f in enumerate(self.filters):
            self.q[b] = f.updateIMU(self.q[b], gyr=gyro[b], acc=accel[b], dt=dt_s)


def fusion_settings(cfg: FusionConfig, sample_rate_hz: float) -> Any:
    """``imufusion.AhrsSettings`` of ``cfg`` (set field by field: the constructor's keywords
    are not all honoured in imufusion 1.3.3), ENU."""
    import imufusion

    s = imufusion.AhrsSettings()
    s.convention = imufusion.CONVENTION_ENU
    s.gain = cfg.gain
    s.gyroscope_range = cfg.gyroscope_range_deg_s
    s.acceleration_rejection = cfg.acceleration_rejection_deg
    s.magnetic_rejection = 0.0
    s.rejection_timeout = cfg.rejection_timeout_s
    s.sample_rate = sample_rate_hz
    return s


class FusionFilter:
    """x-io Fusion AHRS (``imufusion``), one C filter per flight, from a given attitude."""

    def __init__(self, q0: F64, cfg: FusionConfig, sample_rate_hz: float = 200.0) -> None:
        import imufusion

        self.q = np.array(q0, dtype=np.float64, copy=True)
        self.filters: list[Any] = []
        for q in self.q:
            f = imufusion.Ahrs()
            f.set_settings(fusion_settings(cfg, sample_rate_hz))
            f.skip_startup()
            f.set_quaternion(q)
            self.filters.append(f)

    @property
    def quaternion(self) -> F64:
        """(B, 4) attitude (w, x, y, z) body→world."""
        return self.q

    def step(self, gyro: F64, accel: F64, dt_s: float) -> None:
        """One update per flight: gyro in °/s, accelerometer in g (the library's units)."""
        gyro_deg_s = np.degrees(gyro)
        accel_g = accel / GRAVITY_M_S2
        for b, f in enumerate(self.filters):
            f.set_sample_period(dt_s)
            f.update_no_magnetometer(gyro_deg_s[b], accel_g[b])
            self.q[b] = f.get_quaternion()


def make_filter(
    kind: FilterKind, q0: F64, cfg: AhrsConfig, sample_rate_hz: float = 200.0
) -> AttitudeFilter:
    """The filter ``kind`` for B flights starting at ``q0`` (B, 4) (w, x, y, z).

    ``sample_rate_hz``: Fusion's nominal rate (its rejection timeout counts samples).
    """
    if kind is FilterKind.FUSION:
        return FusionFilter(q0, cfg.fusion, sample_rate_hz)
    if cfg.engine is Engine.LIBRARY:
        return LibraryFilter(kind, q0, cfg)
    if kind is FilterKind.MADGWICK:
        return MadgwickBatch(q0, cfg.madgwick)
    return MahonyBatch(q0, cfg.mahony)


__all__ = [
    "AttitudeFilter",
    "FusionFilter",
    "LibraryFilter",
    "MadgwickBatch",
    "MahonyBatch",
    "fusion_settings",
    "make_filter",
    "row_norm",
]
