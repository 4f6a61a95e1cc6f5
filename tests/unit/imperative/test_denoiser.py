"""Denoiser shapes, causality, initial identity and gradients."""

from __future__ import annotations

import torch

from impc.imperative.denoiser import DenoiserConfig, ImuDenoiser


def test_shapes_identity_at_init_and_cov_head() -> None:
    torch.manual_seed(0)
    net = ImuDenoiser(DenoiserConfig(window=5, encoder_width=16, decoder_width=8,
                                     covariance_head=True))  # fmt: skip
    imu = torch.randn(3, 40, 6, dtype=torch.float64)
    out = net(imu)
    assert out.imu.shape == (3, 40, 6)
    assert out.correction.shape == (3, 40, 6)
    assert out.log_var is not None
    assert out.log_var.shape == (3, 40, 6)
    assert torch.equal(out.imu, imu)  # zero-initialised last layer: classic integrator
    assert net.windows(imu).shape == (3, 40, 30)


def test_causal_and_gradients_reach_every_layer() -> None:
    torch.manual_seed(1)
    net = ImuDenoiser(DenoiserConfig(window=4, encoder_width=8, decoder_width=8))
    with torch.no_grad():
        net.decoder[-1].weight.normal_()
    imu = torch.randn(2, 20, 6, dtype=torch.float64)
    a = net(imu).correction
    later = imu.clone()
    later[:, 10:] += 1.0
    b = net(later).correction
    assert torch.equal(a[:, :10], b[:, :10])  # a sample sees only its past window
    assert not torch.allclose(a[:, 10:], b[:, 10:])
    a.pow(2).sum().backward()
    assert all(p.grad is not None and p.grad.abs().sum() > 0 for p in net.parameters())


def test_output_scales() -> None:
    torch.manual_seed(2)
    cfg = DenoiserConfig(window=2, encoder_width=4, decoder_width=4, gyro_scale_rad_s=0.5,
                         accel_scale_m_s2=2.0)  # fmt: skip
    net = ImuDenoiser(cfg)
    with torch.no_grad():
        net.decoder[-1].bias.fill_(1.0)
    c = net(torch.zeros(1, 3, 6, dtype=torch.float64)).correction
    assert torch.allclose(c[0, 0], torch.tensor([0.5] * 3 + [2.0] * 3, dtype=torch.float64))
