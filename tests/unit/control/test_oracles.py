"""The solver against independent solvers: PyPose MPC (unconstrained) and CasADi + IPOPT."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np
import pypose as pp
import torch

from impc.control import MPC, ILQRConfig, MPCConfig
from impc.control.cost import CostWeights
from impc.dynamics.mixer import mixer_matrix
from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.vehicle import VehicleParams

from .conftest import tilted

F64 = torch.float64
N = 20
DT = 0.02
TIGHT = ILQRConfig(tol_step=1e-9, max_iterations=100)


class _Quad(pp.module.NLS):
    def __init__(self, mass: torch.Tensor, inertia: torch.Tensor) -> None:
        super().__init__()
        self.mass, self.inertia = mass, inertia

    def state_transition(self, state, input, t=None):  # type: ignore[no-untyped-def]
        return rk4_step(state.clone(), input, self.mass, self.inertia, DT)

    def observation(self, state, input, t=None):  # type: ignore[no-untyped-def]
        return state


def test_matches_pypose_unconstrained(
    vehicle: VehicleParams, truth: tuple[torch.Tensor, torch.Tensor]
) -> None:
    mass, J = truth
    # PyPose has no terminal cost: use Q_N = 0 and the same stage weights.
    cfg = MPCConfig(limits="none", weights=CostWeights(terminal_factor=0.0), solver=TIGHT)
    x0 = tilted(10.0)
    ours = MPC(vehicle, cfg)(x0, mass, J)
    Q = cfg.weights.stage_matrix(F64)
    mu_ref = torch.zeros(16, dtype=F64)
    mu_ref[12] = vehicle.hover_thrust_n
    Qpp = (2.0 * Q).expand(1, N, 16, 16)
    ppp = (-2.0 * Q @ mu_ref).expand(1, N, 16)
    system = _Quad(mass, J)
    system.jacargs = {"vectorize": True, "strategy": "reverse-mode", "create_graph": True}
    stepper = pp.utils.ReduceToBason(steps=12)
    solver = pp.module.MPC(system, Qpp, ppp, N, stepper=stepper)
    u_init = mu_ref[12:].expand(1, N, 4).clone()
    _, u_pp, _ = solver(DT, x0, u_init=u_init)
    err = float((u_pp.detach() - ours.u).abs().max())
    assert err < 1e-6, err
    print(f"PyPose max |Δu*| = {err:.2e}")


def _casadi_solve(
    vehicle: VehicleParams, x0: np.ndarray, weights: CostWeights
) -> tuple[np.ndarray, np.ndarray]:
    """Multiple shooting on the same RK4 model, rotor-thrust box, same cost."""
    m, g = vehicle.mass_kg, vehicle.gravity_m_s2
    Jm = ca.DM(np.array(vehicle.inertia_kgm2))
    Jinv = ca.inv(Jm)
    M = ca.DM(mixer_matrix(vehicle).numpy())

    def f(x: ca.MX, u: ca.MX) -> ca.MX:
        phi, th, psi = x[3], x[4], x[5]
        w = x[9:12]
        p, q, r = w[0], w[1], w[2]
        ed = ca.vertcat(
            p + (ca.sin(phi) * q + ca.cos(phi) * r) * ca.tan(th),
            ca.cos(phi) * q - ca.sin(phi) * r,
            (ca.sin(phi) * q + ca.cos(phi) * r) / ca.cos(th),
        )
        zb = ca.vertcat(
            ca.cos(psi) * ca.sin(th) * ca.cos(phi) + ca.sin(psi) * ca.sin(phi),
            ca.sin(psi) * ca.sin(th) * ca.cos(phi) - ca.cos(psi) * ca.sin(phi),
            ca.cos(th) * ca.cos(phi),
        )
        acc = u[0] / m * zb - ca.vertcat(0, 0, g)
        wd = Jinv @ (u[1:4] - ca.cross(w, Jm @ w))
        return ca.vertcat(x[6:9], ed, acc, wd)

    def rk4(x: ca.MX, u: ca.MX) -> ca.MX:
        k1 = f(x, u)
        k2 = f(x + DT / 2 * k1, u)
        k3 = f(x + DT / 2 * k2, u)
        k4 = f(x + DT * k3, u)
        return x + DT / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    Q = weights.stage_matrix(F64).numpy()
    QN = weights.terminal_matrix(F64).numpy()
    uref = np.array([vehicle.hover_thrust_n, 0, 0, 0])
    opti = ca.Opti()
    X = opti.variable(12, N + 1)
    Fr = opti.variable(4, N)
    opti.subject_to(X[:, 0] == x0)
    cost = 0
    for k in range(N):
        u = M @ Fr[:, k]
        opti.subject_to(X[:, k + 1] == rk4(X[:, k], u))
        d = ca.vertcat(X[:, k], u - uref)
        cost += ca.mtimes([d.T, Q, d])
    cost += ca.mtimes([X[:, N].T, QN, X[:, N]])
    opti.subject_to(opti.bounded(vehicle.rotor_thrust_min_n, Fr, vehicle.rotor_thrust_max_n))
    opti.minimize(cost)
    opti.set_initial(Fr, vehicle.hover_thrust_n / 4)
    opti.solver("ipopt", {"print_time": False}, {"print_level": 0, "tol": 1e-12, "sb": "yes"})
    sol = opti.solve()
    return np.asarray(sol.value(Fr)).T, np.asarray(sol.value(X)).T


def test_matches_casadi_with_active_limits(
    vehicle: VehicleParams, truth: tuple[torch.Tensor, torch.Tensor]
) -> None:
    mass, J = truth
    cfg = MPCConfig(limits="rotor", solver=TIGHT)
    x0 = tilted(20.0)
    ours = MPC(vehicle, cfg)(x0, mass, J)
    f_ca, _ = _casadi_solve(vehicle, x0[0].numpy(), cfg.weights)
    f_ours = ours.rotor_thrust_n[0].numpy()
    n_active = int(((f_ours < 1e-9) | (f_ours > vehicle.rotor_thrust_max_n - 1e-9)).sum())
    assert n_active >= 4
    err = float(np.abs(f_ca - f_ours).max())
    assert err < 1e-4, err
    assert math.isfinite(float(ours.cost[0]))
    print(f"CasADi/IPOPT max |Δf*| = {err:.2e} N with {n_active} active bounds")
