r"""Lightweight IMU denoiser (paper §3.2, AirIMU-style): per-sample gyro/accel corrections.

For each raw sample ``z_i = [ω_i, f_i]`` the network sees the causal window
``z_{i-W+1..i}`` (replicate-padded at the flight start), normalised as
``[ω / 1 rad/s, (f − g0 e_z) / g0]``; a 3-layer MLP encoder gives a feature, a 2-layer MLP
decoder the correction ``c_i = [s_ω δω_i, s_f δf_i]`` (``s`` fixed output scales, rad/s and
m/s²) and the corrected sample is ``z_i + c_i``. An optional head predicts per-channel
log-variances of the corrected sample. The decoder's last layer starts at zero, so a fresh
network is the classic integrator; every other weight is randomly initialised from the seed.

With ``start_bias_samples = n > 0`` (variant ``imu_plus_start``) each flight's gyro first
loses its start-of-flight bias, fitted over its first ``n`` samples
(:mod:`impc.estimation.start_bias`: the flight starts at rest in rate), and the network
corrects the debiased samples; ``n = 0`` is the paper's denoiser.
"""

from __future__ import annotations

import itertools
from typing import NamedTuple

import torch
from torch import Tensor, nn

from impc.dynamics.state import GRAVITY_M_S2
from impc.estimation.start_bias import intercept_weights
from impc.imperative.config import DenoiserConfig


class Denoised(NamedTuple):
    """Output of :class:`ImuDenoiser`.

    Attributes:
        imu: (..., n, 6) corrected [gyro rad/s, accel m/s²].
        correction: (..., n, 6) the added correction (``imu`` minus the raw samples: the
            start bias included).
        log_var: (..., n, 6) predicted log-variance (rad²/s², m²/s⁴), or None.
    """

    imu: Tensor
    correction: Tensor
    log_var: Tensor | None


def _mlp(sizes: list[int]) -> nn.Sequential:
    layers: list[nn.Module] = []
    for a, b in itertools.pairwise(sizes):
        layers += [nn.Linear(a, b), nn.GELU()]
    return nn.Sequential(*layers)


class ImuDenoiser(nn.Module):
    """The encoder–decoder of the module docstring.

    Args:
        config: architecture.
        dtype: parameter dtype (default: ``config.dtype``).
        start_bias_samples: gyro samples of each flight's start its bias is fitted over
            (0: none, the paper's denoiser).
    """

    def __init__(
        self, config: DenoiserConfig, dtype: torch.dtype | None = None, start_bias_samples: int = 0
    ) -> None:
        super().__init__()
        self.config = config
        self.start_bias_samples = start_bias_samples
        if start_bias_samples:
            _ = intercept_weights(start_bias_samples)  # validates n >= 2
        w, e, d = config.window, config.encoder_width, config.decoder_width
        self.encoder = _mlp([6 * w, e, e, e])
        self.decoder = nn.Sequential(nn.Linear(e, d), nn.GELU(), nn.Linear(d, 6))
        last = self.decoder[-1]
        assert isinstance(last, nn.Linear)
        nn.init.zeros_(last.weight)
        nn.init.zeros_(last.bias)
        self.cov_head = nn.Linear(e, 6) if config.covariance_head else None
        scale = [config.gyro_scale_rad_s] * 3 + [config.accel_scale_m_s2] * 3
        dtype = getattr(torch, config.dtype) if dtype is None else dtype
        self.register_buffer("out_scale", torch.tensor(scale, dtype=dtype))
        self.to(dtype)
        self.dtype: torch.dtype = dtype

    def start_bias(self, imu: Tensor) -> Tensor:
        """The start bias (..., 6) of whole flights ``imu`` (..., n, 6): gyro fitted over the
        first ``start_bias_samples`` samples, accelerometer 0 (zeros when there is none)."""
        bias = imu.new_zeros(*imu.shape[:-2], 6)
        n = self.start_bias_samples
        if n:
            w = torch.from_numpy(intercept_weights(n)).to(imu.dtype)
            bias[..., :3] = torch.einsum("n,...nc->...c", w, imu[..., :n, :3])
        return bias

    def debias(self, imu: Tensor) -> Tensor:
        """Whole flights ``imu`` (..., n, 6) less their start bias (``imu`` itself if none)."""
        if not self.start_bias_samples:
            return imu
        return imu - self.start_bias(imu).unsqueeze(-2)

    def flight_windows(self, imu: Tensor) -> tuple[Tensor, Tensor]:
        """``(debias(imu), windows(debias(imu)))`` of whole flights (..., n, 6), no gradient (a
        training run keeps them for its iterations: :class:`impc.imperative.run_memo.RunMemo`)."""
        with torch.no_grad():
            x = self.debias(imu)
            return x, self.windows(x.to(self.dtype))

    def windows(self, imu: Tensor) -> Tensor:
        """Normalised causal windows (..., n, 6W) of raw samples (..., n, 6)."""
        # imu: (..., n, 6)
        W = self.config.window
        norm = torch.cat((imu[..., :3], (imu[..., 3:] - imu.new_tensor([0, 0, GRAVITY_M_S2]))
                          / GRAVITY_M_S2), -1)  # fmt: skip
        pad = norm[..., :1, :].expand(*norm.shape[:-2], W - 1, 6)
        padded = torch.cat((pad, norm), -2)  # (..., n+W-1, 6)
        win = padded.unfold(-2, W, 1)  # (..., n, 6, W)
        return win.transpose(-1, -2).reshape(*imu.shape[:-1], 6 * W)

    def forward(self, imu: Tensor) -> Denoised:
        """Correct whole flights' raw samples ``imu`` (..., n, 6) [gyro rad/s, accel m/s²].

        The network runs in its own dtype; the correction is added in ``imu``'s."""
        x = self.debias(imu)
        out = self.correct(x, self.windows(x.to(self.dtype)))
        return out if x is imu else Denoised(out.imu, out.imu - imu, out.log_var)

    def correct(self, imu: Tensor, windows: Tensor) -> Denoised:
        """Correct samples ``imu`` (..., 6) given their normalised windows (..., 6W)."""
        h = self.encoder(windows)
        c = (self.decoder(h) * self.out_scale).to(imu.dtype)
        log_var = self.cov_head(h).to(imu.dtype) if self.cov_head is not None else None
        return Denoised(imu + c, c, log_var)


__all__ = ["Denoised", "DenoiserConfig", "ImuDenoiser"]
