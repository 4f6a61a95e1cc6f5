"""Configs of the paper's method: the denoiser, the bi-level objective, the trainer, the rounds.

Plain pydantic models (unknown keys are errors, values frozen), kept apart from the torch
code that uses them so that the command line and ``--help`` name every key without importing
torch, numba or the simulator. Each model is re-exported by the module that implements it
(``impc.imperative.trainer.TrainerConfig`` is this ``TrainerConfig``).
"""

from __future__ import annotations

import math
from typing import Literal

from pydantic import Field

from impc.config import StrictConfig
from impc.sensors.noise import ImuNoiseParams
from impc.sim.config import SimConfig


class DenoiserConfig(StrictConfig):
    """Architecture of the denoiser."""

    window: int = Field(10, ge=1, description="IMU samples seen per correction (causal)")
    encoder_width: int = Field(64, ge=1, description="width of the 3 encoder layers")
    decoder_width: int = Field(64, ge=1, description="width of the decoder hidden layer")
    gyro_scale_rad_s: float = Field(0.01, gt=0, description="output scale of δω, rad/s")
    accel_scale_m_s2: float = Field(0.1, gt=0, description="output scale of δf, m/s²")
    covariance_head: bool = Field(False, description="also predict per-channel log-variance")
    dtype: Literal["float32", "float64"] = Field(
        "float32",
        description="the network's precision; the corrected samples and their integration "
        "stay in the IMU's float64 (float64 here buys nothing the held-out error shows)",
    )


Robust = Literal["l2", "squared", "huber", "cauchy"]


class LossConfig(StrictConfig):
    """Weights of the upper-level terms (inverse scales) and the robust function ρ."""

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


class StartRateConfig(StrictConfig):
    """Where the prediction's start rate comes from, and the noise the filter assumes."""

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


Variant = Literal["imu_plus", "imu_plus_start", "mpc_plus", "impc"]


Objective = Literal["replay", "bilevel"]


Coupling = Literal["decoupled", "joint"]


class TrainerConfig(StrictConfig):
    """How to train one variant."""

    variant: Variant = Field(
        "mpc_plus",
        description="imu_plus | imu_plus_start (imu_plus on start-debiased gyro) | mpc_plus | impc",
    )
    objective: Objective = Field("replay", description="replay (logged u) | bilevel (d-MPC)")
    seed: int = Field(0, description="seed of the network init and of step subsampling")
    iterations: int = Field(400, ge=1, description="optimiser iterations")
    steps_per_batch: int = Field(0, ge=0, description="steps per iteration; 0: all steps")
    network_steps_per_batch: int = Field(
        0,
        ge=0,
        description="steps of the denoiser's supervision per iteration, a seeded subset of the "
        "iteration's (0: all); the network runs on their periods only",
    )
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
    fallback_ramp: float | None = Field(
        0.25,
        gt=0,
        description="denoiser: record the training windows' envelope; onboard, blend the "
        "correction to zero from (1 + margin) z_max (z_max: the windows' largest z-score) to "
        "(1 + margin + ramp) z_max (null: no envelope, never fall back; docs/TRAINING.md)",
    )
    fallback_margin: float = Field(
        0.25, ge=0, description="denoiser: the fall-back starts at (1 + margin) z_max"
    )
    fallback_hold_s: float = Field(
        1.0, ge=0, description="denoiser: a fall-back decays back to the network over this, s"
    )
    start_bias_samples: int = Field(
        4,
        ge=2,
        description="imu_plus_start: gyro samples at each flight's start (its first control "
        "period) whose line through zero rate at t = 0 gives the flight's gyro bias",
    )
    start_rate: StartRateConfig = Field(default_factory=StartRateConfig)
    loss: LossConfig = Field(default_factory=LossConfig)
    denoiser: DenoiserConfig = Field(default_factory=DenoiserConfig)

    @property
    def supervised_only(self) -> bool:
        """Whether only the denoiser is trained, on ground truth (imu_plus, imu_plus_start)."""
        return self.variant in ("imu_plus", "imu_plus_start")

    @property
    def learns_params(self) -> bool:
        """Whether mass and inertia are trained."""
        return not self.supervised_only

    @property
    def network_start_bias_samples(self) -> int:
        """The denoiser's ``start_bias_samples`` (0 but for imu_plus_start)."""
        return self.start_bias_samples if self.variant == "imu_plus_start" else 0

    @property
    def uses_denoiser(self) -> bool:
        """Whether the variant has a denoiser."""
        return self.variant != "mpc_plus"


class RoundsConfig(StrictConfig):
    """How many rounds, what each flies, how long each trains."""

    rounds: int = Field(ge=1, description="fly-then-train rounds")
    iterations_per_round: int = Field(1, ge=1, description="optimiser steps per round")
    scenarios: list[str] = Field(description="scenarios flown every round")
    flights_per_scenario: int = Field(1, ge=1, description="flights per scenario and round")
    seed: int = Field(0, description="seed of the rounds' flights (one stream per round)")


__all__ = [
    "BilevelGradient",
    "Coupling",
    "DenoiserConfig",
    "LossConfig",
    "Objective",
    "Robust",
    "RoundsConfig",
    "StartRate",
    "StartRateConfig",
    "TrainerConfig",
    "Variant",
]
