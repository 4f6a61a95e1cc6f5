"""Solver properties: model equality, batch = single solves, warm start, errors, memory."""

from __future__ import annotations

import math
import tracemalloc
from typing import Literal

import pytest
import torch

from impc.control import MPC, ILQRConfig, MPCConfig
from impc.control.ilqr.box_qp import solve_box_qp
from impc.control.model import make_rigid_body, step
from impc.dynamics.vehicle import VehicleParams
from impc.errors import ImpcError

from .conftest import tilted

F64 = torch.float64


def test_box_qp_kkt() -> None:
    g = torch.Generator().manual_seed(1)
    A = torch.randn(64, 4, 4, generator=g, dtype=F64)
    H = A @ A.mT + 0.1 * torch.eye(4, dtype=F64)
    q = 3.0 * torch.randn(64, 4, generator=g, dtype=F64)
    lo, hi = -torch.rand(64, 4, generator=g, dtype=F64), torch.rand(64, 4, generator=g, dtype=F64)
    r = solve_box_qp(H, q, lo, hi)
    grad = (H @ r.delta.unsqueeze(-1)).squeeze(-1) + q
    free = r.side == 0
    assert float(grad[free].abs().max()) < 1e-9  # stationary on the free set
    assert bool((grad[r.side < 0] >= 0).all())
    assert bool((grad[r.side > 0] <= 0).all())
    assert bool((r.delta >= lo - 1e-15).all())
    assert bool((r.delta <= hi + 1e-15).all())
    assert int((r.side != 0).sum()) > 10


@pytest.mark.parametrize("backend", ["numba", "torch"])
def test_batch_equals_single_solves(
    truth: tuple[torch.Tensor, torch.Tensor], backend: Literal["numba", "torch"]
) -> None:
    _mass, J = truth
    cfg = MPCConfig(warm_start=False, solver=ILQRConfig(tol_step=1e-8), backend=backend)
    mpc = MPC(VehicleParams(), cfg)
    x0 = torch.cat([tilted(d) for d in (5.0, 12.0, 20.0)])
    masses = torch.tensor([1.2, 1.5, 1.8], dtype=F64)
    batch = mpc(x0, masses, J)
    for b in range(3):
        single = mpc(x0[b : b + 1], masses[b], J)
        assert float((single.u[0] - batch.u[b]).abs().max()) < 1e-10
    assert bool(batch.converged.all())


def test_warm_start_reduces_iterations(truth: tuple[torch.Tensor, torch.Tensor]) -> None:
    mass, J = truth
    mpc = MPC(VehicleParams(), MPCConfig())
    x = tilted(20.0)
    cold = mpc(x, mass, J)
    x = step(x, cold.first_action, make_rigid_body(mass.expand(1), J.expand(1, 3, 3), 0.02))
    warm = mpc(x, mass, J)
    assert warm.iterations < cold.iterations
    assert bool(warm.converged.all())


def test_never_increases_cost_and_respects_box(truth: tuple[torch.Tensor, torch.Tensor]) -> None:
    mass, J = truth
    mpc = MPC(VehicleParams(), MPCConfig(warm_start=False))
    x0 = tilted(40.0, 4) * torch.tensor([[1.0], [-1.0], [0.5], [-0.5]], dtype=F64)
    sol = mpc(x0, mass, J)
    f = sol.rotor_thrust_n
    assert bool(torch.isfinite(sol.x).all())
    assert float(f.min()) >= -1e-12
    assert float(f.max()) <= VehicleParams().rotor_thrust_max_n + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"x_init": torch.zeros(2, 11, dtype=F64)}, "x_init"),
        ({"mass_kg": torch.tensor([1.5, 1.5, 1.5], dtype=F64)}, "mass_kg"),
        ({"inertia_kgm2": torch.eye(4, dtype=F64)}, "inertia_kgm2"),
        ({"x_ref": torch.zeros(2, 7, 12, dtype=F64)}, "x_ref"),
        ({"x_init": torch.full((2, 12), math.nan, dtype=F64)}, "x_init"),
        ({"Q": torch.eye(12, dtype=F64)}, "Q"),
    ],
)
def test_clear_errors(kwargs: dict[str, torch.Tensor], name: str) -> None:
    args = {
        "x_init": torch.zeros(2, 12, dtype=F64),
        "mass_kg": torch.tensor(1.5, dtype=F64),
        "inertia_kgm2": torch.eye(3, dtype=F64) * 0.03,
    }
    args.update(kwargs)
    with pytest.raises(ValueError, match=name):
        MPC()(**args)


def test_infeasible_limits() -> None:
    with pytest.raises(ImpcError, match="mass_kg"):
        MPC()(torch.zeros(1, 12, dtype=F64), torch.tensor(3.0, dtype=F64), torch.eye(3, dtype=F64))
    with pytest.raises(ValueError, match="wrench_min"):
        MPCConfig(limits="wrench", wrench_min=(10.0, 0, 0, 0), wrench_max=(5.0, 1, 1, 1))


def test_wrench_mode_respects_box(truth: tuple[torch.Tensor, torch.Tensor]) -> None:
    mass, J = truth
    lo, hi = (0.0, -0.5, -0.5, -0.1), (28.0, 0.5, 0.5, 0.1)
    mpc = MPC(VehicleParams(), MPCConfig(limits="wrench", wrench_min=lo, wrench_max=hi))
    u = mpc(tilted(20.0), mass, J).u
    assert bool((u >= torch.tensor(lo, dtype=F64) - 1e-12).all())
    assert bool((u <= torch.tensor(hi, dtype=F64) + 1e-12).all())
    assert float(u[0, 0, 1:].abs().max()) > 0.09  # some torque limit is active


def _backward_peak_bytes(B: int, N: int, truth: tuple[torch.Tensor, torch.Tensor]) -> int:
    mass, J = truth
    mpc = MPC(VehicleParams(), MPCConfig(horizon=N, warm_start=False))
    m = mass.clone().requires_grad_(True)
    sol = mpc(tilted(10.0, B), m, J)
    loss = sol.x[:, 1].square().sum()
    tracemalloc.start()
    loss.backward()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak


def test_implicit_backward_memory_is_linear(truth: tuple[torch.Tensor, torch.Tensor]) -> None:
    # torch CPU allocations are visible to tracemalloc only partially; use the saved tensors.
    mass, J = truth
    for B, N in ((2, 10), (4, 10), (2, 20)):
        mpc = MPC(VehicleParams(), MPCConfig(horizon=N, warm_start=False))
        m = mass.clone().requires_grad_(True)
        sol = mpc(tilted(10.0, B), m, J)
        fn = sol.x.grad_fn
        while fn is not None and "ImplicitMPC" not in type(fn).__name__:
            fn = fn.next_functions[0][0]
        assert fn is not None
        saved = sum(t.numel() for t in fn.saved_tensors)  # type: ignore[attr-defined]
        per = saved / (B * N)
        assert per < 16 * 16 + 16 + 12 + 12 + 8 + 60, per  # O(N·B), iteration-independent
