"""The numba solver against the torch solver: same iterates, same answers, batch = single."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from impc.control import MPC, ILQRConfig, MPCConfig
from impc.control.ilqr import SolveResult, numba_backend, torch_backend
from impc.control.ilqr.numba_model import JAC_ROWS
from impc.control.ilqr.numba_model import step as fast_step
from impc.control.ilqr.numba_model import step_jacobians as fast_step_jacobians
from impc.control.model import make_rigid_body, step_jacobians
from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.vehicle import VehicleParams

from .conftest import random_problem, select_problems, tilted

F64 = torch.float64
N = 20
TOL = 1e-9


def _compare(a: SolveResult, b: SolveResult) -> tuple[float, float]:
    assert a.iterations == b.iterations
    assert torch.equal(a.converged, b.converged)
    assert torch.equal(a.side, b.side)
    du = float((a.v - b.v).abs().max())
    dx = float((a.x - b.x).abs().max())
    assert du <= TOL, du
    assert dx <= TOL, dx
    assert float((a.cost - b.cost).abs().max()) <= TOL * float(1 + a.cost.abs().max())
    return du, dx


def test_numba_model_equals_torch_model() -> None:
    g = torch.Generator().manual_seed(3)
    x = 0.5 * torch.randn(6, 12, generator=g, dtype=F64)
    u = torch.randn(6, 4, generator=g, dtype=F64) + torch.tensor([14.0, 0, 0, 0], dtype=F64)
    m = 1.0 + torch.rand(6, generator=g, dtype=F64)
    J = torch.diag_embed(0.02 + 0.05 * torch.rand(6, 3, generator=g, dtype=F64))
    J[:, 0, 1] = J[:, 1, 0] = 0.003
    body = make_rigid_body(m, J, 0.02)
    x_next, Fx, Fu = step_jacobians(x, u, body)
    Fxu = np.zeros((12, 16))
    out = np.zeros(12)
    for b in range(6):
        args = (x[b].numpy(), u[b].numpy(), float(1 / m[b]), J[b].numpy(),
                body.inertia_inv[b].contiguous().numpy(), body.gravity_m_s2, 0.02)  # fmt: skip
        fast_step_jacobians(*args, Fxu, np.zeros((JAC_ROWS, 16)))
        fast_step(*args, out, np.zeros((5, 12)))
        assert float((torch.from_numpy(Fxu) - torch.cat((Fx[b], Fu[b]), -1)).abs().max()) < 1e-13
        assert float((torch.from_numpy(out) - x_next[b]).abs().max()) < 1e-14


@pytest.mark.parametrize(
    ("limits", "deg", "min_active"), [("none", 15.0, 0), ("rotor", 20.0, 8), ("wrench", 20.0, 4)]
)
def test_fast_equals_torch(limits: str, deg: float, min_active: int) -> None:
    problem, v_init = random_problem(4, deg, limits, seed=7)
    cfg = ILQRConfig()
    ref = torch_backend.solve(problem, v_init, cfg)
    fast = numba_backend.solve(problem, v_init, cfg)
    du, dx = _compare(ref, fast)
    assert int((ref.side != 0).sum()) >= min_active
    assert bool(ref.converged.all())
    assert ref.iterations >= 3  # a real solve, not a no-op
    print(f"{limits}: |Δv| {du:.1e}, |Δx| {dx:.1e}, {int((ref.side != 0).sum())} clamped")


def test_mixed_batch_with_a_converged_warm_start() -> None:
    problem, v_init = random_problem(3, 20.0, "rotor", seed=11, random_weights=False)
    tight = torch_backend.solve(problem, v_init, ILQRConfig(tol_step=1e-10, max_iterations=100))
    warm = v_init.clone()
    warm[:, 0] = tight.v[:, 0]  # problem 0 starts at its solution, the others cold
    cfg = ILQRConfig()
    ref = torch_backend.solve(problem, warm, cfg)
    fast = numba_backend.solve(problem, warm, cfg)
    _compare(ref, fast)
    assert bool(fast.converged.all())
    assert torch.equal(fast.v[:, 0], tight.v[:, 0])  # converged at iteration 0: untouched
    alone = numba_backend.solve(select_problems(problem, [0]), warm[:, :1].contiguous(), cfg)
    assert alone.iterations == 0
    assert fast.iterations > 2


def test_batch_equals_single_solves_bit_for_bit() -> None:
    problem, v_init = random_problem(5, 25.0, "rotor", seed=5)
    cfg = ILQRConfig()
    batch = numba_backend.solve(problem, v_init, cfg)
    for b in range(5):
        one = numba_backend.solve(
            select_problems(problem, [b]), v_init[:, b : b + 1].contiguous(), cfg
        )
        assert torch.equal(one.x[:, 0], batch.x[:, b])
        assert torch.equal(one.v[:, 0], batch.v[:, b])
        assert torch.equal(one.side[:, 0], batch.side[:, b])
        assert torch.equal(one.cost[0], batch.cost[b])
        assert one.iterations <= batch.iterations


def test_closed_loop_first_actions_agree(truth: tuple[torch.Tensor, torch.Tensor]) -> None:
    mass, J = truth
    veh = VehicleParams()
    mpcs = [MPC(veh, MPCConfig(backend=b)) for b in ("torch", "numba")]
    xs = [tilted(20.0), tilted(20.0)]
    worst = 0.0
    clamped = 0
    for _ in range(20):
        with torch.no_grad():
            sols = [m(x, mass, J) for m, x in zip(mpcs, xs, strict=True)]
        worst = max(worst, float((sols[0].first_action - sols[1].first_action).abs().max()))
        assert sols[0].iterations == sols[1].iterations
        res = mpcs[1].last_result
        assert res is not None
        clamped += int((res.side != 0).sum())
        xs = [rk4_step(x, s.first_action, mass, J, 0.02) for x, s in zip(xs, sols, strict=True)]
    assert worst <= 1e-8, worst
    assert clamped > 0  # the loop did hit rotor limits
    print(f"closed loop 20 steps: max |Δu₀| = {worst:.1e}")


def test_implicit_gradients_equal_through_both_backends(
    truth: tuple[torch.Tensor, torch.Tensor],
) -> None:
    mass, J = truth
    grads = []
    for backend in ("torch", "numba"):
        mpc = MPC(VehicleParams(), MPCConfig(backend=backend, warm_start=False))
        m = mass.clone().requires_grad_(True)
        Jg = J.clone().requires_grad_(True)
        sol = mpc(tilted(20.0, 2), m, Jg)
        grads.append(torch.autograd.grad(sol.x[:, 1:4].square().sum() + sol.u[:, 0, 1].sum(),
                                         (m, Jg)))  # fmt: skip
    for a, b in zip(*grads, strict=True):
        assert float((a - b).abs().max()) <= 1e-7 * float(a.abs().max())


def test_backend_selection_and_errors(truth: tuple[torch.Tensor, torch.Tensor]) -> None:
    mass, J = truth
    with pytest.raises(ValueError, match="backend"):
        MPCConfig(backend="cuda")  # type: ignore[arg-type]
    mpc = MPC(VehicleParams(), MPCConfig(backend="numba"))
    with pytest.raises(ValueError, match="float64"):
        mpc(tilted(10.0).float(), mass.float(), J.float())
    sol32 = MPC(VehicleParams(), MPCConfig())(tilted(10.0).float(), mass.float(), J.float())
    sol64 = MPC(VehicleParams(), MPCConfig())(tilted(10.0), mass, J)
    assert sol32.u.dtype == torch.float32  # auto falls back to torch
    assert float((sol32.u.double() - sol64.u).abs().max()) < 1e-3


def test_parallel_kernel_equals_serial_and_singles_bit_for_bit() -> None:
    """Threads share out whole problems: the result does not depend on the thread or batch."""
    B = 2 * numba_backend.PARALLEL_MIN_BATCH
    problem, v_init = random_problem(B, 25.0, "rotor", seed=13)
    cfg = ILQRConfig()
    par = numba_backend.solve(problem, v_init, cfg)  # B >= PARALLEL_MIN_BATCH: the prange kernel
    threshold = numba_backend.PARALLEL_MIN_BATCH
    try:
        numba_backend.PARALLEL_MIN_BATCH = B + 1  # same batch through the serial kernel
        ser = numba_backend.solve(problem, v_init, cfg)
    finally:
        numba_backend.PARALLEL_MIN_BATCH = threshold
    for field in ("x", "v", "cost", "converged", "side"):
        assert torch.equal(getattr(par, field), getattr(ser, field)), field
    assert par.iterations == ser.iterations
    assert int((par.side != 0).sum()) > 0
    for b in (0, B // 2, B - 1):
        one = numba_backend.solve(
            select_problems(problem, [b]), v_init[:, b : b + 1].contiguous(), cfg
        )
        assert torch.equal(one.x[:, 0], par.x[:, b])
        assert torch.equal(one.v[:, 0], par.v[:, b])


def test_step_jacobian_has_the_column_structure_the_riccati_pass_assumes() -> None:
    """Position columns of F_x are unit vectors, velocity columns I plus h on the position row."""
    g = torch.Generator().manual_seed(4)
    veh = VehicleParams()
    J = np.array(veh.inertia_kgm2)
    Fxu = np.zeros((12, 16))
    for _ in range(5):
        x = (0.5 * torch.randn(12, generator=g, dtype=F64)).numpy()
        u = np.array([15.0, 0.1, -0.2, 0.05]) + 0.1 * np.arange(4)
        fast_step_jacobians(x, u, 1 / veh.mass_kg, J, np.linalg.inv(J), 9.81, 0.02, Fxu,
                            np.zeros((JAC_ROWS, 16)))  # fmt: skip
        for j in range(3):
            assert np.array_equal(Fxu[:, j], np.eye(12)[j])
            col = np.zeros(12)
            col[j], col[6 + j] = Fxu[j, 6 + j], 1.0
            assert np.array_equal(Fxu[:, 6 + j], col)
            assert abs(Fxu[j, 6 + j] - 0.02) < 1e-15
