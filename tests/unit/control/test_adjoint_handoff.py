"""What the numba solve hands to the numba adjoint, and the adjoint where it has no solution."""

from __future__ import annotations

import numpy as np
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
        # the handed linearisation is what the adjoint reads where fresh, and only there
        blank = Solved(packed, kernel._replace(Fxv=np.zeros_like(kernel.Fxv)))
        read = not torch.equal(adjoint_arrays(*args, blank)[2], again[2])
        assert read == (max_iterations == 50)
    assert run_kernel(packed)[1].Fxv.shape[0] == 0  # nothing kept unless asked


def test_where_the_exact_hessian_is_indefinite_the_adjoint_is_gauss_newton(
    vehicle: VehicleParams,
) -> None:
    """Stopped after two iterations, the exact Hessian of problems 2 and 4 is indefinite on
    the free controls: their gradients are the Gauss–Newton ones (``exact_hessian=False``),
    bit for bit in numba, the others the exact ones; the torch reference agrees, and a rerun
    gives the same bits (they were read from uninitialised gains)."""
    x = _states(6, seed=1)
    bad = torch.tensor([False, False, True, False, True, False])
    grads = {}
    for backend, exact, run in (
        ("numba", True, 0), ("numba", True, 1), ("numba", False, 0), ("torch", True, 0),
    ):  # fmt: skip
        cfg = MPCConfig(
            backend=backend, exact_hessian=exact, warm_start=False,
            solver=ILQRConfig(max_iterations=2),
        )  # fmt: skip
        mass = torch.full((6,), vehicle.mass_kg, dtype=F64, requires_grad=True)
        inertia = torch.tensor(vehicle.inertia_kgm2, dtype=F64).expand(6, 3, 3).clone()
        inertia.requires_grad_(True)
        MPC(vehicle, cfg)(x, mass, inertia).x.square().sum().backward()
        assert mass.grad is not None
        assert inertia.grad is not None
        assert bool(mass.grad.isfinite().all())
        grads[backend, exact, run] = torch.cat((mass.grad[:, None], inertia.grad.flatten(1)), 1)
    exact_nb, gauss_newton = grads["numba", True, 0], grads["numba", False, 0]
    assert torch.equal(exact_nb, grads["numba", True, 1])
    assert torch.equal(exact_nb[bad], gauss_newton[bad])
    assert not bool((exact_nb[~bad] == gauss_newton[~bad]).any())  # the curvature counts
    ref = grads["torch", True, 0]
    assert ((exact_nb - ref).abs().max() / ref.abs().max()).item() <= 1e-10


def test_where_even_gauss_newton_has_no_solution_the_gradient_is_nan(
    vehicle: VehicleParams, truth: tuple[torch.Tensor, torch.Tensor]
) -> None:
    """The last fall-back: with control weights that make every adjoint Q_vv indefinite
    (negative here, for problem 1 only), Gauss–Newton fails too; that problem's outputs are
    NaN, never numbers read from gains left unwritten, and the other problems' are untouched."""
    mpc = MPC(vehicle, MPCConfig(warm_start=False))
    data, static, _ = mpc.prepare(_states(3, seed=5), *truth)
    problem = compact_problem(data, static)
    res, _ = run_kernel(pack(problem, mpc._initial_guess(data, static), ILQRConfig()))
    g = torch.Generator().manual_seed(6)
    gx = torch.randn(res.x.shape, generator=g, dtype=F64)
    gv = torch.randn(res.v.shape, generator=g, dtype=F64)
    N = problem.nu_ref.shape[0]
    C = problem.C.expand(N, 3, 16, 16).clone()  # one weight per stage and problem
    C[:, 1, 12:, 12:] = -C[:, 1, 12:, 12:] - 1e3 * torch.eye(4, dtype=F64)
    broken = problem._replace(C=C)
    for exact in (True, False):
        args = (res.x, res.v, res.side, gx, gv, exact)
        dnu, dlam, theta = adjoint_arrays(broken, *args)
        good = adjoint_arrays(problem, *args)
        assert bool(theta[1].isnan().all())
        assert bool(dnu[1].isnan().all())
        assert bool(dlam[1].isnan().all())
        for a, b in zip((dnu, dlam, theta), good, strict=True):
            assert torch.equal(a[[0, 2]], b[[0, 2]])  # the other problems are their own
            assert bool(b.isfinite().all())
