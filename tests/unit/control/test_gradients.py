"""Gradients of the MPC solution against central finite differences (the bar: ≤ 1 %)."""

from __future__ import annotations

import pytest
import torch

from impc.control import MPC, GradMode, ILQRConfig, MPCConfig
from impc.dynamics.vehicle import VehicleParams

from .conftest import tilted

F64 = torch.float64
TIGHT = ILQRConfig(tol_step=1e-9, max_iterations=100)


def _theta(vehicle: VehicleParams) -> torch.Tensor:
    J = vehicle.inertia_kgm2
    return torch.tensor([vehicle.mass_kg, J[0][0], J[1][1], J[2][2]], dtype=F64)


def _errors(mode: GradMode, deg: float, limits: str, vehicle: VehicleParams) -> tuple[float, ...]:
    mpc = MPC(vehicle, MPCConfig(grad_mode=mode, limits=limits, warm_start=False, solver=TIGHT))  # type: ignore[arg-type]
    x0 = tilted(deg)
    th0 = _theta(vehicle)

    def solve(th: torch.Tensor):  # type: ignore[no-untyped-def]
        return mpc(x0, th[0], torch.diag(th[1:]))

    with torch.no_grad():
        base = solve(th0)
    x_target = base.x[:, 1] + 0.01 * torch.linspace(-1.0, 1.0, 12, dtype=F64)
    f = base.rotor_thrust_n[0]
    n_active = int(((f <= 1e-9) | (f >= vehicle.rotor_thrust_max_n - 1e-9)).sum())

    def U(sol) -> torch.Tensor:  # type: ignore[no-untyped-def]  # noqa: N802
        return ((sol.x[:, 1] - x_target) ** 2).sum()

    th = th0.clone().requires_grad_(True)
    sol = solve(th)
    (gU,) = torch.autograd.grad(U(sol), th, retain_graph=True)
    gu = torch.stack(
        [torch.autograd.grad(sol.u[0, 0, i], th, retain_graph=True)[0] for i in range(4)]
    )
    fdU = torch.zeros(4, dtype=F64)
    fdu = torch.zeros(4, 4, dtype=F64)
    with torch.no_grad():
        for j in range(4):
            e = torch.zeros(4, dtype=F64)
            e[j] = 1e-6 * th0[j]
            sp, sm = solve(th0 + e), solve(th0 - e)
            fdU[j] = (U(sp) - U(sm)) / (2 * e[j])
            fdu[:, j] = (sp.u[0, 0] - sm.u[0, 0]) / (2 * e[j])
    errU = float(((gU - fdU).abs() / fdU.abs()).max())
    erru = float(((gu - fdu).norm(dim=0) / fdu.norm(dim=0)).max())
    return errU, erru, float(n_active)


@pytest.mark.parametrize("deg", [10.0, 20.0])
@pytest.mark.parametrize("limits", ["none", "rotor"])
def test_implicit_matches_finite_differences(
    deg: float, limits: str, vehicle: VehicleParams
) -> None:
    errU, erru, n_active = _errors(GradMode.IMPLICIT, deg, limits, vehicle)
    if limits == "rotor":
        assert n_active >= 4  # the case has active rotor limits
    assert errU < 1e-2, errU
    assert erru < 1e-2, erru
    print(f"IMPLICIT {deg}° {limits}: dU rel {errU:.1e}, du0 rel {erru:.1e}, active {n_active}")


@pytest.mark.slow
@pytest.mark.parametrize("mode", [GradMode.K_STEP, GradMode.UNROLL])
def test_other_modes_match_finite_differences(mode: GradMode, vehicle: VehicleParams) -> None:
    errU, erru, _ = _errors(mode, 10.0, "rotor", vehicle)
    assert errU < 1e-2
    assert erru < 1e-2


@pytest.mark.slow
def test_one_step_is_only_approximate(vehicle: VehicleParams) -> None:
    # One Gauss–Newton pass misses (I − ∂Φ/∂τ)⁻¹: measured > 10 % off here, documented.
    errU, erru, _ = _errors(GradMode.ONE_STEP, 10.0, "rotor", vehicle)
    assert max(errU, erru) > 0.1


@pytest.mark.slow
def test_gradients_reach_state_weights_and_reference(
    vehicle: VehicleParams, truth: tuple[torch.Tensor, torch.Tensor]
) -> None:
    mass, J = truth
    mpc = MPC(vehicle, MPCConfig(warm_start=False, solver=TIGHT))
    x0 = tilted(10.0).requires_grad_(True)
    Q = mpc.config.weights.stage_matrix(F64).clone().requires_grad_(True)
    p = torch.zeros(16, dtype=F64, requires_grad=True)
    sol = mpc(x0, mass, J, Q=Q, p=p)
    loss = sol.u[0, 0, 1]
    gx, gQ, gp = torch.autograd.grad(loss, (x0, Q, p))
    h = 1e-6
    with torch.no_grad():
        e = torch.zeros_like(p)
        e[3] = h
        fd_p = (
            mpc(x0, mass, J, Q=Q, p=p + e).u[0, 0, 1] - mpc(x0, mass, J, Q=Q, p=p - e).u[0, 0, 1]
        ) / (2 * h)
        ex = torch.zeros_like(x0)
        ex[0, 3] = h
        fd_x = (
            mpc(x0 + ex, mass, J, Q=Q, p=p).u[0, 0, 1] - mpc(x0 - ex, mass, J, Q=Q, p=p).u[0, 0, 1]
        ) / (2 * h)
    assert abs(float(gp[3] - fd_p)) <= 1e-2 * abs(float(fd_p))
    assert abs(float(gx[0, 3] - fd_x)) <= 1e-2 * abs(float(fd_x))
    assert torch.isfinite(gQ).all()
