"""Strapdown integrator: exact cases of the documented scheme, both forms, gradients."""

from __future__ import annotations

import math

import pytest
import torch

from impc.dynamics.rotation import euler_to_matrix, matrix_to_euler, so3_exp
from impc.dynamics.state import EULER, OMEGA, POS, VEL
from impc.estimation.strapdown import StrapdownIntegrator, integrate

G0 = 9.80665
F64 = torch.float64
DT = 1.0 / 200.0
UP = torch.tensor([0.0, 0.0, G0], dtype=F64)


def start(b: int, dtype: torch.dtype = F64) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """A tilted, yawed initial state for a batch of b flights."""
    eul = torch.tensor([[0.2, -0.15, 1.0], [-0.3, 0.1, -2.5], [0.05, 0.4, 0.3]], dtype=dtype)
    R0 = euler_to_matrix(eul[:b])
    v0 = torch.tensor([[1.0, 0.0, -2.0], [0.0, 0.5, 0.0], [-1.0, 1.0, 0.3]], dtype=dtype)[:b]
    p0 = torch.tensor([[1.0, 2.0, 3.0], [0.0, 0.0, 10.0], [-5.0, 4.0, 0.0]], dtype=dtype)[:b]
    return R0, v0, p0


def test_constant_body_rate_gives_exp_of_omega_t() -> None:
    R0, v0, p0 = start(3)
    omega = torch.tensor([[0.3, -0.5, 0.8], [2.0, 0.0, 0.0], [-1.0, 3.0, -0.2]], dtype=F64)
    accel = R0.transpose(-1, -2) @ UP  # arbitrary; the attitude does not depend on it
    integ = StrapdownIntegrator(R0, v0, p0)
    for _ in range(200):
        integ.update(omega, accel, DT)
    expected = R0 @ so3_exp(omega * 1.0)
    torch.testing.assert_close(integ.rotation, expected, rtol=0.0, atol=1e-12)
    R, _, _ = integrate(
        omega[:, None].expand(3, 200, 3), accel[:, None].expand(3, 200, 3), DT, R0, v0, p0
    )
    torch.testing.assert_close(R[:, -1], expected, rtol=0.0, atol=1e-12)
    torch.testing.assert_close(R[:, 100], R0 @ so3_exp(omega * 0.5), rtol=0.0, atol=1e-12)
    # Still a rotation after 200 products.
    eye = torch.eye(3, dtype=F64).expand(3, 3, 3)
    torch.testing.assert_close(R[:, -1] @ R[:, -1].transpose(-1, -2), eye, rtol=0.0, atol=1e-13)


def test_at_rest_with_perfect_accel_stays_still_for_ten_seconds() -> None:
    R0, v0, p0 = start(3)
    v0 = torch.zeros_like(v0)
    accel = (R0.transpose(-1, -2) @ UP).clone()  # f_B = Rᵀ(0, 0, g0)
    gyro = torch.zeros(3, 3, dtype=F64)
    integ = StrapdownIntegrator(R0, v0, p0)
    for _ in range(2000):
        integ.update(gyro, accel, DT)
    torch.testing.assert_close(integ.position, p0, rtol=0.0, atol=1e-9)
    torch.testing.assert_close(integ.velocity, v0, rtol=0.0, atol=1e-9)
    torch.testing.assert_close(integ.rotation, R0, rtol=0.0, atol=1e-12)
    # A 1 mG accelerometer error instead drifts by ½ a t² = 0.49 m in 10 s.
    integ.reset(R0, v0, p0)
    for _ in range(2000):
        integ.update(gyro, accel + torch.tensor([1e-3 * G0, 0.0, 0.0], dtype=F64), DT)
    drift = (integ.position - p0).norm(dim=-1)
    torch.testing.assert_close(drift, torch.full((3,), 0.5 * 1e-3 * G0 * 100.0, dtype=F64))


def test_constant_world_acceleration_while_rotating_is_exact() -> None:
    # The body spins at a constant rate while the IMU accelerates at a constant a_W. With the
    # specific force sampled at the start of each period (f_k = R_kᵀ (a + g e_z)) the scheme
    # is exact: v_n = v0 + a t, p_n = p0 + v0 t + ½ a t². Rotating f with R_{k+1} instead
    # would be off by ~|a + g| |ω| dt per step (centimetres after 1 s).
    R0, v0, p0 = start(3)
    a = torch.tensor([[0.5, -1.2, 0.3], [0.0, 0.0, -3.0], [2.0, 2.0, 2.0]], dtype=F64)
    omega = torch.tensor([[0.3, -0.5, 0.8], [0.0, 0.0, 4.0], [1.0, 1.0, -1.0]], dtype=F64)
    n = 400
    k = torch.arange(n, dtype=F64)
    Rk = R0[:, None] @ so3_exp(omega[:, None] * (k[None, :, None] * DT))  # (3, n, 3, 3)
    f = (Rk.transpose(-1, -2) @ (a + UP)[:, None, :, None]).squeeze(-1)  # (3, n, 3)
    gyro = omega[:, None].expand(3, n, 3)
    _R, v, p = integrate(gyro, f, DT, R0, v0, p0)
    t = n * DT
    torch.testing.assert_close(v[:, -1], v0 + a * t, rtol=0.0, atol=1e-11)
    torch.testing.assert_close(p[:, -1], p0 + v0 * t + 0.5 * a * t * t, rtol=0.0, atol=1e-11)
    tk = torch.arange(n + 1, dtype=F64)[None, :, None] * DT
    torch.testing.assert_close(
        p, p0[:, None] + v0[:, None] * tk + 0.5 * a[:, None] * tk**2, rtol=0.0, atol=1e-11
    )
    integ = StrapdownIntegrator(R0, v0, p0)
    for j in range(n):
        integ.update(gyro[:, j], f[:, j], DT)
    torch.testing.assert_close(integ.position, p0 + v0 * t + 0.5 * a * t * t, rtol=0.0, atol=1e-11)


def test_functional_and_stateful_forms_agree_and_state12_layout() -> None:
    gen = torch.Generator().manual_seed(3)
    R0, v0, p0 = start(3)
    n = 300
    gyro = 0.5 * torch.randn(3, n, 3, generator=gen, dtype=F64)
    accel = UP + torch.randn(3, n, 3, generator=gen, dtype=F64)
    dt = DT * (1.0 + 0.1 * torch.rand(3, n, generator=gen, dtype=F64))  # jittered periods
    R, v, p = integrate(gyro, accel, dt, R0, v0, p0)
    assert R.shape == (3, n + 1, 3, 3)
    assert v.shape == p.shape == (3, n + 1, 3)
    integ = StrapdownIntegrator(R0, v0, p0)
    x0 = integ.state12()
    torch.testing.assert_close(x0[:, OMEGA], torch.zeros(3, 3, dtype=F64), rtol=0.0, atol=0.0)
    for k in range(n):
        integ.update(gyro[:, k], accel[:, k], dt[:, k])
        if k % 4 == 3:  # read at 50 Hz
            x = integ.state12()
            assert x.shape == (3, 12)
            torch.testing.assert_close(x[:, POS], p[:, k + 1], rtol=0.0, atol=1e-11)
            torch.testing.assert_close(x[:, VEL], v[:, k + 1], rtol=0.0, atol=1e-11)
            torch.testing.assert_close(
                x[:, EULER], matrix_to_euler(R[:, k + 1]), rtol=0.0, atol=1e-12
            )
            assert torch.equal(x[:, OMEGA], gyro[:, k])
    assert torch.equal(integ.rotation, R[:, -1])  # same sequential product, bit for bit


def test_gradients_flow_gradcheck() -> None:
    gen = torch.Generator().manual_seed(11)
    R0, v0, p0 = start(2)
    gyro = (0.4 * torch.randn(2, 5, 3, generator=gen, dtype=F64)).requires_grad_()
    accel = (UP + torch.randn(2, 5, 3, generator=gen, dtype=F64)).requires_grad_()
    v0 = v0.clone().requires_grad_()
    R0 = R0.clone().requires_grad_()

    def run(
        g: torch.Tensor, f: torch.Tensor, r0: torch.Tensor, vel0: torch.Tensor
    ) -> tuple[torch.Tensor, ...]:
        return integrate(g, f, 0.05, r0, vel0, p0)

    assert torch.autograd.gradcheck(run, (gyro, accel, R0, v0))

    def run_state(g: torch.Tensor, f: torch.Tensor) -> torch.Tensor:
        integ = StrapdownIntegrator(R0.detach(), v0.detach(), p0)
        for k in range(g.shape[1]):
            integ.update(g[:, k], f[:, k], 0.05)
        return integ.state12()

    assert torch.autograd.gradcheck(run_state, (gyro, accel))


def test_float32_and_extra_batch_dims() -> None:
    gen = torch.Generator().manual_seed(4)
    gyro = 0.3 * torch.randn(2, 3, 50, 3, generator=gen, dtype=F64)
    accel = UP + 0.5 * torch.randn(2, 3, 50, 3, generator=gen, dtype=F64)
    R0 = euler_to_matrix(0.2 * torch.randn(2, 3, 3, generator=gen, dtype=F64))
    zeros = torch.zeros(2, 3, 3, dtype=F64)
    R, _v, p = integrate(gyro, accel, DT, R0, zeros, zeros)
    R32, v32, p32 = integrate(
        gyro.float(), accel.float(), DT, R0.float(), zeros.float(), zeros.float()
    )
    assert R32.dtype == v32.dtype == p32.dtype == torch.float32
    assert R.shape == (2, 3, 51, 3, 3)
    torch.testing.assert_close(R32.double(), R, rtol=0.0, atol=1e-5)
    torch.testing.assert_close(p32.double(), p, rtol=0.0, atol=1e-5)
    one = integrate(gyro[1, 2], accel[1, 2], DT, R0[1, 2], zeros[1, 2], zeros[1, 2])  # unbatched
    torch.testing.assert_close(one[2], p[1, 2], rtol=0.0, atol=1e-14)


def test_shape_errors() -> None:
    R0, v0, p0 = start(2)
    with pytest.raises(ValueError, match="accel"):
        integrate(torch.zeros(2, 4, 3), torch.zeros(2, 5, 3), DT, R0, v0, p0)
    with pytest.raises(ValueError, match="v0_w"):
        StrapdownIntegrator(R0, v0[:1], p0)
    integ = StrapdownIntegrator(R0, v0, p0)
    with pytest.raises(ValueError, match="gyro"):
        integ.update(torch.zeros(3, 3, dtype=F64), torch.zeros(2, 3, dtype=F64), DT)
    assert math.isfinite(float(integ.state12().sum()))
