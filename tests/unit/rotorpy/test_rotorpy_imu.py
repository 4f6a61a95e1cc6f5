"""The vectorised RotorPy IMU bank is RotorPy's own ``Imu``, sample for sample, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from rotorpy.sensors.imu import Imu
from scipy.spatial.transform import Rotation

from impc.arrays import F64
from impc.rotorpy.imu import RotorPyImuBank, epson_model
from impc.rotorpy.rng import LegacyStream, stream_seed
from impc.sensors.noise import ImuNoiseParams

SEEDS = (11, 12, 13)


def _truth(n: int, seed: int) -> tuple[F64, F64, F64, F64]:
    rng = np.random.default_rng(seed)
    q = Rotation.random(len(SEEDS) * n, random_state=seed).as_quat().reshape(len(SEEDS), n, 4)
    omega = rng.normal(scale=2.0, size=(len(SEEDS), n, 3))
    vdot = rng.normal(scale=5.0, size=(len(SEEDS), n, 3))
    wdot = rng.normal(scale=20.0, size=(len(SEEDS), n, 3))
    return q, omega, vdot, wdot


def _rotorpy_loop(
    imus: list[Imu], streams: list[LegacyStream], truth: tuple[F64, F64, F64, F64], noise: bool
) -> tuple[F64, F64]:
    """RotorPy's ``Imu.measurement`` called sample by sample inside each flight's stream."""
    q, omega, vdot, wdot = truth
    gyro, accel = np.empty(omega.shape), np.empty(omega.shape)
    for b, (imu, stream) in enumerate(zip(imus, streams, strict=True)):
        with stream.active():
            for k in range(omega.shape[1]):
                state, accel_k = (
                    {"q": q[b, k], "w": omega[b, k]},
                    {"vdot": vdot[b, k], "wdot": wdot[b, k]},
                )
                m = imu.measurement(state, accel_k, with_noise=noise)
                gyro[b, k], accel[b, k] = m["gyro"], m["accel"]
    return gyro, accel


@pytest.mark.parametrize("noise_free", [False, True])
def test_the_bank_is_rotorpys_imu_bit_for_bit_over_calls(noise_free: bool) -> None:
    ours = epson_model(SEEDS, ImuNoiseParams(), unit_seed=7, rate_hz=200.0, noise_free=noise_free)
    bank = RotorPyImuBank(ours, SEEDS)
    ref = RotorPyImuBank(ours, SEEDS)  # its Imu objects and fresh streams for the loop
    for n, seed in ((4, 1), (1, 2), (5, 3)):  # calls of several lengths continue the streams
        truth = _truth(n, seed)
        g, a = bank.measure(*truth)
        g_ref, a_ref = _rotorpy_loop(ref.imus, ref.streams, truth, not noise_free)
        np.testing.assert_array_equal(g, g_ref)
        np.testing.assert_array_equal(a, a_ref)
    spread = np.std(g - truth[1])
    assert (spread < 1e-12) if noise_free else (1e-5 < spread < 1e-2)


def test_standard_normals_continue_the_global_draws_of_an_active_stream() -> None:
    a, b = LegacyStream(stream_seed(5, 1)), LegacyStream(stream_seed(5, 1))
    with a.active():
        first = np.random.normal(scale=np.ones(3))  # noqa: NPY002 (RotorPy's way)
    np.testing.assert_array_equal(b.standard_normal(3), first)
    with a.active():
        second = np.random.normal(scale=np.ones(5))  # noqa: NPY002
    np.testing.assert_array_equal(b.standard_normal(5), second)  # the cached Gaussian too
