"""Noise parameters of an IMU model (datasheet units in the names, SI via properties).

Kept apart from the torch measurement model (:mod:`impc.sensors.imu`) so that configs and
the command line can name a noise model without importing torch.
"""

from __future__ import annotations

import math

from pydantic import model_validator

from impc.config import StrictConfig
from impc.dynamics.state import GRAVITY_M_S2
from impc.sensors.allan import FLICKER_FLOOR_FACTOR, gm_sigma_for_floor

_DEG = math.pi / 180.0
_SQRT_HOUR_S = 60.0  # √(3600 s)


class ImuNoiseParams(StrictConfig):
    """Noise parameters of one IMU model; datasheet units in the names, SI via properties.

    Defaults: Epson M-G365PDC1 datasheet (the IMU the paper cites, "epsonG365IMU"), typical
    values. The datasheet's "initial bias error" is the only turn-on figure it gives (1σ,
    over units, not split into unit-to-unit and run-to-run); it is used for both parts here.
    """

    gyro_arw_deg_sqrt_h: float = 0.08
    """Gyro angle random walk, deg/√h (datasheet). Per-sample σ = ARW·√rate."""
    gyro_bias_instability_deg_h: float = 1.2
    """Gyro in-run bias instability (IEEE coefficient B), deg/h (datasheet)."""
    gyro_bias_corr_time_s: float = 300.0
    """Gauss–Markov correlation time of the gyro bias, s. Not on the datasheet: chosen so the
    Allan minimum is a flat floor at 0.664 B (gyro needs ≳ 150 s) with a bounded bias."""
    gyro_turn_on_bias_deg_s: float = 0.1
    """Gyro turn-on (initial) bias, 1σ, deg/s (datasheet "initial bias error")."""
    accel_vrw_m_s_sqrt_h: float = 0.025
    """Accelerometer velocity random walk, (m/s)/√h (datasheet)."""
    accel_bias_instability_ug: float = 14.0
    """Accelerometer bias instability (IEEE coefficient B), µG, 1 G = 9.80665 m/s²."""
    accel_bias_corr_time_s: float = 300.0
    """Gauss–Markov correlation time of the accelerometer bias, s (chosen as for the gyro)."""
    accel_turn_on_bias_mg: float = 2.0
    """Accelerometer turn-on (initial) bias, 1σ, mG (datasheet "initial bias error")."""
    turn_on_unit_fraction: float = 0.5
    """Fraction of the turn-on bias *variance* fixed per IMU unit (from ``unit_seed``); the
    rest is drawn per flight. The datasheet gives no split; 0.5 assumes unit-to-unit spread
    and power-on repeatability are alike. A learned model can only remove the unit part."""

    @model_validator(mode="after")
    def _valid(self) -> ImuNoiseParams:
        """Reject negative, non-finite or inconsistent values, naming the parameter."""
        for name in type(self).model_fields:
            value = getattr(self, name)
            if not isinstance(value, int | float) or not math.isfinite(value):
                raise ValueError(f"{name}: must be a finite number, got {value!r}")
            if value < 0.0:
                raise ValueError(f"{name}: must be >= 0, got {value!r}")
        for name in ("gyro_bias_corr_time_s", "accel_bias_corr_time_s"):
            if getattr(self, name) <= 0.0:
                raise ValueError(f"{name}: must be > 0, got {getattr(self, name)!r}")
        if self.turn_on_unit_fraction > 1.0:
            raise ValueError(
                f"turn_on_unit_fraction: must be <= 1, got {self.turn_on_unit_fraction}"
            )
        _ = self.gyro_bias_gm_sigma_rad_s, self.accel_bias_gm_sigma_m_s2  # T long enough?
        return self

    @property
    def gyro_white_rad_sqrt_s(self) -> float:
        """Gyro white-noise density N, rad/s/√Hz (= rad/√s)."""
        return self.gyro_arw_deg_sqrt_h * _DEG / _SQRT_HOUR_S

    @property
    def accel_white_m_s_sqrt_s(self) -> float:
        """Accelerometer white-noise density N, m/s²/√Hz (= m/s/√s)."""
        return self.accel_vrw_m_s_sqrt_h / _SQRT_HOUR_S

    @property
    def gyro_bias_instability_rad_s(self) -> float:
        """Gyro bias instability B, rad/s."""
        return self.gyro_bias_instability_deg_h * _DEG / 3600.0

    @property
    def accel_bias_instability_m_s2(self) -> float:
        """Accelerometer bias instability B, m/s²."""
        return self.accel_bias_instability_ug * 1e-6 * GRAVITY_M_S2

    @property
    def gyro_turn_on_bias_rad_s(self) -> float:
        """Gyro turn-on bias 1σ, rad/s."""
        return self.gyro_turn_on_bias_deg_s * _DEG

    @property
    def accel_turn_on_bias_m_s2(self) -> float:
        """Accelerometer turn-on bias 1σ, m/s²."""
        return self.accel_turn_on_bias_mg * 1e-3 * GRAVITY_M_S2

    @property
    def gyro_bias_gm_sigma_rad_s(self) -> float:
        """Stationary σ of the gyro Gauss–Markov bias, rad/s (derived, module docstring)."""
        return gm_sigma_for_floor(
            self.gyro_white_rad_sqrt_s,
            FLICKER_FLOOR_FACTOR * self.gyro_bias_instability_rad_s,
            self.gyro_bias_corr_time_s,
            "gyro_bias_corr_time_s",
        )

    @property
    def accel_bias_gm_sigma_m_s2(self) -> float:
        """Stationary σ of the accelerometer Gauss–Markov bias, m/s² (derived)."""
        return gm_sigma_for_floor(
            self.accel_white_m_s_sqrt_s,
            FLICKER_FLOOR_FACTOR * self.accel_bias_instability_m_s2,
            self.accel_bias_corr_time_s,
            "accel_bias_corr_time_s",
        )


__all__ = ["ImuNoiseParams"]
