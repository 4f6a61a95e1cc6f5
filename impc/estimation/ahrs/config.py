"""Gains of the attitude filters (:mod:`impc.estimation.ahrs`), each with its source."""

from __future__ import annotations

from enum import StrEnum

from pydantic import Field

from impc.config import StrictConfig


class FilterKind(StrEnum):
    """The attitude filters."""

    MADGWICK = "madgwick"
    MAHONY = "mahony"
    FUSION = "fusion"


class Engine(StrEnum):
    """How the ``ahrs`` filters are computed: vectorised over flights, or the library."""

    BATCHED = "batched"
    LIBRARY = "library"


class MadgwickConfig(StrictConfig):
    """Madgwick's gradient-descent filter (IMU form)."""

    beta_rad_s: float = Field(
        0.033,
        ge=0,
        description="gain β, rad/s: ahrs 0.4.0 default for the IMU form (Madgwick 2010 "
        "report, §7; ROS imu_filter_madgwick's default is 0.1)",
    )


class MahonyConfig(StrictConfig):
    """Mahony's explicit complementary filter with gyro-bias integrator (IMU form)."""

    k_p_1_s: float = Field(
        1.0, ge=0, description="proportional gain k_P, 1/s: ahrs 0.4.0 default (Mahony 2008)"
    )
    k_i_1_s2: float = Field(
        0.3, ge=0, description="integral (gyro-bias) gain k_I, 1/s²: ahrs 0.4.0 default"
    )


class FusionConfig(StrictConfig):
    """x-io Fusion AHRS (Madgwick's thesis, ch. 7) without magnetometer."""

    gain: float = Field(
        0.5, ge=0, description="gain, dimensionless: Fusion README 'appropriate for most "
        "applications' (and its default)",
    )  # fmt: skip
    gyroscope_range_deg_s: float = Field(
        450.0, ge=0, description="gyro range, °/s, recovery above 98 %: Epson M-G365PDC1 "
        "datasheet ±450 °/s (the simulated IMU); 0 disables",
    )  # fmt: skip
    acceleration_rejection_deg: float = Field(
        10.0, ge=0, description="acceleration rejection threshold, °: Fusion README value "
        "for most applications; 0 disables",
    )  # fmt: skip
    rejection_timeout_s: float = Field(
        5.0, ge=0, description="acceleration recovery trigger period, s: Fusion README "
        "'5 seconds is appropriate for most applications'",
    )  # fmt: skip


class AhrsConfig(StrictConfig):
    """The three filters' gains and the engine of the ``ahrs`` ones."""

    madgwick: MadgwickConfig = MadgwickConfig()
    mahony: MahonyConfig = MahonyConfig()
    fusion: FusionConfig = FusionConfig()
    engine: Engine = Field(
        Engine.BATCHED, description="batched (vectorised, equal to the library) | library"
    )


__all__ = ["AhrsConfig", "Engine", "FilterKind", "FusionConfig", "MadgwickConfig", "MahonyConfig"]
