"""Closed-loop sanity: the MPC stabilises the true model from 20° and through a step gust."""

from __future__ import annotations

import math

import torch

from impc.control import MPC, MPCConfig
from impc.dynamics.mixer import Mixer
from impc.dynamics.quadrotor import rk4_step
from impc.dynamics.vehicle import VehicleParams

from .conftest import tilted

F64 = torch.float64
SUBSTEP_S = 0.001
HOLD = 20  # control held for 20 ms (zero-order hold)
RHO, CD, AREA, V_GUST = 1.225, 1.0, 0.05, 20.0


def _gust_force_n() -> float:
    return 0.5 * CD * RHO * AREA * V_GUST**2  # ≈ 12.25 N


def _simulate(
    vehicle: VehicleParams, x0: torch.Tensor, duration_s: float, gust: tuple[float, float] | None
) -> tuple[list[float], list[torch.Tensor], list[torch.Tensor]]:
    """Fine-step RK4 plant; gust (start, end) adds a lateral force and r × F torque."""
    mpc = MPC(vehicle, MPCConfig())
    mass = torch.tensor(vehicle.mass_kg, dtype=F64)
    J = torch.tensor(vehicle.inertia_kgm2, dtype=F64)
    mixer = Mixer(vehicle)
    x = x0.clone()
    times, states, rotors = [], [], []
    F = torch.tensor([_gust_force_n(), 0.0, 0.0], dtype=F64)
    tau_gust = torch.linalg.cross(torch.tensor([0.0, 0.0, 0.05], dtype=F64), F)
    n_ctrl = round(duration_s / (SUBSTEP_S * HOLD))
    for i in range(n_ctrl):
        with torch.no_grad():
            sol = mpc(x, mass, J)
        u = sol.first_action[0]
        rotors.append(mixer.to_rotors(u))
        for j in range(HOLD):
            t = (i * HOLD + j) * SUBSTEP_S
            ue = u.clone()
            if gust is not None and gust[0] <= t < gust[1]:
                # External force enters as extra acceleration; world force -> thrust frame is
                # not needed: add it after the step via an equivalent velocity increment.
                ue[1:4] = ue[1:4] + tau_gust  # body torque (r × F, body axes ≈ world at hover)
                x = rk4_step(x, ue.unsqueeze(0), mass, J, SUBSTEP_S)
                x[:, 6:9] = x[:, 6:9] + F / mass * SUBSTEP_S
            else:
                x = rk4_step(x, ue.unsqueeze(0), mass, J, SUBSTEP_S)
            times.append(t + SUBSTEP_S)
            states.append(x[0].clone())
    return times, states, rotors


def test_settles_from_20_degrees_and_respects_limits(vehicle: VehicleParams) -> None:
    times, states, rotors = _simulate(vehicle, tilted(20.0), 1.0, None)
    err = torch.stack([s[3:6] for s in states]).abs().amax(-1).rad2deg()
    outside = (err > 1.5).nonzero()
    settle = times[int(outside[-1]) + 1] if len(outside) else 0.0
    assert settle < 0.5, f"settling time {settle:.3f} s"
    f = torch.stack(rotors)
    assert float(f.min()) >= vehicle.rotor_thrust_min_n - 1e-9
    assert float(f.max()) <= vehicle.rotor_thrust_max_n + 1e-9
    print(f"settling time from 20°: {settle:.3f} s")


def test_recovers_from_step_gust(vehicle: VehicleParams) -> None:
    x0 = torch.zeros(1, 12, dtype=F64)
    times, states, rotors = _simulate(vehicle, x0, 2.0, (0.2, 0.5))
    att = torch.stack([s[3:6] for s in states]).rad2deg()
    t = torch.tensor(times, dtype=F64)
    peak = float(att.abs().max())
    assert math.isfinite(peak)
    assert peak < 30.0, f"max attitude deviation under gust {peak:.2f}°"
    tail = att[t > 1.7].abs().max()
    assert float(tail) < 1.5, f"attitude after recovery {float(tail):.2f}°"
    f = torch.stack(rotors)
    assert float(f.min()) >= vehicle.rotor_thrust_min_n - 1e-9
    assert float(f.max()) <= vehicle.rotor_thrust_max_n + 1e-9
    print(f"max attitude deviation under gust: {peak:.2f}°, after 1.7 s: {float(tail):.3f}°")
