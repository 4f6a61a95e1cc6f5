"""Configs of learning from real logs: effectiveness gains, held-out attitude, replay.

Torch-free, like :mod:`impc.imperative.config`, so that ``--help`` names every key cheaply.
"""

from __future__ import annotations

from pydantic import Field

from impc.config import StrictConfig
from impc.imperative.config import DenoiserConfig, LossConfig, Robust


class EffectivenessConfig(StrictConfig):
    """How to fit the effectiveness gains (and the initial guess they are compared with)."""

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


class RealAttitudeConfig(StrictConfig):
    """Held-out attitude RMSE and the supervised denoiser on a log with ground truth."""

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


class RealReplayConfig(StrictConfig):
    """How to train the denoiser with the gains on a real log (replay objective)."""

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


__all__ = ["EffectivenessConfig", "RealAttitudeConfig", "RealReplayConfig"]
