"""What the numba solve hands to the numba adjoint, and the adjoint where it has no solution."""

from __future__ import annotations

import math

import pytest
import torch

from impc.control import MPC, MPCConfig
from impc.control.ilqr.numba_adjoint import Solved, adjoint_arrays
from impc.control.ilqr.numba_backend import compact_problem, pack, run_kernel
from impc.control.settings import ILQRConfig
from impc.dynamics.vehicle import VehicleParams

F64 = torch.float64


def _states(B: int, seed: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    x = torch.zeros(B, 12, dtype=F64)
    x[:, 3:6] = 0.6 * torch.randn(B, 3, generator=g, dtype=F64)
    x[:, 9:12] = torch.randn(B, 3, generator=g, dtype=F64)
    return x


@pytest.mark.parametrize(("B", "max_iterations"), [(1, 50), (6, 50), (6, 1)])
def test_the_solves_last_linearisation_gives_the_adjoints_own_bits(
    vehicle: VehicleParams, truth: tuple[torch.Tensor, torch.Tensor], B: int, max_iterations: int
) -> None:
    """The solve's final ``[F_x | F_v]`` is used where it stopped at its convergence test
    (``fresh``); the gradients equal those of an adjoint that linearises again, to the bit."""
    mpc = MPC(vehicle, MPCConfig(warm_start=False))
    data, static, _ = mpc.prepare(_states(B, seed=3), *truth)
    config = ILQRConfig(max_iterations=max_iterations)
    problem = compact_problem(data, static)
    v_init = mpc._initial_guess(data, static)
    packed = pack(problem, v_init, config)
    res, kernel = run_kernel(packed, keep_jacobians=True)
    if max_iterations == 50:
        assert bool(res.converged.all())
        assert bool(kernel.fresh.all())
    else:  # one step taken and the cap reached: the linearisation is the previous point's
        assert not bool(kernel.fresh.any())
    g = torch.Generator().manual_seed(4)
    gx = torch.randn(res.x.shape, generator=g, dtype=F64)
    gv = torch.randn(res.v.shape, generator=g, dtype=F64)
    for exact in (True, False):
        args = (problem, res.x, res.v, res.side, gx, gv, exact)
        handed = adjoint_arrays(*args, Solved(packed, kernel))
        again = adjoint_arrays(*args)
        for a, b in zip(handed, again, strict=True):
            assert torch.equal(a.nan_to_num(), b.nan_to_num())
            assert torch.equal(a.isnan(), b.isnan())
    assert run_kernel(packed)[1].Fxv.shape[0] == 0  # nothing kept unless asked


def test_no_adjoint_solution_gives_nan_in_both_backends_and_the_same_bits_twice(
    vehicle: VehicleParams,
) -> None:
    """Stopped after two iterations, the exact Hessian of problems 2 and 4 is indefinite on
    the free controls: their gradients are NaN (they were numbers read from uninitialised
    gains), the others finite and the torch reference's."""
    x = _states(6, seed=1)
    grads = []
    for backend in ("numba", "numba", "torch"):
        cfg = MPCConfig(backend=backend, warm_start=False, solver=ILQRConfig(max_iterations=2))
        mass = torch.full((6,), vehicle.mass_kg, dtype=F64, requires_grad=True)
        inertia = torch.tensor(vehicle.inertia_kgm2, dtype=F64).expand(6, 3, 3).clone()
        inertia.requires_grad_(True)
        MPC(vehicle, cfg)(x, mass, inertia).x.square().sum().backward()
        assert mass.grad is not None
        assert inertia.grad is not None
        grads.append((mass.grad, inertia.grad))
    (m_nb, J_nb), (m_again, J_again), (m_torch, J_torch) = grads
    bad = torch.tensor([False, False, True, False, True, False])
    for m, J in grads:
        assert torch.equal(m.isnan(), bad)
        assert torch.equal(J.isnan().flatten(1).all(1), bad)
        assert bool(m[~bad].isfinite().all())
        assert bool(J[~bad].isfinite().all())
    assert torch.equal(m_nb.nan_to_num(), m_again.nan_to_num())
    assert torch.equal(J_nb.nan_to_num(), J_again.nan_to_num())
    for a, b in ((m_nb, m_torch), (J_nb, J_torch)):
        rel = ((a - b)[~bad].abs().max() / b[~bad].abs().max()).item()
        assert math.isfinite(rel)
        assert rel <= 1e-10
