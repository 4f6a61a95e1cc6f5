"""The IMU of a RotorPy run: RotorPy's own ``Imu`` at Epson grade, or our Epson model.

Both sample RotorPy's truth at 200 Hz and give the onboard estimator raw gyro (rad/s) and
accelerometer (m/s², specific force) samples in body FLU:

* ``rotorpy`` (:class:`RotorPyImuBank`, the default): RotorPy's ``rotorpy.sensors.imu.Imu``
  — its own measurement equation (``Rᵀ(a − g)`` with its g = 9.81, IMU at the centre of
  mass) and its own noise draws — configured to the Epson M-G365PDC1 of our model: white
  noise of the same per-sample σ (RotorPy draws ``√(rate/2) · noise_density``, so
  ``noise_density = N·√2`` for our density N), and as its constant ``initial_bias`` the same
  turn-on bias our model would draw for this flight and IMU unit. The Epson's in-run bias
  instability (≤ 1.2 °/h) is left out (RotorPy's bias random walk is 0): over a 5 s flight it
  moves the bias by < 1e-6 rad/s.
* ``epson`` (:class:`EpsonImu`): our :class:`~impc.sensors.imu.ImuModel` on RotorPy's true
  body rate and specific force: the estimator sees exactly the error statistics it was
  trained on, and only the physics is RotorPy's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np
import torch
from scipy.spatial.transform import Rotation

from impc.arrays import F64
from impc.rotorpy.rng import LegacyStream, stream_seed
from impc.rotorpy.vehicle import ROTORPY_GRAVITY_M_S2
from impc.sensors.imu import ImuModel
from impc.sensors.noise import ImuNoiseParams
from impc.sim.config import ImuSource


class ImuBank(Protocol):
    """B flights' IMUs."""

    gyro_cov: F64
    accel_cov: F64

    def measure(self, q_xyzw: F64, omega_b: F64, vdot_w: F64, wdot_b: F64) -> tuple[F64, F64]:
        """(gyro, accel), each (B, n, 3), for n true samples: attitude (B, n, 4) in RotorPy's
        [x, y, z, w] order, body rate (B, n, 3), acceleration in W and angular acceleration."""


def _turn_on_bias(imu: ImuModel) -> F64:
    g, a = imu.bias  # turn-on + Gauss–Markov at t = 0; the GM part is ≤ 1e-5 of it
    return np.concatenate((g.numpy(), a.numpy()), -1)  # (B, 6)


class RotorPyImuBank:
    """One RotorPy ``Imu`` per flight, each drawing from the flight's own stream.

    Args:
        ours: our Epson model of the flights (:func:`epson_model`): its noise parameters,
            rate, and the turn-on biases it drew.
        seeds: flight seeds (stream 1, as our IMU).
    """

    def __init__(self, ours: ImuModel, seeds: Sequence[int]) -> None:
        from rotorpy.sensors.imu import Imu

        params, rate_hz, noise_free = ours.params, ours.rate_hz, ours.noise_free
        bias = _turn_on_bias(ours)
        nd_g = params.gyro_white_rad_sqrt_s * math.sqrt(2.0)
        nd_a = params.accel_white_m_s_sqrt_s * math.sqrt(2.0)
        self.noise_free = noise_free
        self.imus = [
            Imu(
                accelerometer_params={
                    "initial_bias": bias[b, 3:].copy(),
                    "noise_density": np.full(3, nd_a),
                    "random_walk": np.zeros(3),
                },
                gyroscope_params={
                    "initial_bias": bias[b, :3].copy(),
                    "noise_density": np.full(3, nd_g),
                    "random_walk": np.zeros(3),
                },
                sampling_rate=rate_hz,
                gravity_vector=np.array([0.0, 0.0, -ROTORPY_GRAVITY_M_S2]),
            )
            for b in range(len(seeds))
        ]
        self.streams = [LegacyStream(stream_seed(s, 1)) for s in seeds]
        self._check_vectorisable()
        imu = self.imus[0]  # per flight only the biases differ
        self._R_BS, self._gravity_w, self._rate_scale = imu.R_BS, imu.gravity_vector, imu.rate_scale
        self._accel_sigma, self._gyro_sigma = np.abs(imu.accel_variance), np.abs(imu.gyro_variance)
        self._accel_bias = np.stack([i.accel_bias for i in self.imus])[:, None]  # (B, 1, 3)
        self._gyro_bias = np.stack([i.gyro_bias for i in self.imus])[:, None]
        self.gyro_cov = ours.gyro_cov.numpy()
        self.accel_cov = ours.accel_cov.numpy()

    def _check_vectorisable(self) -> None:
        """The IMUs are what :meth:`measure`'s equation assumes (built so above)."""
        for imu in self.imus:
            assert not imu.p_BS.any(), "IMU off the centre of mass"
            assert not imu.accel_random_walk.any(), "accelerometer bias random walk"
            assert not imu.gyro_random_walk.any(), "gyro bias random walk"

    def measure(self, q_xyzw: F64, omega_b: F64, vdot_w: F64, wdot_b: F64) -> tuple[F64, F64]:
        """RotorPy's ``Imu.measurement`` of every sample, all flights at once.

        Its equation, with this bank's IMU at the centre of mass (``p_BS = 0``, so the lever
        terms vanish) and no bias random walk (each sample's bias step adds exactly 0):
        ``accel = R_BSᵀR_WBᵀ(v̇ − g) + b_a + s·n_a``, ``gyro = ω + b_g + s·n_g`` with
        ``s = √(rate/2)``. Each flight's normals come from its own stream in RotorPy's order
        per sample (accelerometer and gyro bias steps, then accelerometer and gyro noise), so
        the samples are the per-sample loop's (``tests/unit/rotorpy/test_rotorpy_imu.py``
        holds them to RotorPy's ``Imu`` bit for bit) at a fraction of its cost.
        """
        # q_xyzw: (B, n, 4); omega_b, vdot_w, wdot_b: (B, n, 3) -> gyro, accel (B, n, 3)
        B, n = omega_b.shape[:2]
        per = 6 if self.noise_free else 12  # normals RotorPy draws per sample
        z = np.stack([s.standard_normal(n * per) for s in self.streams]).reshape(B, n, -1, 3)
        R_WB = Rotation.from_quat(q_xyzw.reshape(-1, 4)).as_matrix().reshape(B, n, 3, 3)
        R_SW = self._R_BS.T @ R_WB.swapaxes(-1, -2)
        accel = (R_SW @ (vdot_w - self._gravity_w)[..., None])[..., 0] + self._accel_bias
        gyro = omega_b.astype(float) + self._gyro_bias
        if not self.noise_free:
            accel += self._rate_scale * (0.0 + self._accel_sigma * z[:, :, 2])
            gyro += self._rate_scale * (0.0 + self._gyro_sigma * z[:, :, 3])
        return gyro, accel


class EpsonImu:
    """Our Epson model on RotorPy's truth (same streams as in our simulator)."""

    def __init__(self, model: ImuModel) -> None:
        self.model = model
        self.gyro_cov = self.model.gyro_cov.numpy()
        self.accel_cov = self.model.accel_cov.numpy()

    def measure(self, q_xyzw: F64, omega_b: F64, vdot_w: F64, wdot_b: F64) -> tuple[F64, F64]:
        """Specific force ``Rᵀ(v̇ + g z_W)`` (RotorPy's g) plus our errors."""
        x, y, z, w = (q_xyzw[..., i] for i in range(4))
        R = np.stack(
            [
                np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1),
            ],
            -2,
        )
        a = vdot_w + np.array([0.0, 0.0, ROTORPY_GRAVITY_M_S2])
        f_b = np.einsum("bnji,bnj->bni", R, a)
        g, acc = self.model.measure_sequence(torch.from_numpy(omega_b), torch.from_numpy(f_b))
        return g.numpy(), acc.numpy()


def imu_bank(source: ImuSource, ours: ImuModel, seeds: Sequence[int]) -> ImuBank:
    """The IMUs of a batch of flights for ``source``, from our model of them (``epson_model``)."""
    bank: ImuBank = RotorPyImuBank(ours, seeds) if source is ImuSource.ROTORPY else EpsonImu(ours)
    return bank


def epson_model(
    seeds: Sequence[int],
    params: ImuNoiseParams,
    unit_seed: int,
    rate_hz: float,
    noise_free: bool = False,
) -> ImuModel:
    """Our Epson model of the flights, drawing from stream 1 of each seed (as in our
    simulator)."""
    gens = [np.random.default_rng(stream_seed(s, 1)) for s in seeds]
    return ImuModel(params, gens, unit_seed, rate_hz=rate_hz, noise_free=noise_free)


__all__ = ["EpsonImu", "ImuBank", "ImuSource", "RotorPyImuBank", "epson_model", "imu_bank"]
