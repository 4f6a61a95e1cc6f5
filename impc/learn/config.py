"""Configs of the learning stages: trainer, objectives, denoiser, rounds, real logs, PPO.

Plain pydantic models (unknown keys are errors, values frozen), kept apart from the torch
code that uses them so that the command line and ``--help`` name every key without importing
torch, numba or the simulator. Each model is re-exported by the module that implements it
(``impc.learn.trainer.TrainerConfig`` is this ``TrainerConfig``).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

from impc.sensors.noise import ImuNoiseParams
from impc.sim.config import SimConfig
from impc.sim.wind import WindKind


class DenoiserConfig(BaseModel):
    """Architecture of the denoiser."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    window: int = Field(10, ge=1, description="IMU samples seen per correction (causal)")
    encoder_width: int = Field(64, ge=1, description="width of the 3 encoder layers")
    decoder_width: int = Field(64, ge=1, description="width of the decoder hidden layer")
    gyro_scale_rad_s: float = Field(0.01, gt=0, description="output scale of δω, rad/s")
    accel_scale_m_s2: float = Field(0.1, gt=0, description="output scale of δf, m/s²")
    covariance_head: bool = Field(False, description="also predict per-channel log-variance")


Robust = Literal["l2", "squared", "huber", "cauchy"]


class LossConfig(BaseModel):
    """Weights of the upper-level terms (inverse scales) and the robust function ρ."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    attitude_weight: float = Field(1.0e4, ge=0, description="1/scale of attitude error, 1/rad")
    rate_weight: float = Field(1.0e3, ge=0, description="1/scale of rate error, s/rad")
    velocity_weight: float = Field(1.0e3, ge=0, description="1/scale of velocity error, s/m")
    position_weight: float = Field(0.0, ge=0, description="1/scale of position error, 1/m")
    robust: Robust = Field("huber", description="ρ: l2 (paper's norm), squared, huber or cauchy")
    huber_delta: float = Field(2.0, gt=0, description="Huber/Cauchy scale δ on w‖e‖")
    supervised_robust: Robust = Field(
        "squared",
        description="ρ of the AirIMU supervision (ground truth has no unmodelled outliers; "
        "a redescending ρ there ignores the high-rate steps the network should correct)",
    )


BilevelGradient = Literal["implicit", "first_order"]


StartRate = Literal["kalman", "sample"]


_EPSON_ARW = ImuNoiseParams().gyro_white_rad_sqrt_s


_SIM = SimConfig()  # σ of the angular-acceleration noise per physics step, as a density


_SIM_PROCESS = _SIM.attitude_noise_std_rad_s2 * math.sqrt(_SIM.physics_dt_s)


class StartRateConfig(BaseModel):
    """Where the prediction's start rate comes from, and the noise the filter assumes."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    kind: StartRate = Field(
        "kalman", description="kalman (steady-state Kalman rate) | sample (raw gyro at t_k)"
    )
    gyro_white_rad_sqrt_s: float = Field(
        _EPSON_ARW, ge=0, description="gyro white-noise density (ARW), rad/√s (Epson M-G365)"
    )
    process_rad_s_sqrt_s: float = Field(
        _SIM_PROCESS,
        ge=0,
        description="angular-acceleration noise density, rad/s/√s (the simulator's "
        "8.73e-2 rad/s² per 1 kHz step)",
    )

    def gain(self, dt_imu_s: float) -> float:
        """κ for samples ``dt_imu_s`` apart."""
        from impc.estimation.rate_filter import steady_gain  # torch: only when training

        return steady_gain(self.gyro_white_rad_sqrt_s, self.process_rad_s_sqrt_s, dt_imu_s)


Variant = Literal["imu_plus", "mpc_plus", "impc"]


Objective = Literal["replay", "bilevel"]


Coupling = Literal["decoupled", "joint"]


class TrainerConfig(BaseModel):
    """How to train one variant."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    variant: Variant = Field("mpc_plus", description="imu_plus | mpc_plus | impc")
    objective: Objective = Field("replay", description="replay (logged u) | bilevel (d-MPC)")
    seed: int = Field(0, description="seed of the network init and of step subsampling")
    iterations: int = Field(400, ge=1, description="optimiser iterations")
    steps_per_batch: int = Field(0, ge=0, description="steps per iteration; 0: all steps")
    lr_params: float = Field(0.05, gt=0, description="Adam step on log-mass / log-Cholesky")
    lr_network: float = Field(3e-3, gt=0, description="Adam step on the denoiser")
    supervised_weight: float = Field(1.0, ge=0, description="impc: weight of the supervision")
    impc_coupling: Coupling = Field(
        "decoupled",
        description="impc: decoupled (θ on classic samples; network on supervision + "
        "consistency with θ detached) | joint (one objective through the denoised samples)",
    )
    consistency_weight: float = Field(
        0.0, ge=0, description="impc decoupled: weight of the dynamics-consistency residual"
    )
    consistency_start: float = Field(
        0.5, ge=0, le=1, description="impc decoupled: fraction of iterations before it starts"
    )
    initial_mass_factor: float = Field(1.5, gt=0, description="initial mass = nominal × factor")
    initial_inertia_factor: float = Field(1.5, gt=0, description="initial J = nominal × factor")
    learn_off_diagonal: bool = Field(True, description="learn the inertia's products too")
    checkpoint_every: int = Field(50, ge=1, description="iterations between checkpoints")
    mpc_horizon: int = Field(20, ge=1, description="bilevel: MPC horizon N")
    bilevel_gradient: BilevelGradient = Field(
        "implicit",
        description="bilevel: implicit (exact du*/dθ) | first_order (du*/dθ dropped, the "
        "paper's one-step limit; needs on-policy logs, see docs/TRAINING.md)",
    )
    start_rate: StartRateConfig = Field(default_factory=StartRateConfig)
    loss: LossConfig = Field(default_factory=LossConfig)
    denoiser: DenoiserConfig = Field(default_factory=DenoiserConfig)

    @property
    def learns_params(self) -> bool:
        """Whether mass and inertia are trained."""
        return self.variant != "imu_plus"

    @property
    def uses_denoiser(self) -> bool:
        """Whether the variant has a denoiser."""
        return self.variant != "mpc_plus"


class RoundsConfig(BaseModel):
    """How many rounds, what each flies, how long each trains."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    rounds: int = Field(ge=1, description="fly-then-train rounds")
    iterations_per_round: int = Field(1, ge=1, description="optimiser steps per round")
    scenarios: list[str] = Field(description="scenarios flown every round")
    flights_per_scenario: int = Field(1, ge=1, description="flights per scenario and round")
    seed: int = Field(0, description="seed of the rounds' flights (one stream per round)")


class EffectivenessConfig(BaseModel):
    """How to fit the effectiveness gains (and the initial guess they are compared with)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    holdout_fraction: float = Field(0.2, gt=0, lt=1, description="last part held out (time)")
    delay_steps: int = Field(0, ge=0, description="control delay d, control steps")
    thrust_offset: bool = Field(
        False, description="fit c_T too (False: f_z = g_T u_T, zero setpoint → zero thrust)"
    )
    initial_thrust_gain_m_s2: float = Field(
        19.6, gt=0, description="initial guess g_T: hover (1 g) at half throttle"
    )
    initial_torque_gain_rad_s2: tuple[float, float, float] = Field(
        (20.0, 20.0, 5.0), description="initial guess g_τ per axis, rad/s² per unit"
    )


class RealAttitudeConfig(BaseModel):
    """Held-out attitude RMSE and the supervised denoiser on a log with ground truth."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    holdout_fraction: float = Field(0.2, gt=0, lt=1, description="last part held out (time)")
    window_samples: int = Field(20, ge=1, description="IMU samples per supervised window")
    seed: int = Field(0, description="seed of the network init")
    iterations: int = Field(200, ge=1, description="Adam iterations (all windows)")
    lr_network: float = Field(1e-3, gt=0, description="Adam step on the denoiser")
    attitude_weight: float = Field(1.0e3, gt=0, description="1/scale of e_R, 1/rad")
    robust: Robust = Field("squared", description="ρ of the supervision")
    huber_delta: float = Field(2.0, gt=0, description="Huber/Cauchy scale δ on w‖e‖")
    denoiser: DenoiserConfig = Field(default_factory=DenoiserConfig)


def _default_loss() -> LossConfig:
    return LossConfig(attitude_weight=1.0e3, rate_weight=1.0e2, velocity_weight=1.0e2,
                      robust="squared")  # fmt: skip


class RealReplayConfig(BaseModel):
    """How to train the denoiser with the gains on a real log (replay objective)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    enabled: bool = Field(True, description="train the denoiser (False: gains only)")
    seed: int = Field(0, description="seed of the network init")
    iterations: int = Field(150, ge=1, description="Adam iterations")
    pairs_per_batch: int = Field(
        1024, ge=0, description="training pairs per iteration (seeded subset); 0: all"
    )
    lr_network: float = Field(1e-3, gt=0, description="Adam step on the denoiser")
    lr_gains: float = Field(1e-2, gt=0, description="Adam step on the gains")
    loss: LossConfig = Field(default_factory=_default_loss)
    denoiser: DenoiserConfig = Field(default_factory=DenoiserConfig)


class PPOEnvConfig(BaseModel):
    """What a training episode looks like and how it is observed, acted on and rewarded."""

    model_config = ConfigDict(extra="forbid", frozen=True)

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


class PPOTrainConfig(BaseModel):
    """PPO training run (unknown keys are errors)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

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


__all__ = [
    "BilevelGradient",
    "Coupling",
    "DenoiserConfig",
    "EffectivenessConfig",
    "LossConfig",
    "Objective",
    "PPOEnvConfig",
    "PPOTrainConfig",
    "RealAttitudeConfig",
    "RealReplayConfig",
    "Robust",
    "RoundsConfig",
    "StartRate",
    "StartRateConfig",
    "TrainerConfig",
    "Variant",
]
