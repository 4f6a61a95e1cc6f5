"""Config of the twin identification (torch-free: ``--help`` names every key cheaply)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field

from impc.config import StrictConfig


class TwinBootstrapConfig(StrictConfig):
    """Block bootstrap over time segments: the confidence interval of every number."""

    replicates: int = Field(40, ge=0, description="bootstrap replicates (0: no intervals)")
    blocks: int = Field(20, ge=2, description="contiguous time segments resampled")
    seed: int = Field(0, description="seed of the block draws")
    level: float = Field(0.95, gt=0, lt=1, description="confidence level of the intervals")


class ImuIdConfig(StrictConfig):
    """How the twin's IMU is identified from the raw log (:mod:`impc.reallog.twin.imu`)."""

    min_stationary_s: float = Field(
        10.0, gt=0, description="shortest pre-arm stationary segment for the Allan deviation, s"
    )
    window_s: float = Field(1.0, gt=0, description="windows of the stationarity test, s")
    gyro_std_max_rad_s: float = Field(
        0.02, gt=0, description="largest per-axis gyro std of a stationary window, rad/s"
    )
    gyro_norm_max_rad_s: float = Field(
        0.1, gt=0, description="largest mean gyro norm of a stationary window, rad/s"
    )
    accel_std_max_m_s2: float = Field(
        0.2, gt=0, description="largest per-axis accelerometer std of a stationary window, m/s²"
    )
    accel_norm_tol_m_s2: float = Field(
        0.5, gt=0, description="largest | |mean accel| - g | of a stationary window, m/s²"
    )
    level: float = Field(0.95, gt=0, lt=1, description="confidence level of the intervals")


class TwinConfig(StrictConfig):
    """How to identify a twin from one ingested flight."""

    mass_kg: float | None = Field(
        None, gt=0, description="weighed mass, kg (None: the twin stays in effectiveness units)"
    )
    geometry_vehicle: Path | None = Field(
        None,
        description="vehicle file whose arm length / angle / yaw moment coefficient are "
        "assumed where the log has no CA_ROTOR parameters (None: the Iris)",
    )
    use_log_parameters: bool = Field(
        True, description="read CA_ROTOR*, MPC_THR_HOVER, THR_MDL_FAC from the source ULog"
    )
    setpoint_hold: Literal["auto", "hold", "linear"] = Field(
        "auto",
        description="between logged setpoints: hold (zero-order), linear, or auto "
        "(linear where the setpoints are logged below half the IMU rate; with "
        "select_horizon_s > 0: both are candidates there)",
    )
    window_s: float = Field(
        0.0,
        ge=0,
        description="rate change and mean specific force over windows this long "
        "(0: one IMU interval; used only with select_horizon_s = 0), s",
    )
    select_horizon_s: float = Field(
        0.0,
        ge=0,
        description="the candidate fits (select_windows_s x setpoint holds) are judged by "
        "their open-loop rate replay error at this horizon on the last validation_fraction "
        "of the used samples, the best refitted on all (0: no selection: window_s and "
        "setpoint_hold as given, the default: on the project's logs 0.25 s changed the held-out "
        "replay by less than its noise at twice the fit's time; docs/TWIN.md), s",
    )
    select_windows_s: list[float] = Field(
        [0.0, 0.02, 0.1, 0.25],
        min_length=1,
        description="candidate window_s of the selection (0: one IMU interval), s",
    )
    validation_folds: int = Field(
        1,
        ge=1,
        description="contiguous folds of the used samples that judge the candidates, "
        "each with the candidates fitted on the others (1: the last validation_fraction only)",
    )
    validation_fraction: float = Field(
        0.2, gt=0, lt=1, description="with validation_folds = 1: the last part that judges"
    )
    delay_max_s: float = Field(0.06, gt=0, description="largest control delay searched, s")
    tau_max_s: float = Field(0.08, gt=0, description="largest motor time constant searched, s")
    coarse_points: int = Field(13, ge=3, description="grid points per axis before refining")
    grid_dt_s: float = Field(5e-4, gt=0, description="time step of the filtered command, s")
    settle_s: float = Field(0.2, ge=0, description="first part of the log left out, s")
    airborne_thrust_min: float = Field(
        0.15,
        gt=0,
        lt=1,
        description="thrust setpoint above which the vehicle counts as "
        "airborne where the ingest recorded no in-air intervals",
    )
    saturation_margin: float = Field(
        0.01,
        ge=0,
        description="motor commands (PX4 allocation of the setpoints) within this "
        "of 0 or 1 are saturated: left out",
    )
    saturation_memory_s: float = Field(
        0.05,
        ge=0,
        description="an interval counts as saturated this long after a "
        "saturating setpoint (delay and lag carry it), s",
    )
    min_airborne_s: float = Field(5.0, gt=0, description="shortest airborne time accepted, s")
    min_imu_rate_hz: float = Field(100.0, gt=0, description="lowest IMU rate accepted, Hz")
    bootstrap: TwinBootstrapConfig = Field(default_factory=TwinBootstrapConfig)
    imu: ImuIdConfig = Field(default_factory=ImuIdConfig)


__all__ = ["ImuIdConfig", "TwinBootstrapConfig", "TwinConfig"]
