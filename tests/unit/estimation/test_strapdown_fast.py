"""The numba strapdown kernel equals the differentiable torch integrator."""

from __future__ import annotations

import numpy as np
import torch

from impc.dynamics.rotation import euler_to_matrix
from impc.estimation.strapdown import StrapdownIntegrator
from impc.estimation.strapdown_fast import FastStrapdown


def test_fast_kernel_equals_torch_integrator() -> None:
    rng = np.random.default_rng(0)
    B, n = 4, 300
    R0 = euler_to_matrix(torch.tensor(rng.normal(size=(B, 3)))).numpy()
    v0, p0 = rng.normal(size=(B, 3)), rng.normal(size=(B, 3))
    gyro = rng.normal(size=(B, n, 3))
    gyro[0] *= 1e-6  # exercises the Taylor branch of Exp
    accel = 3.0 * rng.normal(size=(B, n, 3))
    fast = FastStrapdown(R0, v0, p0)
    ref = StrapdownIntegrator(torch.tensor(R0), torch.tensor(v0), torch.tensor(p0))
    for k0 in range(0, n, 4):
        fast.update_block(gyro[:, k0 : k0 + 4], accel[:, k0 : k0 + 4], 0.005)
        for k in range(k0, k0 + 4):
            ref.update(torch.tensor(gyro[:, k]), torch.tensor(accel[:, k]), 0.005)
        assert np.abs(fast.state12() - ref.state12().numpy()).max() < 1e-12
