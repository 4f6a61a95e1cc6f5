"""Configs of the PPO baseline: its environment and its training (torch- and gym-free)."""

from __future__ import annotations

import math

from pydantic import Field, model_validator

from impc.config import StrictConfig
from impc.sim.wind import WindKind


class PPOEnvConfig(StrictConfig):
    """What a training episode looks like and how it is observed, acted on and rewarded."""

    episode_s: float = Field(3.0, gt=0.0, le=60.0, description="episode length, s")
    max_initial_deg: float = Field(
        20.0, ge=0.0, lt=60.0, description="initial roll/pitch/yaw uniform in ±this, degrees"
    )
    max_wind_m_s: float = Field(10.0, ge=0.0, description="wind speed uniform in [0, this], m/s")
    wind_kinds: tuple[WindKind, ...] = Field(
        (WindKind.NONE, WindKind.IMPULSE, WindKind.STEP),
        min_length=1,
        description="wind kinds drawn uniformly per episode",
    )
    wind_start_s: tuple[float, float] = Field(
        (0.2, 2.0), description="gust onset uniform in [lo, hi], s"
    )
    impulse_duration_s: float = Field(0.1, gt=0.0, description="impulse gust length, s")
    step_duration_s: float = Field(0.3, gt=0.0, description="step gust length, s (paper: 0.3)")
    initial_position_m: tuple[float, float, float] = Field(
        (0.0, 0.0, 10.0), description="start position in W, m"
    )
    thrust_frac: float = Field(
        0.5, gt=0.0, le=1.0, description="a₀ = ±1 means T = m g (1 ± thrust_frac)"
    )
    torque_max_nm: tuple[float, float, float] = Field(
        (1.0, 1.0, 0.3), description="a₁..₃ = ±1 means τ = ±this, N·m"
    )
    w_att: float = Field(16.0, ge=0.0, description="weight of each Euler error², 1/rad²")
    w_rate: float = Field(0.05, ge=0.0, description="weight of ‖ω‖², s²/rad²")
    w_vel: float = Field(0.05, ge=0.0, description="weight of ‖v‖², s²/m²")
    w_act: float = Field(0.05, ge=0.0, description="weight of ‖a‖² (normalised action)")
    lost_penalty: float = Field(10.0, ge=0.0, description="reward −this at loss of control")
    pos_scale_m: float = Field(1.0, gt=0.0, description="observation scale s_r, m")
    angle_scale_rad: float = Field(0.5, gt=0.0, description="observation scale s_Θ, rad")
    vel_scale_m_s: float = Field(2.0, gt=0.0, description="observation scale s_v, m/s")
    rate_scale_rad_s: float = Field(5.0, gt=0.0, description="observation scale s_ω, rad/s")
    obs_clip: float = Field(10.0, gt=0.0, description="observations clipped to ±this")

    @model_validator(mode="after")
    def _consistent(self) -> PPOEnvConfig:
        if not 0.0 <= self.wind_start_s[0] <= self.wind_start_s[1]:
            raise ValueError(f"wind_start_s must be 0 <= lo <= hi, got {self.wind_start_s}")
        if self.obs_clip <= math.pi / self.angle_scale_rad:
            raise ValueError("obs_clip must exceed π / angle_scale_rad (absorbing observation)")
        if min(self.torque_max_nm) <= 0.0:
            raise ValueError(f"torque_max_nm must be positive, got {self.torque_max_nm}")
        return self


class PPOTrainConfig(StrictConfig):
    """PPO training run (unknown keys are errors)."""

    total_timesteps: int = Field(600_000, ge=1, description="env steps (control periods) to train")
    n_envs: int = Field(16, ge=1, description="flights simulated together per rollout step")
    seed: int = Field(0, ge=0, description="seeds SB3, torch and the episode draws")
    env: PPOEnvConfig = Field(
        PPOEnvConfig(), description="episodes (episode_s, max_initial_deg, max_wind_m_s), reward"
    )
    learning_rate: float = Field(3e-4, gt=0.0, description="Adam step size")
    n_steps: int = Field(150, ge=2, description="rollout length per env (150 = one 3 s episode)")
    batch_size: int = Field(400, ge=2, description="minibatch size, samples")
    n_epochs: int = Field(10, ge=1, description="passes over each rollout")
    gamma: float = Field(0.98, gt=0.0, le=1.0, description="discount per 20 ms control step")
    gae_lambda: float = Field(0.95, ge=0.0, le=1.0, description="GAE λ")
    clip_range: float = Field(0.2, gt=0.0, description="PPO ratio clip")
    ent_coef: float = Field(0.0, ge=0.0, description="entropy bonus weight")
    vf_coef: float = Field(0.5, ge=0.0, description="value-loss weight")
    max_grad_norm: float = Field(0.5, gt=0.0, description="gradient-norm clip")
    net_arch: tuple[int, ...] = Field((64, 64), min_length=1, description="hidden sizes, pi and vf")
    log_std_init: float = Field(-1.0, description="initial log σ of the Gaussian policy")
    torch_threads: int = Field(1, ge=1, description="torch CPU threads while training")
    eval_episodes: int = Field(16, ge=1, description="held-out episodes for the final eval")
    eval_seed: int = Field(10_000, ge=0, description="training seed of the eval episodes")
    smooth_rollouts: int = Field(5, ge=1, description="moving-average window of the curve")
    near_final_frac: float = Field(
        0.05, gt=0.0, lt=1.0, description="'reached final' = smoothed within this of the final"
    )


__all__ = ["PPOEnvConfig", "PPOTrainConfig"]
