"""Pre-integration against PyPose's IMUPreintegrator and the strapdown integrator."""

from __future__ import annotations

import pypose as pp
import pytest
import torch

from impc.dynamics.rotation import euler_to_matrix, so3_exp
from impc.dynamics.state import GRAVITY_M_S2
from impc.estimation.preintegration import (
    preintegrate,
    propagate,
    propagate_state,
    rotation_error,
)
from impc.estimation.strapdown import integrate

DT = 0.005


def _random(seed: int, B: int = 5, n: int = 4) -> tuple[torch.Tensor, ...]:
    g = torch.Generator().manual_seed(seed)
    gyro = 2.0 * torch.randn(B, n, 3, generator=g, dtype=torch.float64)
    accel = 3.0 * torch.randn(B, n, 3, generator=g, dtype=torch.float64)
    accel[..., 2] += GRAVITY_M_S2
    R0 = so3_exp(torch.randn(B, 3, generator=g, dtype=torch.float64))
    v0 = torch.randn(B, 3, generator=g, dtype=torch.float64)
    p0 = torch.randn(B, 3, generator=g, dtype=torch.float64)
    return gyro, accel, R0, v0, p0


@pytest.mark.parametrize("seed", [0, 1, 2])
@pytest.mark.parametrize("n", [4, 17])
def test_increments_match_pypose_gravity_free(seed: int, n: int) -> None:
    gyro, accel, *_ = _random(seed, n=n)
    pre = preintegrate(gyro, accel, DT)
    integ = pp.module.IMUPreintegrator(gravity=0.0, prop_cov=False, reset=True).double()
    dt = torch.full((gyro.shape[0], n, 1), DT, dtype=torch.float64)
    out = integ.integrate(dt, gyro, accel)
    assert torch.allclose(pre.delta_R, out["Dr"][:, -1].matrix(), atol=1e-6, rtol=0)
    assert torch.allclose(pre.delta_v, out["Dv"][:, -1], atol=1e-6, rtol=0)
    assert torch.allclose(pre.delta_p, out["Dp"][:, -1], atol=1e-6, rtol=0)
    assert torch.allclose(pre.delta_t, torch.full((gyro.shape[0],), n * DT, dtype=torch.float64))


@pytest.mark.parametrize("seed", [3, 4])
def test_propagated_state_matches_pypose_with_known_rotation(seed: int) -> None:
    """PyPose with gravity subtracts R_i^-1 g per sample; given the start-of-sample rotations
    (``rot=``) its propagated state is exactly ours."""
    gyro, accel, R0, v0, p0 = _random(seed, n=4)
    B, n = gyro.shape[:2]
    R1, v1, p1 = propagate(R0, v0, p0, preintegrate(gyro, accel, DT))
    R_seq, _, _ = integrate(gyro, accel, DT, R0, v0, p0)  # (B, n+1, 3, 3)
    rot = pp.mat2SO3(R_seq[:, :-1], check=False)  # start-of-sample attitude, (B, n)
    integ = pp.module.IMUPreintegrator(gravity=GRAVITY_M_S2, prop_cov=False, reset=True).double()
    init = {
        "pos": p0.unsqueeze(1),
        "vel": v0.unsqueeze(1),
        "rot": pp.mat2SO3(R0, check=False).unsqueeze(1),
    }
    dt = torch.full((B, n, 1), DT, dtype=torch.float64)
    out = integ(dt, gyro, accel, rot=rot, init_state=init)
    assert torch.allclose(R1, out["rot"][:, -1].matrix(), atol=1e-6, rtol=0)
    assert torch.allclose(v1, out["vel"][:, -1], atol=1e-6, rtol=0)
    assert torch.allclose(p1, out["pos"][:, -1], atol=1e-6, rtol=0)


def test_pypose_default_gravity_handling_differs_by_end_rotation() -> None:
    """Without ``rot`` PyPose rotates gravity by the end-of-sample attitude: an O(ω g dt²)
    difference, which is why the test above passes the rotations."""
    gyro, accel, R0, v0, p0 = _random(5, n=4)
    _, v1, _ = propagate(R0, v0, p0, preintegrate(gyro, accel, DT))
    integ = pp.module.IMUPreintegrator(gravity=GRAVITY_M_S2, prop_cov=False, reset=True).double()
    init = {"pos": p0[:, None], "vel": v0[:, None], "rot": pp.mat2SO3(R0, check=False)[:, None]}
    out = integ(torch.full((5, 4, 1), DT, dtype=torch.float64), gyro, accel, init_state=init)
    diff = (v1 - out["vel"][:, -1]).norm(dim=-1).max().item()
    assert 1e-5 < diff < 4 * 3.5 * GRAVITY_M_S2 * DT * DT * 4


def test_chained_periods_equal_strapdown() -> None:
    gyro, accel, R0, v0, p0 = _random(6, n=12)
    R, v, p = R0, v0, p0
    for k in range(3):
        sl = slice(4 * k, 4 * k + 4)
        R, v, p = propagate(R, v, p, preintegrate(gyro[:, sl], accel[:, sl], DT))
    Rs, vs, ps = integrate(gyro, accel, DT, R0, v0, p0)
    assert torch.allclose(R, Rs[:, -1], atol=1e-12)
    assert torch.allclose(v, vs[:, -1], atol=1e-12)
    assert torch.allclose(p, ps[:, -1], atol=1e-12)


def test_state12_and_gradients() -> None:
    gyro, accel, *_ = _random(7, B=3, n=4)
    gyro = (0.2 * gyro).requires_grad_(True)
    x = torch.zeros(3, 12, dtype=torch.float64)
    x[:, 3:6] = torch.tensor([0.1, -0.2, 0.3], dtype=torch.float64)
    x1 = propagate_state(x, preintegrate(gyro, accel, DT))
    assert x1.shape == (3, 12)
    assert torch.equal(x1[:, 9:12], gyro[:, -1].detach())
    R_ref = euler_to_matrix(x[:, 3:6]) @ preintegrate(gyro, accel, DT).delta_R
    assert torch.allclose(euler_to_matrix(x1[:, 3:6]), R_ref.detach(), atol=1e-12)
    x1[:, 3:6].sum().backward()
    assert gyro.grad is not None
    assert torch.isfinite(gyro.grad).all()
    assert gyro.grad[:, :, :].abs().sum() > 0


def test_rotation_error_small_angle() -> None:
    phi = torch.tensor([[1e-3, -2e-3, 5e-4]], dtype=torch.float64)
    R = so3_exp(torch.tensor([[0.3, 0.1, -0.2]], dtype=torch.float64))
    e = rotation_error(R @ so3_exp(phi), R)
    assert torch.allclose(e, phi, atol=1e-8)
