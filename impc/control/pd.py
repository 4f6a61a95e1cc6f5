"""A geometric PD attitude controller: the simple baseline ``simulate`` flies before the MPC.

``τ = J (−k_p e_R − k_d ω)`` with the SO(3) attitude error ``e_R = ½ vee(R_dᵀR − RᵀR_d)``
(Lee, Leok, McClamroch 2010) and a collective thrust that holds altitude,
``T = m g / (cos φ cos θ)`` (clipped at a 60° tilt). The desired attitude is level, yaw 0.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from impc.dynamics.rotation import euler_to_matrix
from impc.dynamics.vehicle import VehicleParams


class PDAttitudeController:
    """PD on SO(3) toward hover, using the vehicle's (assumed) mass and inertia.

    Args:
        vehicle: the parameters the controller believes (mass, inertia).
        natural_freq_rad_s: closed-loop natural frequency ω_n of each axis, rad/s.
        damping_ratio: ζ of each axis.
    """

    def __init__(
        self, vehicle: VehicleParams, natural_freq_rad_s: float = 12.0, damping_ratio: float = 0.9
    ) -> None:
        if natural_freq_rad_s <= 0 or damping_ratio <= 0:
            raise ValueError("natural_freq_rad_s and damping_ratio must be positive")
        self.vehicle = vehicle
        self.kp = natural_freq_rad_s**2
        self.kd = 2.0 * damping_ratio * natural_freq_rad_s
        self.J = torch.tensor(vehicle.inertia_kgm2, dtype=torch.float64)

    def reset(self, batch: int) -> None:
        """Stateless: nothing to reset."""

    def __call__(self, t_s: float, x_est: Tensor) -> Tensor:
        """Wrench ``[T, τ]`` (B, 4) from estimates (B, 12)."""
        # x_est: (B, 12)
        R = euler_to_matrix(x_est[:, 3:6])
        E = R - R.transpose(-1, -2)
        e_R = 0.5 * torch.stack((E[:, 2, 1], E[:, 0, 2], E[:, 1, 0]), -1)
        omega = x_est[:, 9:12]
        alpha = -self.kp * e_R - self.kd * omega
        tau = alpha @ self.J.to(x_est.dtype).T + torch.linalg.cross(omega, omega @ self.J.T)
        cos_tilt = torch.clamp(R[:, 2, 2], min=math.cos(math.radians(60.0)))
        thrust = self.vehicle.hover_thrust_n / cos_tilt
        return torch.cat((thrust.unsqueeze(-1), tau), -1)


__all__ = ["PDAttitudeController"]
