"""The 12-state physics reference: equilibria, dtypes, gradients (its analytic Jacobians are
the solver model's: tests/unit/control/test_model.py)."""

from __future__ import annotations

import math

import pytest
import torch

from impc.dynamics.quadrotor import dynamics, rk4_step
from impc.dynamics.state import GRAVITY_M_S2

D = torch.float64
M = torch.tensor(1.5, dtype=D)
J = torch.tensor([[0.03, 0.001, 0.002], [0.001, 0.029, 0.0005], [0.002, 0.0005, 0.055]], dtype=D)


def _random_xu(n: int, seed: int = 0) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(seed)
    x = 0.6 * torch.randn(n, 12, generator=g, dtype=D)
    u = torch.randn(n, 4, generator=g, dtype=D)
    u[:, 0] += 15.0
    return x, u


def test_hover_is_an_equilibrium() -> None:
    x = torch.zeros(12, dtype=D)
    x[2] = 3.0
    u = torch.tensor([1.5 * GRAVITY_M_S2, 0.0, 0.0, 0.0], dtype=D)
    assert torch.all(dynamics(x, u, M, J).abs() < 1e-15)


def test_free_fall_accelerates_at_g() -> None:
    x = torch.zeros(12, dtype=D)
    xdot = dynamics(x, torch.zeros(4, dtype=D), M, J)
    assert xdot[8].item() == pytest.approx(-GRAVITY_M_S2, abs=1e-15)
    # RK4 is exact for constant acceleration: z(t) = -g t² / 2.
    for _ in range(100):
        x = rk4_step(x, torch.zeros(4, dtype=D), M, J, 0.01)
    assert x[2].item() == pytest.approx(-0.5 * GRAVITY_M_S2, rel=1e-12)
    assert x[8].item() == pytest.approx(-GRAVITY_M_S2, rel=1e-12)


def test_thrust_tilts_with_attitude() -> None:
    # Pitch +30° (nose down in FLU/ENU with 3-2-1) tilts thrust toward +x_W.
    x = torch.zeros(12, dtype=D)
    x[4] = math.radians(30.0)
    xdot = dynamics(x, torch.tensor([15.0, 0, 0, 0], dtype=D), M, J)
    assert xdot[6].item() == pytest.approx(10.0 * math.sin(math.radians(30.0)), rel=1e-12)
    assert xdot[8].item() == pytest.approx(10.0 * math.cos(math.radians(30.0)) - GRAVITY_M_S2)


def test_batched_leading_dims() -> None:
    x, u = _random_xu(6, seed=2)
    f = dynamics(x.reshape(2, 3, 12), u.reshape(2, 3, 4), M, J)
    assert torch.equal(f.reshape(6, 12), dynamics(x, u, M, J))


def test_float32_agrees_with_float64() -> None:
    x, u = _random_xu(5, seed=3)
    f64 = rk4_step(x, u, M, J, 0.02)
    f32 = rk4_step(x.float(), u.float(), M.float(), J.float(), 0.02)
    assert f32.dtype == torch.float32
    assert torch.allclose(f32.double(), f64, rtol=1e-4, atol=1e-4)


def test_differentiable_in_mass_and_inertia() -> None:
    x, u = _random_xu(2, seed=4)
    m = M.clone().requires_grad_(True)
    Jp = J.clone().requires_grad_(True)
    assert torch.autograd.gradcheck(lambda m_, J_: rk4_step(x, u, m_, J_, 0.02), (m, Jp))
