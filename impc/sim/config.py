"""Simulator settings and the description of one flight to fly."""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import StrEnum

from pydantic import Field, model_validator

from impc.config import StrictConfig
from impc.sensors.noise import ImuNoiseParams
from impc.sim.scenario import Scenario
from impc.sim.wind import AeroParams


class SimConfig(StrictConfig):
    """Simulator settings.

    Attributes:
        physics_rate_hz: truth integration rate, Hz (paper: 1 kHz).
        imu_rate_hz: IMU sample rate, Hz (paper: 200 Hz); must divide physics_rate_hz.
        control_rate_hz: control rate, Hz (paper: 50 Hz); must divide imu_rate_hz.
        control_noise_std: σ of the zero-mean Gaussian added to [T, τ] at each physics step,
            N and N·m (paper: 1e-4).
        attitude_noise_std_rad_s2: σ of the zero-mean Gaussian angular acceleration added at
            each physics step, rad/s² (paper: 8.73e-2 "into the attitude at 1 kHz"; the paper
            gives no unit, see docs/SIMULATOR.md for why it is an angular acceleration).
        lost_tilt_deg: tilt beyond which a flight counts as lost control, degrees.
        imu_unit_seed: seed of the IMU unit (its fixed part of the turn-on bias).
        noise_free: switch every noise source off (IMU, input, attitude).
        aero: drag parameters of the wind model.
        imu: IMU noise parameters.
    """

    physics_rate_hz: float = 1000.0
    imu_rate_hz: float = 200.0
    control_rate_hz: float = 50.0
    control_noise_std: float = 1e-4
    attitude_noise_std_rad_s2: float = 8.73e-2
    lost_tilt_deg: float = 60.0
    imu_unit_seed: int = 0
    noise_free: bool = False
    aero: AeroParams = Field(default_factory=AeroParams)
    imu: ImuNoiseParams = Field(default_factory=ImuNoiseParams)

    @model_validator(mode="after")
    def _valid(self) -> SimConfig:
        for name in ("physics_rate_hz", "imu_rate_hz", "control_rate_hz"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be positive, got {v}")
        _ratio("imu_rate_hz", self.physics_rate_hz, self.imu_rate_hz)
        _ratio("control_rate_hz", self.imu_rate_hz, self.control_rate_hz)
        for name in ("control_noise_std", "attitude_noise_std_rad_s2"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v}")
        if not 0 < self.lost_tilt_deg < 180:
            raise ValueError(f"lost_tilt_deg must lie in (0, 180), got {self.lost_tilt_deg}")
        return self

    @property
    def physics_dt_s(self) -> float:
        """Physics step, s."""
        return 1.0 / self.physics_rate_hz

    @property
    def steps_per_imu(self) -> int:
        """Physics steps per IMU sample."""
        return round(self.physics_rate_hz / self.imu_rate_hz)

    @property
    def imu_per_control(self) -> int:
        """IMU samples per control period."""
        return round(self.imu_rate_hz / self.control_rate_hz)


def _ratio(name: str, fast: float, slow: float) -> None:
    r = fast / slow
    if abs(r - round(r)) > 1e-9 or round(r) < 1:
        raise ValueError(f"{name}: {slow} Hz does not divide {fast} Hz")


class NoiseConfig(StrictConfig):
    """The simulator's noise as a params section (paper §4.1); see docs/SIMULATOR.md.

    Section ``generate.noise`` of ``params.yaml``; ``SimConfig(**noise.model_dump())`` is the
    simulator it configures (stage ``train_rounds`` flies with the same one).
    """

    control_noise_std: float = Field(1e-4, ge=0, description="σ added to [T, τ] at 1 kHz")
    attitude_noise_std_rad_s2: float = Field(
        8.73e-2, ge=0, description="σ of the 1 kHz angular-acceleration noise, rad/s²"
    )
    imu_unit_seed: int = Field(0, description="seed of the IMU unit (fixed turn-on bias part)")
    noise_free: bool = Field(False, description="switch every noise source off")


@dataclass(frozen=True)
class FlightSpec:
    """One flight to fly: a scenario and its seed (DESIGN §2: one seed per flight)."""

    scenario: Scenario
    seed: int


class ImuSource(StrEnum):
    """Which IMU model a RotorPy run samples its truth with."""

    ROTORPY = "rotorpy"
    EPSON = "epson"


__all__ = [
    "FlightSpec",
    "ImuSource",
    "NoiseConfig",
    "SimConfig",
]
