"""Shared fixtures for the MPC tests."""

from __future__ import annotations

import math

import pytest
import torch

from impc.control.cost import CostWeights
from impc.control.mpc import hover_reference
from impc.control.problem import OCPData, OCPStatic, Problem, build_problem
from impc.dynamics.mixer import mixer_matrix
from impc.dynamics.vehicle import VehicleParams

F64 = torch.float64


@pytest.fixture(scope="session")
def vehicle() -> VehicleParams:
    """Iris defaults."""
    return VehicleParams()


@pytest.fixture(scope="session")
def truth(vehicle: VehicleParams) -> tuple[torch.Tensor, torch.Tensor]:
    """True mass () and inertia (3, 3), float64."""
    return (
        torch.tensor(vehicle.mass_kg, dtype=F64),
        torch.tensor(vehicle.inertia_kgm2, dtype=F64),
    )


def tilted(deg: float, batch: int = 1) -> torch.Tensor:
    """(batch, 12) hover state with all three Euler angles at ``deg`` degrees."""
    x = torch.zeros(batch, 12, dtype=F64)
    x[:, 3:6] = math.radians(deg)
    return x


N = 20


def random_problem(
    B: int, deg: float, limits: str, seed: int, random_weights: bool = True
) -> tuple[Problem, torch.Tensor]:
    """B random problems (states up to ``deg``, masses, inertias, weights, references)."""
    g = torch.Generator().manual_seed(seed)
    veh = VehicleParams()
    x0 = torch.zeros(B, 12, dtype=F64)
    x0[:, 3:6] = math.radians(deg) * (2 * torch.rand(B, 3, generator=g, dtype=F64) - 1)
    x0[:, 9:12] = 0.5 * torch.randn(B, 3, generator=g, dtype=F64)
    mass = veh.mass_kg * (0.8 + 0.4 * torch.rand(B, generator=g, dtype=F64))
    J = torch.tensor(veh.inertia_kgm2, dtype=F64) * (0.8 + 0.4 * torch.rand(B, 1, 1, generator=g))
    J = J.to(F64)
    x_ref, u_ref = hover_reference(x0, mass, N, veh.gravity_m_s2)
    Q = CostWeights().stage_matrix(F64).expand(B, N, 16, 16).clone()
    p = torch.zeros(B, N, 16, dtype=F64)
    if random_weights:
        A = 0.3 * torch.randn(B, N, 16, 16, generator=g, dtype=F64)
        Q = Q + A @ A.mT  # still positive definite, now dense
        p = 0.1 * torch.randn(B, N, 16, generator=g, dtype=F64)
        x_ref[..., 3:6] = 0.05 * torch.randn(B, N + 1, 3, generator=g, dtype=F64)
    QN = CostWeights().terminal_matrix(F64).expand(B, 12, 12)
    data = OCPData(x0, mass, J, Q, p, x_ref[:, :N], u_ref, QN, torch.zeros(B, 12, dtype=F64),
                   x_ref[:, -1])  # fmt: skip
    M = mixer_matrix(veh, F64)
    if limits == "rotor":
        lo = torch.full((B, 4), veh.rotor_thrust_min_n, dtype=F64)
        hi = torch.full((B, 4), veh.rotor_thrust_max_n, dtype=F64)
    elif limits == "wrench":
        lo = torch.tensor([0.0, -0.5, -0.5, -0.1], dtype=F64).expand(B, 4)
        hi = torch.tensor([28.0, 0.5, 0.5, 0.1], dtype=F64).expand(B, 4)
        M = torch.eye(4, dtype=F64)
    else:
        lo, hi = torch.full((B, 4), -math.inf, dtype=F64), torch.full((B, 4), math.inf, dtype=F64)
    problem = build_problem(data, OCPStatic(M, lo, hi, 0.02, veh.gravity_m_s2))
    v_init = torch.linalg.solve(M, u_ref.unsqueeze(-1)).squeeze(-1).transpose(0, 1)
    return problem, v_init.contiguous()


def select_problems(problem: Problem, idx: list[int]) -> Problem:
    """Problems ``idx`` of the batch (time-major fields sliced on axis 1)."""
    i = torch.tensor(idx)
    body = problem.body._replace(
        inv_mass=problem.body.inv_mass[i],
        inertia=problem.body.inertia[i],
        inertia_inv=problem.body.inertia_inv[i],
    )
    return problem._replace(
        body=body, x_init=problem.x_init[i], C=problem.C[:, i], c=problem.c[:, i],
        nu_ref=problem.nu_ref[:, i], C_N=problem.C_N[i], c_N=problem.c_N[i],
        x_ref_N=problem.x_ref_N[i], lower=problem.lower[i], upper=problem.upper[i],
    )  # fmt: skip


torch.set_num_threads(1)
