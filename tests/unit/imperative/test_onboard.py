"""The online (per-control-period) denoised estimator equals the offline denoised integration."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from impc.dynamics.rotation import euler_to_matrix
from impc.errors import ImpcError
from impc.estimation.strapdown import StrapdownIntegrator
from impc.imperative.denoiser import DenoiserConfig, ImuDenoiser
from impc.imperative.onboard import DenoisedStrapdown


def test_online_blocks_equal_offline_sequence() -> None:
    torch.manual_seed(0)
    net = ImuDenoiser(DenoiserConfig(window=6))
    with torch.no_grad():  # non-zero corrections (a fresh decoder outputs zero)
        for p in net.decoder.parameters():
            p.normal_(0.0, 0.3)
    rng = np.random.default_rng(1)
    B, n = 3, 40
    gyro = 0.3 * rng.normal(size=(B, n, 3))
    accel = np.array([0.0, 0.0, 9.8]) + rng.normal(size=(B, n, 3))
    R0 = euler_to_matrix(torch.tensor(0.2 * rng.normal(size=(B, 3)))).numpy()
    v0, p0 = np.zeros((B, 3)), np.zeros((B, 3))
    online = DenoisedStrapdown(net, R0, v0, p0)
    states = []
    for k in range(0, n, 4):
        online.update_block(gyro[:, k : k + 4], accel[:, k : k + 4], 0.005)
        states.append(online.state12())
    with torch.no_grad():
        fixed = net(torch.from_numpy(np.concatenate((gyro, accel), -1))).imu
    assert (
        fixed.abs().sub(torch.from_numpy(np.concatenate((gyro, accel), -1)).abs()).abs().max()
        > 1e-4
    )
    ref = StrapdownIntegrator(torch.tensor(R0), torch.tensor(v0), torch.tensor(p0))
    for j, k in enumerate(range(0, n, 4)):
        for i in range(k, k + 4):
            ref.update(fixed[:, i, :3], fixed[:, i, 3:], 0.005)
        assert np.abs(states[j] - ref.state12().numpy()).max() < 1e-10


def test_online_start_bias_equals_offline_and_is_taken_off() -> None:
    """With a start bias, the first block's samples fit it; every later block loses the same
    bias, and the online estimate equals the offline ``net(flight)`` integration."""
    torch.manual_seed(0)
    net = ImuDenoiser(DenoiserConfig(window=6), start_bias_samples=4)
    rng = np.random.default_rng(2)
    B, n = 2, 24
    b = np.array([[1e-3, -2e-3, 5e-4], [0.0, 3e-3, -1e-3]])
    t = np.arange(1, n + 1)[None, :, None] * 0.005
    gyro = b[:, None] + np.where(t <= 0.02, 4.0 * t, 0.08) + 1e-6 * rng.normal(size=(B, n, 3))
    accel = np.broadcast_to(np.array([0.0, 0.0, 9.8]), (B, n, 3)).copy()
    R0 = np.repeat(np.eye(3)[None], B, 0)
    online = DenoisedStrapdown(net, R0, np.zeros((B, 3)), np.zeros((B, 3)))
    for k in range(0, n, 4):
        online.update_block(gyro[:, k : k + 4], accel[:, k : k + 4], 0.005)
    raw = torch.from_numpy(np.concatenate((gyro, accel), -1))
    with torch.no_grad():
        out = net(raw)
    # a fresh decoder outputs zero: the correction is the start bias alone, fitted to ~1e-6
    assert np.abs(out.correction[:, :, :3].numpy() + b[:, None]).max() < 1e-5
    assert out.correction[:, :, 3:].abs().max() == 0.0
    ref = StrapdownIntegrator(torch.tensor(R0), torch.zeros(B, 3, dtype=torch.float64),
                              torch.zeros(B, 3, dtype=torch.float64))  # fmt: skip
    for i in range(n):
        ref.update(out.imu[:, i, :3], out.imu[:, i, 3:], 0.005)
    assert np.abs(online.state12() - ref.state12().numpy()).max() < 1e-10
    short = DenoisedStrapdown(net, R0, np.zeros((B, 3)), np.zeros((B, 3)))
    with pytest.raises(ImpcError, match="needs 4 samples"):
        short.update_block(gyro[:, :2], accel[:, :2], 0.005)
