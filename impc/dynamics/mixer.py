"""X-configuration mixer between the four rotor thrusts and ``[T, τ_x, τ_y, τ_z]``.

Rotor order and spin follow PX4's quadrotor X: 0 front-right (CCW), 1 rear-left (CCW),
2 front-left (CW), 3 rear-right (CW), seen from above. In body FLU a rotor at ``(x, y)``
with thrust ``f`` along ``+z_B`` adds ``τ_x = y f`` and ``τ_y = −x f``; a rotor spinning CCW
(positive about ``+z_B``) pushes back on the body with ``τ_z = −k f`` (``k`` the yaw-moment
coefficient, m), a CW rotor with ``+k f``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor

from impc.dynamics.vehicle import VehicleParams

# PX4 quad X: rotor directions (+1 = CCW seen from above).
_SPIN_CCW = (1.0, 1.0, -1.0, -1.0)


def rotor_positions_m(vehicle: VehicleParams) -> list[tuple[float, float]]:
    """Hub positions ``(x, y)`` in body FLU for rotors 0..3, m."""
    a = vehicle.arm_length_m
    cx, sy = a * math.cos(vehicle.arm_angle_rad), a * math.sin(vehicle.arm_angle_rad)
    return [(cx, -sy), (-cx, sy), (cx, sy), (-cx, -sy)]


def mixer_matrix(vehicle: VehicleParams, dtype: torch.dtype = torch.float64) -> Tensor:
    """The 4x4 matrix ``M`` with ``[T, τ] = M f`` for rotor thrusts ``f`` (N)."""
    rows = [[1.0] * 4, [], [], []]
    for (x, y), spin in zip(rotor_positions_m(vehicle), _SPIN_CCW, strict=True):
        rows[1].append(y)
        rows[2].append(-x)
        rows[3].append(-spin * vehicle.yaw_moment_coeff_m)
    return torch.tensor(rows, dtype=dtype)


def _apply(matrix: Tensor, x: Tensor) -> Tensor:
    """``matrix @ x`` over the last axis, as explicit elementwise sums.

    Batched ``@`` may pick a different BLAS kernel for a different batch size and round
    differently; this form gives every row the same arithmetic, whatever the batch.
    """
    # matrix: (4, 4); x: (..., 4)
    m = matrix.to(x.dtype)
    out = x[..., 0:1] * m[:, 0]
    for j in range(1, m.shape[1]):
        out = out + x[..., j : j + 1] * m[:, j]
    return out


class Mixer:
    """Maps rotor thrusts to ``[T, τ]`` and back, and saturates what the rotors can deliver."""

    def __init__(self, vehicle: VehicleParams, dtype: torch.dtype = torch.float64) -> None:
        self.vehicle = vehicle
        self.matrix = mixer_matrix(vehicle, dtype)
        self.inverse = torch.linalg.inv(self.matrix)
        self.f_min_n = vehicle.rotor_thrust_min_n
        self.f_max_n = vehicle.rotor_thrust_max_n

    def to_wrench(self, rotor_thrust_n: Tensor) -> Tensor:
        """Rotor thrusts (..., 4) N -> ``[T, τ]`` (..., 4)."""
        return _apply(self.matrix, rotor_thrust_n)

    def to_rotors(self, wrench: Tensor) -> Tensor:
        """``[T, τ]`` (..., 4) -> rotor thrusts (..., 4) N (unsaturated)."""
        return _apply(self.inverse, wrench)

    def saturate(self, wrench: Tensor) -> Tensor:
        """The ``[T, τ]`` the rotors actually deliver: per-rotor thrust clipped to its limits."""
        f = self.to_rotors(wrench).clamp(self.f_min_n, self.f_max_n)
        return self.to_wrench(f)


__all__ = ["Mixer", "mixer_matrix", "rotor_positions_m"]
