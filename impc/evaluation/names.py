"""The evaluated variants' names and the trained model each needs (no torch: configs use it)."""

from __future__ import annotations

from enum import StrEnum


class Variant(StrEnum):
    """Evaluated variants (report keys)."""

    IMU_MPC = "imu_mpc"
    IMU_PLUS_MPC = "imu_plus_mpc"
    IMU_PLUS_START_MPC = "imu_plus_start_mpc"
    IMU_START_MPC = "imu_start_mpc"
    IMU_MPC_PLUS = "imu_mpc_plus"
    IMPC = "impc"
    PPO = "ppo"
    MADGWICK_MPC = "madgwick_mpc"
    MAHONY_MPC = "mahony_mpc"
    FUSION_MPC = "fusion_mpc"


# Which trained model (models_dir/<name>) each variant needs.
MODEL_OF: dict[Variant, str | None] = {
    Variant.IMU_MPC: None,
    Variant.IMU_PLUS_MPC: "imu_plus",
    Variant.IMU_PLUS_START_MPC: "imu_plus_start",
    Variant.IMU_START_MPC: None,
    Variant.IMU_MPC_PLUS: "mpc_plus",
    Variant.IMPC: "impc",
    Variant.PPO: "ppo",
    Variant.MADGWICK_MPC: None,
    Variant.MAHONY_MPC: None,
    Variant.FUSION_MPC: None,
}

# The attitude filter (impc.estimation.ahrs.FilterKind value) of each AHRS variant.
AHRS_FILTER_OF: dict[Variant, str] = {
    Variant.MADGWICK_MPC: "madgwick",
    Variant.MAHONY_MPC: "mahony",
    Variant.FUSION_MPC: "fusion",
}


__all__ = ["AHRS_FILTER_OF", "MODEL_OF", "Variant"]
