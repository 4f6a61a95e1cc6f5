"""The MPC as a closed-loop controller: estimate in, first action out, warm-started.

This is the controller of the IMU+MPC family: :class:`MPCController` holds the dynamics
parameters the controller *believes* (the initial guess, or learned ones) and implements the
simulator's ``Controller`` protocol.

In closed loop every call solves the same hover problem but for the current state; the
module re-solves its packed problem for it where the numba solver runs
(:mod:`impc.control.hover_pack`), so a call costs little more than the warm kernel.
"""

from __future__ import annotations

import torch
from torch import Tensor

from impc.control.mpc import MPC, MPCConfig, MPCSolution
from impc.dynamics.vehicle import VehicleParams


class MPCController:
    """Receding-horizon MPC toward hover with the believed mass and inertia.

    Args:
        vehicle: the believed vehicle (its mass and inertia go into the model; its rotor
            layout and limits into the constraints).
        config: MPC settings (horizon, dt, weights, limits).
    """

    def __init__(self, vehicle: VehicleParams, config: MPCConfig | None = None) -> None:
        self.vehicle = vehicle
        self.mpc = MPC(vehicle, config)
        self.mass_kg = torch.tensor(vehicle.mass_kg, dtype=torch.float64)
        self.inertia_kgm2 = torch.tensor(vehicle.inertia_kgm2, dtype=torch.float64)

    def reset(self, batch: int) -> None:
        """Drop the warm start (a new batch of flights)."""
        self.mpc.reset()

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """First optimal wrench ``[T, τ]`` (B, 4) from the estimates (B, 12).

        A call with another batch size than the last one starts cold (``MPC`` warm-starts
        only a batch of the same size).
        """
        with torch.no_grad():
            sol: MPCSolution = self.mpc(x_est.to(torch.float64), self.mass_kg, self.inertia_kgm2)
        return sol.first_action


__all__ = ["MPCController"]
