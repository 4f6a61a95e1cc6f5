"""The online (per-control-period) denoised estimator equals the offline denoised integration."""

from __future__ import annotations

import numpy as np
import torch

from impc.dynamics.rotation import euler_to_matrix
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
