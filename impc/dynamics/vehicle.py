"""Vehicle description: rigid-body parameters and the X-configuration rotor layout.

Defaults are 3DR Iris class, from PX4's Gazebo ``iris`` model (``Tools/simulation/gazebo``
``models/iris/iris.sdf``): mass 1.5 kg, inertia diag(0.029125, 0.029125, 0.055225) kg·m²,
rotor hubs at (±0.13, ±0.22) m (arm length 0.2555 m, 59.4° from the body x axis),
motor constant 5.84e-6 N/(rad/s)² with a 1100 rad/s speed limit (7.07 N per rotor) and a
moment constant of 0.06 m (yaw reaction torque per newton of thrust).

The motor time constant and the control delay default to 0: the Iris of the default study is
flown without either (the paper's simulator has neither). A vehicle that has them (a twin, a
vehicle file) records them in its dump; at 0 they are left out of it, so the Iris's dump (the
``vehicle`` of every generated flight's metadata) is the one it always was.
"""

from __future__ import annotations

import math
from typing import Any

from pydantic import Field, SerializerFunctionWrapHandler, model_serializer, model_validator

from impc.config import StrictConfig
from impc.dynamics.state import GRAVITY_M_S2

IRIS_MASS_KG = 1.5
IRIS_INERTIA_DIAG_KGM2 = (0.029125, 0.029125, 0.055225)
IRIS_ARM_LENGTH_M = math.hypot(0.13, 0.22)
IRIS_ARM_ANGLE_RAD = math.atan2(0.22, 0.13)
IRIS_ROTOR_THRUST_MAX_N = 5.84e-6 * 1100.0**2
IRIS_YAW_MOMENT_COEFF_M = 0.06


_ACTUATION = ("motor_time_constant_s", "control_delay_s")
"""The fields a dump leaves out at 0 (module docstring)."""


def _check_inertia(name: str, inertia: tuple[tuple[float, float, float], ...]) -> None:
    """Raise if ``inertia`` is not a symmetric positive-definite 3x3 matrix."""
    if len(inertia) != 3 or any(len(row) != 3 for row in inertia):
        raise ValueError(f"{name}: inertia must be 3x3, got {inertia!r}")
    flat = [v for row in inertia for v in row]
    if not all(math.isfinite(v) for v in flat):
        raise ValueError(f"{name}: inertia has non-finite entries: {inertia!r}")
    for i in range(3):
        for j in range(i + 1, 3):
            if abs(inertia[i][j] - inertia[j][i]) > 1e-12 * max(1.0, abs(inertia[i][j])):
                raise ValueError(f"{name}: inertia is not symmetric: {inertia!r}")
    # Sylvester's criterion: all leading principal minors positive.
    a = inertia
    m1 = a[0][0]
    m2 = a[0][0] * a[1][1] - a[0][1] * a[1][0]
    m3 = (
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
        - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
        + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    )
    if not (m1 > 0 and m2 > 0 and m3 > 0):
        raise ValueError(f"{name}: inertia is not positive definite: {inertia!r}")


def diag_inertia(diag_kgm2: tuple[float, float, float]) -> tuple[tuple[float, float, float], ...]:
    """Return a 3x3 inertia tuple with ``diag_kgm2`` on its diagonal."""
    jx, jy, jz = diag_kgm2
    return ((jx, 0.0, 0.0), (0.0, jy, 0.0), (0.0, 0.0, jz))


class VehicleParams(StrictConfig):
    """A quadrotor: rigid body plus X-configuration rotors.

    Rotor i sits at angle ``±arm_angle_rad`` (and ``π ∓ arm_angle_rad``) from body x in the
    body x-y plane; spin directions alternate so that the reaction torques cancel in hover.

    Attributes:
        mass_kg: total mass, kg (> 0).
        inertia_kgm2: 3x3 inertia about the centre of mass in body FLU axes, kg·m² (SPD).
        arm_length_m: distance from the centre of mass to each rotor hub, m.
        arm_angle_rad: angle of the front rotors from the body x axis, rad (π/4 = square X).
        rotor_thrust_min_n: lowest thrust a rotor delivers, N.
        rotor_thrust_max_n: highest thrust a rotor delivers, N.
        yaw_moment_coeff_m: reaction torque about body z per newton of rotor thrust, m.
        gravity_m_s2: gravitational acceleration, m/s².
        motor_time_constant_s: first-order lag of each rotor's thrust, s (0: none).
        control_delay_s: delay from a command to the rotors, s (0: none).
    """

    mass_kg: float = IRIS_MASS_KG
    inertia_kgm2: tuple[tuple[float, float, float], ...] = Field(
        default_factory=lambda: diag_inertia(IRIS_INERTIA_DIAG_KGM2)
    )
    arm_length_m: float = IRIS_ARM_LENGTH_M
    arm_angle_rad: float = IRIS_ARM_ANGLE_RAD
    rotor_thrust_min_n: float = 0.0
    rotor_thrust_max_n: float = IRIS_ROTOR_THRUST_MAX_N
    yaw_moment_coeff_m: float = IRIS_YAW_MOMENT_COEFF_M
    gravity_m_s2: float = GRAVITY_M_S2
    motor_time_constant_s: float = 0.0
    control_delay_s: float = 0.0

    @model_validator(mode="after")
    def _physical(self) -> VehicleParams:
        if not (math.isfinite(self.mass_kg) and self.mass_kg > 0):
            raise ValueError(f"mass_kg must be positive and finite, got {self.mass_kg}")
        _check_inertia("inertia_kgm2", self.inertia_kgm2)
        if not (math.isfinite(self.arm_length_m) and self.arm_length_m > 0):
            raise ValueError(f"arm_length_m must be positive, got {self.arm_length_m}")
        if not 0 < self.arm_angle_rad < math.pi / 2:
            raise ValueError(f"arm_angle_rad must lie in (0, π/2), got {self.arm_angle_rad}")
        if not 0 <= self.rotor_thrust_min_n < self.rotor_thrust_max_n:
            raise ValueError(
                "rotor_thrust_max_n: rotor thrust limits need "
                "0 <= rotor_thrust_min_n < rotor_thrust_max_n, got "
                f"{self.rotor_thrust_min_n}, {self.rotor_thrust_max_n}"
            )
        if not (math.isfinite(self.yaw_moment_coeff_m) and self.yaw_moment_coeff_m > 0):
            raise ValueError(f"yaw_moment_coeff_m must be positive, got {self.yaw_moment_coeff_m}")
        if self.rotor_thrust_max_n * 4 <= self.mass_kg * self.gravity_m_s2:
            raise ValueError(
                "rotor_thrust_max_n: four rotors cannot lift the vehicle "
                f"({4 * self.rotor_thrust_max_n:.2f} N < {self.mass_kg * self.gravity_m_s2:.2f} N)"
            )
        for name in _ACTUATION:
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        return self

    @model_serializer(mode="wrap")
    def _dump(self, handler: SerializerFunctionWrapHandler) -> dict[str, Any]:
        """The fields, less a motor lag or a control delay of 0 (module docstring)."""
        d: dict[str, Any] = handler(self)
        for name in _ACTUATION:
            if getattr(self, name) == 0.0:
                d.pop(name, None)
        return d

    @property
    def hover_thrust_n(self) -> float:
        """Collective thrust that balances gravity, N."""
        return self.mass_kg * self.gravity_m_s2

    def scaled(self, mass_factor: float, inertia_factor: float) -> VehicleParams:
        """Return a copy with mass and inertia multiplied (e.g. 1.5 for a +50 % guess)."""
        inertia = tuple(
            (r[0] * inertia_factor, r[1] * inertia_factor, r[2] * inertia_factor)
            for r in self.inertia_kgm2
        )
        return self.with_rigid_body(self.mass_kg * mass_factor, inertia)

    def with_rigid_body(
        self, mass_kg: float, inertia_kgm2: tuple[tuple[float, float, float], ...]
    ) -> VehicleParams:
        """A copy with another mass (kg) and inertia (kg·m²), validated; rotors unchanged."""
        return type(self)(**{**dict(self), "mass_kg": mass_kg, "inertia_kgm2": inertia_kgm2})


__all__ = ["VehicleParams", "diag_inertia"]
