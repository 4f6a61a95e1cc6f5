"""The numba implicit backward against the torch reference ``implicit_vjp`` and autograd."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from impc.control import MPC, MPCConfig
from impc.control.cost import CostWeights
from impc.control.gradients import implicit_vjp
from impc.control.ilqr.numba_adjoint import EPS_CS, implicit_vjp_numba
from impc.control.ilqr.numba_backend import numba_solve
from impc.control.ilqr.numba_model import JAC_ROWS, rk4_vjp
from impc.control.model import make_rigid_body, step
from impc.control.mpc import hover_reference
from impc.control.problem import OCPData, OCPStatic
from impc.control.settings import ILQRConfig
from impc.dynamics.mixer import mixer_matrix
from impc.dynamics.vehicle import VehicleParams

F64 = torch.float64
N = 20
ALL = (True,) * 10


def _case(B: int, seed: int) -> tuple[OCPData, OCPStatic, tuple[torch.Tensor, ...]]:
    """B random rotor-limited problems (dense weights, references, inertia with products),
    solved by numba, and random incoming gradients: (data, static, (x, v, side, gx, gv))."""
    g = torch.Generator().manual_seed(seed)
    veh = VehicleParams()
    x0 = torch.zeros(B, 12, dtype=F64)
    x0[:, 3:6] = math.radians(35.0) * (2 * torch.rand(B, 3, generator=g, dtype=F64) - 1)
    x0[:, 9:12] = 0.8 * torch.randn(B, 3, generator=g, dtype=F64)
    mass = veh.mass_kg * (0.8 + 0.4 * torch.rand(B, generator=g, dtype=F64))
    J = torch.tensor(veh.inertia_kgm2, dtype=F64) * (0.8 + 0.4 * torch.rand(B, 1, 1, generator=g))
    off = 1e-3 * torch.randn(B, 3, 3, generator=g, dtype=F64)
    J = J + off + off.mT
    x_ref, u_ref = hover_reference(x0, mass, N, veh.gravity_m_s2)
    A = 0.3 * torch.randn(B, N, 16, 16, generator=g, dtype=F64)
    Q = CostWeights().stage_matrix(F64) + A @ A.mT
    p = 0.1 * torch.randn(B, N, 16, generator=g, dtype=F64)
    x_ref[..., 3:6] = 0.05 * torch.randn(B, N + 1, 3, generator=g, dtype=F64)
    QN = CostWeights().terminal_matrix(F64).expand(B, 12, 12)
    pN = 0.1 * torch.randn(B, 12, generator=g, dtype=F64)
    data = OCPData(x0, mass, J, Q, p, x_ref[:, :N], u_ref, QN, pN, x_ref[:, -1])
    lo = torch.full((B, 4), veh.rotor_thrust_min_n, dtype=F64)
    hi = torch.full((B, 4), veh.rotor_thrust_max_n, dtype=F64)
    M = mixer_matrix(veh, F64)
    static = OCPStatic(M, lo, hi, 0.02, veh.gravity_m_s2)
    v_init = torch.linalg.solve(M, u_ref.unsqueeze(-1)).squeeze(-1).transpose(0, 1).contiguous()
    res = numba_solve(data, static, v_init, ILQRConfig(tol_step=1e-9, max_iterations=100))
    gx = torch.randn(N + 1, B, 12, generator=g, dtype=F64)
    gv = torch.randn(N, B, 4, generator=g, dtype=F64)
    return data, static, (res.x, res.v, res.side, gx, gv)


@pytest.mark.parametrize("B", [1, 7])
@pytest.mark.parametrize("exact", [True, False])
def test_numba_backward_equals_torch_reference(B: int, exact: bool) -> None:
    data, static, (x, v, side, gx, gv) = _case(B, seed=3 + B)
    assert int((side != 0).sum()) > 0  # some controls clamped
    ref = implicit_vjp(data, static, x, v, side, gx, gv, exact, ALL)
    got = implicit_vjp_numba(data, static, x, v, side, gx, gv, exact, ALL)
    for name, r, n in zip(OCPData._fields, ref, got, strict=True):
        assert r is not None
        assert n is not None
        assert n.shape == r.shape, name
        err = float((n - r).abs().max() / r.abs().max())
        assert err <= 1e-10, (name, err)


def test_numba_backward_only_the_asked_fields() -> None:
    data, static, (x, v, side, gx, gv) = _case(3, seed=1)
    needs = (False, True, True, False, False, False, True, False, False, False)
    got = implicit_vjp_numba(data, static, x, v, side, gx, gv, True, needs)
    full = implicit_vjp_numba(data, static, x, v, side, gx, gv, True, ALL)
    for n, a, b in zip(needs, got, full, strict=True):
        if n:
            assert a is not None
            assert b is not None
            assert torch.equal(a, b)
        else:
            assert a is None


def test_a_batch_equals_its_single_problems() -> None:
    data, static, (x, v, side, gx, gv) = _case(9, seed=5)  # 9 >= PARALLEL_MIN_BATCH: threads
    batch = implicit_vjp_numba(data, static, x, v, side, gx, gv, True, ALL)
    for b in (0, 4, 8):
        sb = slice(b, b + 1)
        one_data = OCPData(*(t[sb] for t in data))
        one_static = static._replace(lower=static.lower[sb], upper=static.upper[sb])
        one = implicit_vjp_numba(
            one_data, one_static, x[:, sb], v[:, sb], side[:, sb], gx[:, sb], gv[:, sb], True,
            ALL,
        )  # fmt: skip
        for name, a, c in zip(OCPData._fields, batch, one, strict=True):
            assert a is not None
            assert c is not None
            assert torch.equal(a[sb], c), name


def test_rk4_vjp_matches_autograd_and_its_complex_step_the_hessian() -> None:
    g = torch.Generator().manual_seed(0)
    x = 0.4 * torch.randn(12, generator=g, dtype=F64)
    u = torch.tensor([14.0, 0.1, -0.05, 0.02], dtype=F64)
    lam, d = torch.randn(2, 12, generator=g, dtype=F64)
    J = torch.tensor([[0.03, 0.001, 5e-4], [0.001, 0.031, 2e-4], [5e-4, 2e-4, 0.055]], dtype=F64)
    leaves = [t.clone().requires_grad_(True) for t in (x, u, torch.tensor(1.5, dtype=F64), J)]
    body = make_rigid_body(leaves[2].view(1), leaves[3].view(1, 3, 3), 0.02, 9.81)
    xn = step(leaves[0].view(1, 12), leaves[1].view(1, 4), body)
    ref = torch.autograd.grad((xn[0] * lam).sum(), leaves, create_graph=True)
    hess = torch.autograd.grad((ref[0] * d).sum(), leaves)  # ∂/∂(x, u, m, J) of (∇ₓ λᵀF)·d
    Jn = J.numpy()
    args = (1 / 1.5, Jn, np.linalg.inv(Jn), 9.81, 0.02)
    G = np.zeros((6, 12))
    rk4_vjp(x.numpy(), u.numpy(), lam.numpy(), *args, G, np.zeros((4, JAC_ROWS, 16)))
    Gc = np.zeros((6, 12), dtype=np.complex128)
    xc = x.numpy() + 1j * EPS_CS * d.numpy()
    uc, lc = u.numpy().astype(np.complex128), lam.numpy().astype(np.complex128)
    rk4_vjp(xc, uc, lc, *args, Gc, np.zeros((4, JAC_ROWS, 16), dtype=np.complex128))
    for rows, want in ((G, ref), (Gc.imag / EPS_CS, hess)):
        got = (rows[0], rows[1, :4], rows[1, 4:5], rows[2, :9])
        for a, b in zip(got, want, strict=True):
            bb = b.detach().numpy().ravel()
            assert np.abs(a - bb).max() <= 1e-12 * np.abs(bb).max()


def test_mpc_gradient_numba_equals_torch_backend(
    vehicle: VehicleParams, truth: tuple[torch.Tensor, torch.Tensor]
) -> None:
    """Mass and inertia through the MPC (hover reference included), both backends."""
    x0 = torch.zeros(3, 12, dtype=F64)
    x0[:, 3:6] = torch.tensor([0.3, -0.4, 0.5], dtype=F64).unsqueeze(-1)
    grads = []
    for backend in ("numba", "torch"):
        cfg = MPCConfig(backend=backend, warm_start=False, solver=ILQRConfig(tol_step=1e-10))
        mpc = MPC(vehicle, cfg)
        m, J = (t.clone().requires_grad_(True) for t in truth)
        sol = mpc(x0, m, J)
        assert int((mpc.last_result.side != 0).sum()) > 0  # type: ignore[union-attr]
        (sol.x[:, 1:4].square().sum() + sol.u[:, 0].sum()).backward()
        grads.append((m.grad, J.grad))
    for a, b in zip(*grads, strict=True):
        assert a is not None
        assert b is not None
        assert float((a - b).abs().max() / b.abs().max()) <= 1e-8
