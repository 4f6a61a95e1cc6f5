"""The evaluated variants' names and the trained model each needs (no torch: configs use it)."""

from __future__ import annotations

from enum import StrEnum


class Variant(StrEnum):
    """Evaluated variants (report keys)."""

    IMU_MPC = "imu_mpc"
    IMU_PLUS_MPC = "imu_plus_mpc"
    IMU_MPC_PLUS = "imu_mpc_plus"
    IMPC = "impc"
    PPO = "ppo"


# Which trained model (models_dir/<name>) each variant needs.
MODEL_OF: dict[Variant, str | None] = {
    Variant.IMU_MPC: None,
    Variant.IMU_PLUS_MPC: "imu_plus",
    Variant.IMU_MPC_PLUS: "mpc_plus",
    Variant.IMPC: "impc",
    Variant.PPO: "ppo",
}


__all__ = ["MODEL_OF", "Variant"]
