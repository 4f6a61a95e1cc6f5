r"""Wind gusts and the drag they exert (paper §4.1: ``F = ½ C_d ρ A V²``, ``τ = r × F``).

The force acts on the airspeed of the vehicle, ``V_rel = V_wind − v_W``:

.. math::  F_W = \tfrac12 C_d \rho A \,\lVert V_{rel}\rVert\, V_{rel}, \qquad
           \tau_B = r_{cp} \times (R^\top F_W),

with ``r_cp`` the centre-of-pressure offset from the centre of mass in body axes. Profiles:
an impulse gust (a short burst, blowing against the vehicle's heading), a step gust (held for
``duration_s``, blowing along the heading) and constant wind, as in the paper's experiments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

import numpy as np
from pydantic import model_validator

from impc.arrays import F64
from impc.config import StrictConfig


class AeroParams(StrictConfig):
    """Drag-equation parameters, Iris plausible.

    Attributes:
        drag_coeff: C_d, dimensionless (a bluff quadrotor body with arms and props ≈ 1.0).
        air_density_kg_m3: ρ at sea level, 15 °C (ISA), kg/m³.
        frontal_area_m2: A, the projected area facing the wind, m². 0.08 m² (Iris body, arms,
            gimbal and legs seen side-on) is also the value at which IMU+MPC at the initial
            guess loses control at the paper's breaking speeds (impulse 45, step 35 m/s);
            see docs/SIMULATOR.md.
        cop_offset_m: centre of pressure relative to the centre of mass, body FLU, m (above
            the CoM: rotors and arms sit over the battery, so a gust pitches the nose into it).
        still_air_drag: also apply the drag while no wind blows (on the vehicle's own
            velocity). False (default): drag acts only inside a gust's window, as in the
            paper's simulation (§4.1: drag "for wind disturbance experiments"). With it on,
            the ≈1 m/s climb of a hover flown at the +50 % guess makes a drag torque
            ``r_cp × F`` the rigid-body model lacks and biases the inertia learned from hover
            flights (measured: +5.6/+6.8 % on Jxx/Jyy; docs/TRAINING.md).
    """

    drag_coeff: float = 1.0
    air_density_kg_m3: float = 1.225
    frontal_area_m2: float = 0.08
    cop_offset_m: tuple[float, float, float] = (0.0, 0.0, 0.05)
    still_air_drag: bool = False

    @model_validator(mode="after")
    def _valid(self) -> AeroParams:
        for name in ("drag_coeff", "air_density_kg_m3", "frontal_area_m2"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")
        if len(self.cop_offset_m) != 3 or not all(math.isfinite(c) for c in self.cop_offset_m):
            raise ValueError(f"cop_offset_m must be 3 finite values, got {self.cop_offset_m}")
        return self

    @property
    def drag_gain_kg_m(self) -> float:
        """``½ C_d ρ A``, kg/m: force = gain · |V| V."""
        return 0.5 * self.drag_coeff * self.air_density_kg_m3 * self.frontal_area_m2


class WindKind(StrEnum):
    """Shape of a wind profile in time."""

    NONE = "none"
    CONSTANT = "constant"
    IMPULSE = "impulse"
    STEP = "step"


class WindDirection(StrEnum):
    """Where the wind blows, relative to the vehicle's initial heading (yaw)."""

    AGAINST_HEADING = "against_heading"
    ALONG_HEADING = "along_heading"


@dataclass(frozen=True)
class WindProfile:
    """A wind velocity profile in W.

    Attributes:
        kind: none, constant (whole flight), impulse or step (active on [start_s, start_s +
            duration_s)).
        speed_m_s: wind speed, m/s.
        start_s: onset time, s.
        duration_s: how long an impulse or step lasts, s.
        direction: against or along the initial heading (paper: impulse against, step along).
    """

    kind: WindKind = WindKind.NONE
    speed_m_s: float = 0.0
    start_s: float = 0.0
    duration_s: float = 0.0
    direction: WindDirection = WindDirection.AGAINST_HEADING

    def __post_init__(self) -> None:
        if not (math.isfinite(self.speed_m_s) and self.speed_m_s >= 0):
            raise ValueError(f"wind speed_m_s must be finite and >= 0, got {self.speed_m_s}")
        if not (math.isfinite(self.start_s) and self.start_s >= 0):
            raise ValueError(f"wind start_s must be finite and >= 0, got {self.start_s}")
        if not (math.isfinite(self.duration_s) and self.duration_s >= 0):
            raise ValueError(f"wind duration_s must be finite and >= 0, got {self.duration_s}")

    def window_s(self, flight_duration_s: float) -> tuple[float, float]:
        """``[t_on, t_off)`` in seconds during which the wind blows (empty for NONE)."""
        if self.kind is WindKind.NONE or self.speed_m_s == 0.0:
            return (0.0, 0.0)
        if self.kind is WindKind.CONSTANT:
            return (0.0, flight_duration_s + 1.0)
        return (self.start_s, self.start_s + self.duration_s)

    def velocity_w(self, heading_rad: float) -> F64:
        """Wind velocity vector in W while active, m/s: (3,)."""
        sign = -1.0 if self.direction is WindDirection.AGAINST_HEADING else 1.0
        return sign * self.speed_m_s * np.array([math.cos(heading_rad), math.sin(heading_rad), 0.0])


def drag_wrench(aero: AeroParams, wind_w: F64, velocity_w: F64, R_wb: F64) -> tuple[F64, F64]:
    """Reference (numpy, unbatched) drag force in W and torque in B.

    Args:
        aero: drag parameters.
        wind_w: (3,) wind velocity in W, m/s.
        velocity_w: (3,) vehicle velocity in W, m/s.
        R_wb: (3, 3) body-to-world rotation.

    Returns:
        ``(force_w (3,) N, torque_b (3,) N·m)``.
    """
    v_rel = wind_w - velocity_w
    force_w = aero.drag_gain_kg_m * float(np.linalg.norm(v_rel)) * v_rel
    torque_b = np.cross(np.asarray(aero.cop_offset_m), R_wb.T @ force_w)
    return force_w, torque_b


__all__ = ["AeroParams", "WindDirection", "WindKind", "WindProfile", "drag_wrench"]
