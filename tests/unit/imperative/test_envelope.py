"""The input envelope: fitted statistics, the fall-back ramp, and the gated onboard estimator."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from impc.dynamics.rotation import euler_to_matrix
from impc.errors import ImpcError
from impc.estimation.strapdown import StrapdownIntegrator
from impc.imperative.denoiser import DenoiserConfig, ImuDenoiser
from impc.imperative.envelope import InputEnvelope, blend, fit_envelope
from impc.imperative.onboard import DenoisedStrapdown, fallback_weights, load_envelope


def test_fit_matches_numpy_and_no_training_window_falls_back() -> None:
    rng = np.random.default_rng(0)
    w = rng.normal(size=(500, 12)) * np.linspace(0.1, 3.0, 12) + np.arange(12)
    env = fit_envelope(w, margin=0.0, ramp=0.5, hold_s=0.0)
    np.testing.assert_allclose(env.mean, w.mean(0), rtol=1e-12)
    np.testing.assert_allclose(env.std, w.std(0, ddof=1), rtol=1e-12)
    z = np.abs((w - w.mean(0)) / w.std(0, ddof=1)).max(-1)
    assert env.z_max == pytest.approx(z.max(), rel=1e-12)
    assert env.weight(w.astype(np.float32)).max() == 0.0


def test_ramp_is_linear_past_the_margin() -> None:
    env = InputEnvelope(
        mean=(1.0, -2.0), std=(0.5, 2.0), z_max=4.0, margin=0.25, ramp=0.25, hold_s=0.0
    )
    # feature 0 at mean + z σ: z = 4.9 (in the margin), 5 (edge), 5.5 (half), 6 (full), 9
    w = np.array([[1.0 + 0.5 * z, -2.0] for z in (0.0, 4.9, 5.0, 5.5, 6.0, 9.0)])
    assert env.weight(w).tolist() == pytest.approx([0.0, 0.0, 0.0, 0.5, 1.0, 1.0])
    # the largest feature's score counts: feature 1 at 5.5 σ below its mean
    assert env.weight(np.array([[1.0, -2.0 - 11.0]])).tolist() == pytest.approx([0.5])


def test_hold_decays_a_fall_back_linearly_and_carries_across_blocks() -> None:
    env = InputEnvelope(mean=(0.0,), std=(1.0,), z_max=1.0, margin=0.0, ramp=1.0, hold_s=0.02)
    alpha = np.array([[0.0, 1.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.0, 0.0]])
    held = env.held(alpha, np.zeros(1), dt_s=0.005)  # 0.25 per sample
    expect = [0.0, 1.0, 0.75, 0.5, 0.6, 0.35, 0.1, 0.0, 0.0]
    assert held[0].tolist() == pytest.approx(expect)
    first = env.held(alpha[:, :3], np.zeros(1), dt_s=0.005)
    rest = env.held(alpha[:, 3:], first[:, -1], dt_s=0.005)
    assert np.array_equal(np.concatenate((first, rest), -1), held)
    assert env.held(np.zeros((1, 3)), np.array([0.5]), 0.005)[0].tolist() == pytest.approx(
        [0.25, 0.0, 0.0]
    )  # a fall-back of the previous block decays on
    no_hold = InputEnvelope(env.mean, env.std, env.z_max, env.margin, env.ramp, hold_s=0.0)
    assert np.array_equal(no_hold.held(alpha, np.ones(1), 0.005), alpha)


def test_blend_is_the_correction_inside_and_the_raw_sample_outside() -> None:
    raw = np.array([[1.0, 2.0, 3.0, 4.0, 5.0, 6.0]] * 3)
    c = np.full((3, 6), 0.1)
    out = blend(raw, c, np.array([0.0, 0.5, 1.0]))
    assert np.array_equal(out[0], raw[0] + c[0])  # same bytes as without a gate
    np.testing.assert_allclose(out[1], raw[1] + 0.05, rtol=1e-15)
    assert np.array_equal(out[2], raw[2])


def test_json_round_trip_and_a_wrong_size_is_refused(tmp_path: Path) -> None:
    env = InputEnvelope(
        mean=(0.5,) * 12, std=(0.25,) * 12, z_max=7.5, margin=0.1, ramp=0.25, hold_s=0.5
    )
    net = ImuDenoiser(DenoiserConfig(window=2))
    (tmp_path / "learned_params.json").write_text(json.dumps({"input_envelope": env.to_json()}))
    assert load_envelope(tmp_path, net) == env
    (tmp_path / "learned_params.json").write_text(json.dumps({"mass_kg": 1.0}))
    assert load_envelope(tmp_path, net) is None  # an older model: no gate
    net3 = ImuDenoiser(DenoiserConfig(window=3))
    (tmp_path / "learned_params.json").write_text(json.dumps({"input_envelope": env.to_json()}))
    with pytest.raises(ImpcError, match="12 features, the denoiser 18"):
        load_envelope(tmp_path, net3)


def _flight(B: int, n: int, gust_from: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(3)
    gyro = 0.05 * rng.normal(size=(B, n, 3))
    accel = np.array([0.0, 0.0, 9.8]) + 0.05 * rng.normal(size=(B, n, 3))
    accel[1:, gust_from:, 0] += 8.0  # flights 1.. meet a "gust" no training window had
    return gyro, accel


def test_gated_estimator_falls_back_outside_and_matches_weights() -> None:
    torch.manual_seed(0)
    net = ImuDenoiser(DenoiserConfig(window=4))
    with torch.no_grad():
        for p in net.decoder.parameters():
            p.normal_(0.0, 0.3)
    B, n, gust = 3, 40, 20
    gyro, accel = _flight(B, n, gust)
    imu = np.concatenate((gyro, accel), -1)
    with torch.no_grad():  # envelope of flight 0 (the calm one) only
        windows = net.windows(torch.from_numpy(imu[:1]).to(net.dtype)).numpy()
    env = fit_envelope(windows, margin=0.0, ramp=0.25, hold_s=0.05)
    alpha = fallback_weights(net, env, imu, 0.005)
    assert alpha[0].max() == 0.0
    assert alpha[1:, :gust].max() == 0.0
    assert alpha[1:, gust + 3 :].min() == 1.0  # every window holding a gust sample
    R0 = euler_to_matrix(torch.zeros(B, 3, dtype=torch.float64)).numpy()
    v0, p0 = np.zeros((B, 3)), np.zeros((B, 3))
    gated, plain = (DenoisedStrapdown(net, R0, v0, p0, e) for e in (env, None))
    for k in range(0, n, 4):
        for est in (gated, plain):
            est.update_block(gyro[:, k : k + 4], accel[:, k : k + 4], 0.005)
    with torch.no_grad():
        c = net(torch.from_numpy(imu)).correction
    fixed = torch.from_numpy(imu) + (1.0 - torch.from_numpy(alpha)).unsqueeze(-1) * c
    ref = StrapdownIntegrator(torch.tensor(R0), torch.tensor(v0), torch.tensor(p0))
    for i in range(n):
        ref.update(fixed[:, i, :3], fixed[:, i, 3:], 0.005)
    assert np.abs(gated.state12() - ref.state12().numpy()).max() < 1e-10
    # inside the envelope the gate changes nothing; outside it integrates the raw samples
    assert np.array_equal(gated.state12()[0], plain.state12()[0])
    assert np.abs(gated.state12()[1:] - plain.state12()[1:]).max() > 1e-6
