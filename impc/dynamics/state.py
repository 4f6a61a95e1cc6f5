"""Layout of the 12-value state and 4-value input shared by every component (DESIGN §2).

State ``x = [r_W (3), Θ = (φ, θ, ψ) 3-2-1 Euler (3), v_W (3), ω_B (3)]`` in SI units;
input ``u = [T, τ_x, τ_y, τ_z]`` (N, N·m). World W is ENU (z up), body B is FLU.
"""

from __future__ import annotations

STATE_DIM = 12
INPUT_DIM = 4

POS = slice(0, 3)
"""Position of the centre of mass in W, m."""
EULER = slice(3, 6)
"""Roll φ, pitch θ, yaw ψ (3-2-1 / ZYX intrinsic), rad."""
VEL = slice(6, 9)
"""Velocity of the centre of mass in W, m/s."""
OMEGA = slice(9, 12)
"""Body angular velocity ω_B, rad/s."""

THRUST = 0
"""Index of the collective thrust T (N) in u."""
TORQUE = slice(1, 4)
"""Body torque τ (N·m) in u."""

GRAVITY_M_S2 = 9.80665
"""Standard gravity, m/s²."""

__all__ = [
    "EULER",
    "GRAVITY_M_S2",
    "INPUT_DIM",
    "OMEGA",
    "POS",
    "STATE_DIM",
    "THRUST",
    "TORQUE",
    "VEL",
]
