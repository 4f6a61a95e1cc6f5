"""The 12-state physics reference (equilibria, dtypes, gradients), and the solver's torch
model (:mod:`impc.control.model`, the reference the numba kernels are held to) held to it:
values, and its analytic Jacobians vs torch.func.jacrev of the reference."""

from __future__ import annotations

import math

import pytest
import torch
from torch.func import jacrev

from impc.control.model import (
    RigidBody,
    continuous_jacobians,
    make_rigid_body,
    step,
    step_jacobians,
)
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


def _body(n: int, masses: torch.Tensor | None = None, dt: float = 0.02) -> RigidBody:
    m = M.expand(n) if masses is None else masses
    return make_rigid_body(m, J.expand(n, 3, 3), dt)


def test_analytic_jacobians_match_jacrev() -> None:
    x, u = _random_xu(8)
    f, A, B = continuous_jacobians(x, u, _body(8))
    assert torch.allclose(f, dynamics(x, u, M, J), atol=1e-12, rtol=0)
    for i in range(len(x)):
        A_ref = jacrev(dynamics, 0)(x[i], u[i], M, J)
        B_ref = jacrev(dynamics, 1)(x[i], u[i], M, J)
        assert torch.allclose(A[i], A_ref, atol=1e-8, rtol=0)
        assert torch.allclose(B[i], B_ref, atol=1e-8, rtol=0)


def test_rk4_jacobians_match_jacrev() -> None:
    x, u = _random_xu(4, seed=1)
    xn, Fx, Fu = step_jacobians(x, u, _body(4))
    for i in range(len(x)):
        Fx_ref = jacrev(rk4_step, 0)(x[i], u[i], M, J, 0.02)
        Fu_ref = jacrev(rk4_step, 1)(x[i], u[i], M, J, 0.02)
        assert torch.allclose(Fx[i], Fx_ref, atol=1e-8, rtol=0)
        assert torch.allclose(Fu[i], Fu_ref, atol=1e-8, rtol=0)
        assert torch.allclose(xn[i], rk4_step(x[i], u[i], M, J, 0.02), atol=1e-14, rtol=0)


def test_per_sample_mass() -> None:
    x, u = _random_xu(6, seed=2)
    masses = torch.full((6,), 1.5, dtype=D)
    _, A1, B1 = continuous_jacobians(x, u, _body(6, masses))
    _, A2, B2 = continuous_jacobians(x, u, _body(6))
    assert torch.allclose(A1, A2)
    assert torch.allclose(B1, B2)
    heavy = masses.clone()
    heavy[3] = 2.0
    _, _, B3 = continuous_jacobians(x, u, _body(6, heavy))
    _, _, B4 = continuous_jacobians(x[3:4], u[3:4], _body(1, heavy[3:4]))
    assert torch.equal(B3[3], B4[0])


def test_solver_model_equals_reference() -> None:
    """Batched (N, B) states, per-problem mass and inertia: value 1e-12, Jacobians vs jacrev."""
    g = torch.Generator().manual_seed(0)
    x = 0.5 * torch.randn(5, 3, 12, generator=g, dtype=D)
    u = torch.randn(5, 3, 4, generator=g, dtype=D) + torch.tensor([14.0, 0, 0, 0], dtype=D)
    m = 1.0 + torch.rand(3, generator=g, dtype=D)
    Jb = torch.diag_embed(0.02 + 0.05 * torch.rand(3, 3, generator=g, dtype=D))
    Jb[:, 0, 1] = Jb[:, 1, 0] = 0.003
    body = make_rigid_body(m, Jb, 0.02)
    xn, Fx, Fu = step_jacobians(x, u, body)
    ref = rk4_step(x, u, m, Jb, 0.02)
    assert float((xn - ref).abs().max()) < 1e-12
    assert float((step(x, u, body) - ref).abs().max()) < 1e-12
    for t in range(5):
        for b in range(3):
            Fx_ref = jacrev(rk4_step, 0)(x[t, b], u[t, b], m[b], Jb[b], 0.02)
            Fu_ref = jacrev(rk4_step, 1)(x[t, b], u[t, b], m[b], Jb[b], 0.02)
            assert float((Fx[t, b] - Fx_ref).abs().max()) < 1e-12
            assert float((Fu[t, b] - Fu_ref).abs().max()) < 1e-12
