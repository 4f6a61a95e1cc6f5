"""The RK4 step's curvature, all directions at once, against torch's Hessian of the reference."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from impc.control.ilqr.numba_curvature import rk4_curvature, workspaces
from impc.dynamics.quadrotor import rk4_step

J = np.array([[0.03, 0.001, -0.0005], [0.001, 0.031, 0.0007], [-0.0005, 0.0007, 0.055]])
MASS_KG, G_M_S2, H_S = 1.5, 9.81, 0.02


def _torch_hessian(x: np.ndarray, u: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """∇²_(x,u) (λᵀ F(x, u)) (16, 16) of the torch reference model."""
    m = torch.tensor(MASS_KG, dtype=torch.float64)
    Jt = torch.tensor(J)
    lt = torch.tensor(lam)

    def f(nu: torch.Tensor) -> torch.Tensor:
        return lt @ rk4_step(nu[:12], nu[12:], m, Jt, H_S, G_M_S2)

    H = torch.func.hessian(f)(torch.tensor(np.concatenate((x, u))))
    return H.numpy()  # type: ignore[no-any-return]


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_curvature_equals_the_reference_hessian(seed: int) -> None:
    rng = np.random.default_rng(seed)
    x = rng.standard_normal(12) * 0.4
    x[9:] *= 3.0  # rad/s: a gyroscopic term worth testing
    u = np.array([14.0, 0.05, -0.03, 0.01]) + rng.standard_normal(4) * 0.01
    lam = rng.standard_normal(12)
    d = rng.standard_normal((16, 7))  # any directions in (x, u), several at once
    out = np.empty((16, 7))
    w, T, R = workspaces(7)
    Jinv = np.linalg.inv(J)
    rk4_curvature(x, u, lam, d, 1.0 / MASS_KG, J, Jinv, G_M_S2, H_S, out, w, T, R)
    ref = _torch_hessian(x, u, lam) @ d
    assert np.abs(ref).max() > 1e-3
    np.testing.assert_allclose(out, ref, rtol=0.0, atol=1e-12 * np.abs(ref).max())
